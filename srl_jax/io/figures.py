"""Figures of results (an edge: matplotlib).

* :func:`plot`: one episode, the paper's Fig. 2(b) for any result: |M| with and without
  compensation, and the compensating limbs' angles inside their bands;
* :func:`plot_sweep`: a sweep's figures, drawn for what the sweep is. A grid gets lines
  over each axis and heat maps over pairs; a random sweep gets binned statistics (median
  and quantile bands of the reduction against each axis, the share of episodes where
  compensation helps) and binned medians over pairs; both get the distribution of the
  reduction.

Labels name the quantity, the limb and the unit (``initial angle of limb #1 (deg)``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

from srl_jax.io import files
from srl_jax.io.results import quantity_label

__all__ = ["SweepFigures", "load_events", "plot", "plot_sweep", "trunk_line"]

_REDUCTIONS = (
    ("reduction_max_percent", "max |M|", "C0"),
    ("reduction_mean_percent", "mean |M|", "C1"),
)
DISCRETE_VALUES = 12
"""An axis with at most this many distinct values is drawn value by value, else in bins."""


def _save(fig, path) -> None:

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    files.write_atomic(path, lambda p: fig.savefig(p, dpi=120, format="png"))


def plot(result, config=None, *, path=None, title: str | None = None):
    """Draw one episode: |M| with and without compensation, and the limbs in their bands.

    Where the wearer's trunk moves (``result.trunk``), a panel of its angles comes second;
    where the episode reports the wearer's balance, a panel of the centre of mass against
    the support (its distance from the support's centre and the margin of stability) next.

    Args:
        result: a :class:`~srl_jax.core.types.Result` (:func:`srl_jax.simulate`,
            :func:`srl_jax.optimum`, ...).
        config: its config, for the limb names and the bands (without it: limbs by
            index, no band).
        path: also write the figure there (PNG).
        title: the top panel's title.

    Returns:
        The :class:`matplotlib.figure.Figure` (shown inline in a notebook).
    """
    import matplotlib.pyplot as plt

    t = np.asarray(result.t, float)
    theta = np.degrees(np.asarray(result.theta, float))
    nominal = np.degrees(np.asarray(result.theta_nominal, float))
    limbs = [int(i) for i in np.flatnonzero(np.asarray(result.compensating))]
    names = config.limb_names if config is not None else [str(i) for i in range(theta.shape[1])]
    bands = _bands(config) if config is not None else {}
    moving = getattr(result, "trunk", None) is not None
    balance = getattr(result, "com_support", None) is not None
    rows = 1 + moving + balance + len(limbs)
    fig, axes = plt.subplots(
        rows, 1, figsize=(8, 2.6 + 2.0 * (rows - 1)), sharex=True, squeeze=False
    )
    axes = axes[:, 0]
    on, off = np.asarray(result.moment_norm, float), np.asarray(result.moment_norm_off, float)
    axes[0].plot(t, off, "--", color="0.4", label="without compensation")
    axes[0].plot(t, on, color="C0", label="with compensation")
    if title is None and off.max() > 0:
        red_max, red_mean = 100 * (1 - on.max() / off.max()), 100 * (1 - on.mean() / off.mean())
        title = f"|M| about T10; reduction of max {red_max:.1f} %, of mean {red_mean:.1f} %"
    axes[0].set(ylabel="|M| about T10 (N m)", title=title or "|M| about T10")
    if config is not None:
        _mark_loads(axes[0], config)
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3)
    if moving:
        trunk = np.degrees(np.asarray(result.trunk, float))
        for k, label in enumerate(("flexion (forward +)", "lateral (right +)", "axial (left +)")):
            axes[1].plot(t, trunk[:, k], color=f"C{k + 1}", label=label)
        axes[1].set(ylabel="trunk angle (deg)")
        axes[1].legend(fontsize=7, loc="best")
        axes[1].grid(alpha=0.3)
    if balance:
        ax = axes[1 + moving]
        ax.plot(
            t,
            np.asarray(result.com_support, float),
            color="C4",
            label="centre of mass from the support's centre",
        )
        ax.plot(t, np.asarray(result.margin, float), color="C5", label="margin of stability")
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set(ylabel="balance (m)")
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
    first = 1 + moving + balance
    for ax, i in zip(axes[first:], limbs, strict=True):
        if i in bands:
            ax.fill_between(
                t,
                nominal[:, i] - bands[i],
                nominal[:, i] + bands[i],
                color="0.88",
                label=f"band +-{bands[i]:g} deg",
            )
        ax.plot(t, nominal[:, i], "k--", lw=1, label="nominal")
        ax.plot(t, theta[:, i], color="C0", label="compensated")
        ax.set(ylabel=f"angle of limb #{names[i]} (deg)")
        ax.grid(alpha=0.3)
    if limbs:
        axes[first].legend(fontsize=7, loc="best")
    axes[-1].set(xlabel="time (s)")
    fig.tight_layout()
    if path is not None:
        _save(fig, path)
    return fig


def load_events(config) -> tuple[list[tuple[float, str]], list[tuple[float, float, str]]]:
    """A config's load events (s), which :func:`plot` marks on the |M| curve.

    Returns the instants (t, label) of picks and placements and the spans (start, end,
    label) of contact forces.
    """
    instants, spans = [], []
    for p in config.payloads:
        unplanned = "" if p.known else ", unplanned"
        instants.append((p.pick_s, f"limb #{p.limb} picks {p.mass_kg:g} kg{unplanned}"))
        if p.place_s is not None:
            instants.append((p.place_s, f"limb #{p.limb} places {p.mass_kg:g} kg"))
    for c in config.contacts:
        size = float(np.linalg.norm(c.force_n))
        unplanned = "" if c.known else ", unplanned"
        spans.append((c.start_s, c.end_s, f"{size:g} N on limb #{c.limb}{unplanned}"))
    return instants, spans


def _mark_loads(ax, config) -> None:
    instants, spans = load_events(config)
    for k, (t, label) in enumerate(instants):
        ax.axvline(t, color=f"C{2 + k % 6}", lw=1, ls=":", label=label)
    for k, (start, end, label) in enumerate(spans):
        ax.axvspan(start, end, color=f"C{2 + (len(instants) + k) % 6}", alpha=0.12, label=label)


def _bands(config) -> dict[int, float]:
    """Each moving limb's band (deg): its joint's own, else the planner's."""
    own = {
        config.limb_names.index(j.name): j.delta_max_deg
        for j in config.joint_list
        if j.delta_max_deg
    }
    return {i: own.get(i, config.planner.delta_max_deg) for i in config.moving_limbs}


def _written(fig, path: Path, plt) -> Path:
    """Lay out, write and close a sweep figure; its path."""
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


class SweepFigures(NamedTuple):
    """What :func:`plot_sweep` did: the files written, and one line per figure not drawn."""

    written: list[Path]
    skipped: list[str]


class _Axis(NamedTuple):
    name: str
    label: str
    x: np.ndarray  # per episode: the value, or the category's or bin's position
    positions: np.ndarray  # the distinct positions drawn
    ticks: list[str] | None  # category labels (None: numeric)
    binned: bool


def _axis(ds, name: str, frame) -> _Axis:
    values = frame[name].to_numpy()
    label = quantity_label(name, dict(ds[name].attrs))
    if values.dtype.kind in "OUS":
        # Sets of limbs ("1+3") by size, then by name.
        cats = sorted({str(v) for v in values}, key=lambda c: (c.count("+"), c))
        codes = np.asarray([cats.index(str(v)) for v in values], float)
        return _Axis(name, label, codes, np.arange(len(cats), dtype=float), cats, False)
    values = values.astype(float)
    distinct = np.unique(values)
    if distinct.size <= DISCRETE_VALUES:
        return _Axis(name, label, values, distinct, None, False)
    n_bins = int(np.clip(len(values) // 40, 4, 16))
    edges = np.linspace(values.min(), values.max(), n_bins + 1)
    which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, n_bins - 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return _Axis(name, label, centres[which], centres, None, True)


def plot_sweep(ds, out: Path) -> SweepFigures:
    """Write a sweep's figures into ``out``; returns them and why any were left out.

    For each axis: the reduction of max and mean |M| (median, 25-75 % and 5-95 % bands
    over the episodes at each value, or in each bin of a random sweep's axis) and the share
    of episodes where compensation helps. For each pair of axes: a heat map of the mean
    reduction (grid) or of the median in bins (random). Always: the distribution of the
    reduction over all episodes; with a ``subject`` axis, the distribution of max |M| across
    the wearers, and the reduction against their body mass and stature.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = [a.replace(".", "_") for a in json.loads(ds.attrs.get("axes", "[]"))]
    if "subject" in names:  # a wearer is drawn against his body mass and stature
        i = names.index("subject")
        names[i : i + 1] = [n for n in ("body_mass_kg", "stature_m") if n in ds]
    frame = ds[[n for n in names if n in ds] + [r for r, _, _ in _REDUCTIONS]].to_dataframe()
    finite = np.isfinite(frame[[r for r, _, _ in _REDUCTIONS]].to_numpy()).all(axis=1)
    written, skipped = [], []
    if not finite.all():
        skipped.append(
            f"{int((~finite).sum())} episodes with no uncompensated moment (reduction "
            "undefined) are left out"
        )
        frame = frame[finite]
    if len(frame) == 0:
        return SweepFigures([], skipped + ["no episode has a defined reduction: no figure drawn"])
    written.append(_distribution(frame, out / "reduction_distribution.png", plt))
    if "body_mass_kg" in ds:
        written.append(_population(ds, out / "population_max_moment.png", plt))
    axes = []
    for name in names:
        if name not in frame:
            continue
        if frame[name].nunique() < 2:
            skipped.append(
                f"axis {name}: one value ({frame[name].iloc[0]}), nothing to draw against"
            )
            continue
        axes.append(_axis(ds, name, frame))
    # A grid's cells are means over the other axes; a random sweep's, medians in bins.
    mode = ds.attrs.get("mode", "random" if any(a.binned for a in axes) else "grid")
    grid = mode == "grid"
    for axis in axes:
        written.append(_over_axis(frame, axis, out / f"reduction_over_{axis.name}.png", plt))
    for i, a in enumerate(axes):
        for b in axes[i + 1 :]:
            written.append(
                _over_pair(frame, a, b, grid, out / f"reduction_{a.name}_vs_{b.name}.png", plt)
            )
    return SweepFigures(written, skipped)


def _distribution(frame, path: Path, plt) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, (key, title, color) in zip(axes, _REDUCTIONS, strict=True):
        values = frame[key].to_numpy()
        helped = 100 * np.mean(values > 0)
        ax.hist(values, bins=min(60, max(10, len(values) // 20)), color=color, alpha=0.8)
        ax.axvline(0, color="k", lw=0.8)
        ax.axvline(
            np.median(values), color="k", ls="--", lw=1, label=f"median {np.median(values):.1f} %"
        )
        ax.set(
            xlabel=f"reduction of {title} by compensation (%)",
            ylabel="episodes",
            title=f"{title}: helped in {helped:.1f} % of {len(values)} episodes",
        )
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _written(fig, path, plt)


def _population(ds, path: Path, plt) -> Path:
    """Across wearers: the distribution (CDF) of max |M| with and without compensation."""
    groups = {"": ds} if "case" not in ds else {f", case {k}": g for k, g in ds.groupby("case")}
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for (label, g), color in zip(groups.items(), ("C0", "C1", "C2", "C3", "C4"), strict=False):
        for var, style, what in (
            ("max_moment_off_nm", "--", "without"),
            ("max_moment_nm", "-", "with"),
        ):
            values = np.sort(np.asarray(g[var].values, float))
            share = 100 * np.arange(1, values.size + 1) / values.size
            p95 = np.percentile(values, 95)
            ax.plot(
                values,
                share,
                style,
                color=color,
                label=f"{what} compensation{label}: p95 {p95:.1f} N m",
            )
    ax.axhline(95, color="k", lw=0.8, ls=":")
    ax.set(
        xlabel="max |M| about T10 over the episode (N m)",
        ylabel="wearers at or below (%)",
        title=f"max |M| across {int(np.unique(ds.subject.values).size)} wearers (ANSUR II men)",
    )
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _written(fig, path, plt)


def _over_axis(frame, axis: _Axis, path: Path, plt) -> Path:
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    groups = [frame[axis.x == p] for p in axis.positions]
    for key, title, color in _REDUCTIONS:
        q = np.asarray(
            [np.percentile(g[key], (5, 25, 50, 75, 95)) if len(g) else [np.nan] * 5 for g in groups]
        )
        left.fill_between(axis.positions, q[:, 0], q[:, 4], color=color, alpha=0.12)
        left.fill_between(axis.positions, q[:, 1], q[:, 3], color=color, alpha=0.3)
        left.plot(
            axis.positions, q[:, 2], "o-", color=color, label=f"{title}: median, 25-75 %, 5-95 %"
        )
        share = [100 * np.mean(g[key] > 0) if len(g) else np.nan for g in groups]
        right.plot(axis.positions, share, "o-", color=color, label=title)
    left.axhline(0, color="k", lw=0.8)
    left.set(ylabel="reduction by compensation (%)", title="reduction of |M| by compensation")
    right.set(
        ylabel="episodes where compensation helps (%)",
        ylim=(-2, 102),
        title="share of episodes helped",
    )
    counts = [len(g) for g in groups]
    per = f"{min(counts)}-{max(counts)}" if min(counts) != max(counts) else f"{counts[0]}"
    for ax in (left, right):
        ax.set_xlabel(axis.label + (" (bins)" if axis.binned else ""))
        if axis.ticks is not None:
            ax.set_xticks(axis.positions, axis.ticks)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{per} episodes {'per bin' if axis.binned else 'per value'}", fontsize=9)
    return _written(fig, path, plt)


def _over_pair(frame, a: _Axis, b: _Axis, grid: bool, path: Path, plt) -> Path:
    fig, panels = plt.subplots(1, 2, figsize=(11, 4.2))
    stat = "mean" if grid else "median"
    for panel, (key, title, _) in zip(panels, _REDUCTIONS, strict=True):
        table = (
            frame.assign(_a=a.x, _b=b.x)
            .groupby(["_b", "_a"])[key]
            .agg(stat)
            .unstack()
            .reindex(index=b.positions, columns=a.positions)
        )
        values = table.to_numpy(float)
        limit = float(np.nanmax(np.abs(values))) if np.isfinite(values).any() else 1.0
        mesh = panel.pcolormesh(
            _edges(a.positions),
            _edges(b.positions),
            values,
            cmap="RdBu",
            vmin=-limit or -1,
            vmax=limit or 1,
        )
        fig.colorbar(mesh, ax=panel, label=f"{stat} reduction (%)")
        panel.set(xlabel=a.label, ylabel=b.label, title=f"reduction of {title} ({stat})")
        if a.ticks is not None:
            panel.set_xticks(a.positions, a.ticks)
        if b.ticks is not None:
            panel.set_yticks(b.positions, b.ticks)
    return _written(fig, path, plt)


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres (midpoints; the ends mirrored)."""
    if centres.size == 1:
        return np.asarray([centres[0] - 0.5, centres[0] + 0.5])
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def trunk_line(config, result=None) -> str:
    """One line on a config's trunk motion and what its planner senses of it (the CLI's)."""
    motion, sensing = config.wearer.motion, config.wearer.sensing
    if motion.kind == "bend":
        what = (
            f"bend to flexion {motion.flexion_deg:g}, lateral {motion.lateral_deg:g}, axial "
            f"{motion.axial_deg:g} deg from {motion.start_s:g} s over {motion.duration_s:g} s, "
            f"held {motion.hold_s:g} s, and back"
        )
    elif motion.kind == "sway":
        what = (
            f"sway of {', '.join(f'{a:g}' for a in motion.amplitude_deg)} deg, periods "
            f"{', '.join(f'{p:g}' for p in motion.period_s)} s"
        )
    else:
        what = f"recorded ({motion.file})"
    seen = sensing.future
    if seen != "known":
        seen += (
            f" (IMU noise {sensing.noise_deg:g} deg, {sensing.noise_deg_s:g} deg/s, "
            f"{sensing.latency_steps} step(s) late)"
        )
    line = f"trunk: {what}; the planner's future: {seen}"
    if sensing.disturbance_future != "known":
        line += "; the disturbance seen as it happens"
    if result is not None and result.trunk is not None:
        peak = np.degrees(np.abs(np.asarray(result.trunk)).max(axis=0))
        line += f"; largest |angle| {', '.join(f'{x:.1f}' for x in peak)} deg"
    return line

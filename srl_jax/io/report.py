"""Reports of the paper study (an edge: degrees, files, figures).

* :func:`summary_table` and :func:`write_summary`: SPEC section 7's numbers as JSON;
* :func:`to_dataset`: the time series as a labelled :class:`xarray.Dataset` (netCDF);
* :func:`plot_fig2a`, :func:`plot_fig2b`: the paper's Fig. 2 drawn from the runs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from srl_jax.io import files
from srl_jax.io.results import study_dataset
from srl_jax.setup.build import body_of, build
from srl_jax.task.objective import objective_terms

__all__ = [
    "balance_metrics",
    "objective_report",
    "format_summary",
    "plot_fig2a",
    "plot_fig2b",
    "summary_table",
    "to_dataset",
    "write_paper_outputs",
]


def summary_table(study: dict, config) -> dict[str, Any]:
    """The JSON-ready summary of a :func:`srl_jax.paper_study`."""
    body = body_of(config)
    return {
        "config": config.source,
        "body_mass_kg": body.body_mass,
        "mass_percent_bm": study["mass_percent_bm"],
        "cases": {
            name: {
                "theta0_deg": list(config.cases[name].theta0_deg),
                "omega0_deg_s": list(config.cases[name].omega0_deg_s),
                "compensate": config.cases[name].compensate,
            }
            for name in study["cases"]
        },
        "metrics": {f"{pct:g}": per_case for pct, per_case in study["metrics"].items()},
    }


def format_summary(summary: dict, percent_bm: float = 10.0) -> str:
    """A text table of the cases at one limb mass (max/mean |M|, deviation, band, reduction)."""
    metrics = summary["metrics"][f"{percent_bm:g}"]
    limbs = list(next(iter(metrics.values()))["max_deviation_deg"])
    head = (
        f"{'case':<6}{'max|M| N m':>12}{'mean|M| N m':>13}{'max N m/kg':>12}{'mean N m/kg':>13}"
        + "".join(f"{'dev#' + n + ' deg':>12}" for n in limbs)
        + f"{'outside':>9}{'red.max %':>11}{'red.mean %':>12}"
    )
    rows = [f"limb mass {percent_bm:g} %BM ({summary['body_mass_kg']:g} kg body)", head]
    for name, m in metrics.items():
        rows.append(
            f"{name:<6}{m['max_moment_nm']:>12.3f}{m['mean_moment_nm']:>13.3f}"
            f"{m['max_moment_nm_per_kg']:>12.4f}{m['mean_moment_nm_per_kg']:>13.4f}"
            + "".join(f"{m['max_deviation_deg'][n]:>12.3f}" for n in limbs)
            + f"{m['steps_outside_band']:>9d}{m['reduction_max_percent']:>11.2f}"
            f"{m['reduction_mean_percent']:>12.2f}"
        )
    return "\n".join(rows)


def to_dataset(study: dict, config):
    """The study's time series as an :class:`xarray.Dataset` (angles in degrees).

    Dimensions: ``mass_percent_bm``, ``case``, ``step``, ``limb``, ``axis``; the same as
    :func:`srl_jax.study_dataset` (kept under this name).
    """
    return study_dataset(study, config)


def _pairs(config) -> list[tuple[str, str | None, str]]:
    """(compensated case, its uncompensated twin or None, label) by initial state."""
    out = []
    for name, case in config.cases.items():
        if not case.compensate:
            continue
        twin = next(
            (
                other
                for other, c in config.cases.items()
                if not c.compensate
                and c.theta0_deg == case.theta0_deg
                and c.omega0_deg_s == case.omega0_deg_s
            ),
            None,
        )
        state = "zero" if not any(case.theta0_deg) and not any(case.omega0_deg_s) else "non-zero"
        out.append((name, twin, f"{state} initial state"))
    return out


def plot_fig2a(study: dict, config, path: Path) -> None:
    """Fig. 2(a): max and mean |M| over limb mass (%BM), with and without compensation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pcts = study["mass_percent_bm"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for ax, key, title in zip(
        axes, ("max_moment_nm", "mean_moment_nm"), ("max |M|", "mean |M|"), strict=True
    ):
        for (name, twin, label), color in zip(
            _pairs(config), ("C0", "C1", "C2", "C3"), strict=False
        ):
            comp = [study["metrics"][p][name][key] for p in pcts]
            ax.plot(pcts, comp, "o-", color=color, label=f"{label}, compensated ({name})")
            if twin is not None:
                off = [study["metrics"][p][twin][key] for p in pcts]
                ax.plot(
                    pcts,
                    off,
                    "s--",
                    color=color,
                    alpha=0.7,
                    label=f"{label}, uncompensated ({twin})",
                )
        ax.set(xlabel="limb mass (%BM)", ylabel=f"{title} (N m)", title=title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Generated moment about T10: max and mean over the episode")
    fig.tight_layout()
    files.write_atomic(path, lambda p: fig.savefig(p, dpi=130, format="png"))
    plt.close(fig)


def plot_fig2b(study: dict, config, path: Path, percent_bm: float = 10.0) -> None:
    """Fig. 2(b): the |M| profile of the non-zero case, and the compensating limbs' angles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = [p for p in _pairs(config) if p[2].startswith("non-zero")] or _pairs(config)
    name, twin, _ = pairs[0]
    results = study["results"][percent_bm]
    comp_res = results[name]
    ref = results[twin] if twin is not None else study["references"][percent_bm][name]
    comp_idx = config.compensating_limbs
    delta = config.planner.delta_max_deg
    fig, axes = plt.subplots(
        1 + len(comp_idx), 1, figsize=(8, 2.2 * (1 + len(comp_idx))), sharex=True
    )
    t = np.asarray(comp_res.t)
    axes[0].plot(t, np.asarray(ref.moment_norm), "--", label=f"uncompensated ({twin or 'ref'})")
    axes[0].plot(t, np.asarray(comp_res.moment_norm), label=f"compensated ({name})")
    axes[0].set(ylabel="|M| (N m)", title=f"|M| about T10, case {name}, {percent_bm:g} %BM")
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3)
    for ax, i in zip(axes[1:], comp_idx, strict=True):
        nom = np.degrees(np.asarray(comp_res.theta_nominal[:, i]))
        ax.fill_between(t, nom - delta, nom + delta, color="0.85", label=f"band +-{delta:g} deg")
        ax.plot(t, nom, "k--", lw=1, label="nominal")
        ax.plot(t, np.degrees(np.asarray(comp_res.theta[:, i])), label="compensated")
        ax.set(ylabel=f"theta #{config.limb_names[i]} (deg)")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="best")
    axes[-1].set(xlabel="t (s)")
    fig.tight_layout()
    files.write_atomic(path, lambda p: fig.savefig(p, dpi=130, format="png"))
    plt.close(fig)


def write_paper_outputs(study: dict, config, out: Path) -> dict[str, Path]:
    """Write summary.json, timeseries.nc, fig2a.png and fig2b.png into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = summary_table(study, config)
    paths = {
        "summary": out / "summary.json",
        "timeseries": out / "timeseries.nc",
        "fig2a": out / "fig2a_max_mean.png",
        "fig2b": out / "fig2b_profile.png",
    }

    def dump(p: Path) -> None:
        p.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")

    files.write_atomic(paths["summary"], dump)
    dataset = to_dataset(study, config)
    files.write_atomic(paths["timeseries"], lambda p: dataset.to_netcdf(p, engine="h5netcdf"))
    plot_fig2a(study, config, paths["fig2a"])
    pct = 10.0 if 10.0 in study["mass_percent_bm"] else study["mass_percent_bm"][0]
    plot_fig2b(study, config, paths["fig2b"], percent_bm=pct)
    return paths


def objective_report(config, result) -> dict[str, float]:
    """The mean over an episode of a config's objective and of each weighted term.

    ``config``: the validated config the episode ran with; ``result``: its
    :class:`~srl_jax.Result`. Keys: ``objective``, then the terms (see
    :func:`objective_terms`). Empty without an ``objective``.
    """
    if config.objective is None:
        return {}
    import numpy as np

    dtype = np.asarray(result.moment_norm).dtype
    with jax.enable_x64(dtype == np.float64):  # an optimum's float64 result, say
        static, params, system = build(config, dtype=dtype)
        result = jax.tree.map(jnp.asarray, result)
        terms = objective_terms(static, system, params, result)
        means = {k: float(jnp.mean(v)) for k, v in terms.items()}
    return {"objective": float(sum(means.values())), **means}


def balance_metrics(result, margin_threshold: float) -> dict[str, float] | None:
    """The balance series' per-episode figures (issue 28), or None where none is reported.

    Max and mean of ``com_support`` (m) and ``lumbar_total`` (N m); min and mean of the
    margin of stability (m) and the time it spends below ``margin_threshold`` (s).
    """
    if getattr(result, "com_support", None) is None:
        return None
    t = np.asarray(result.t, float)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    support, margin = np.asarray(result.com_support), np.asarray(result.margin)
    lumbar = np.asarray(result.lumbar_total)
    return {
        "max_com_support_m": float(support.max()),
        "mean_com_support_m": float(support.mean()),
        "min_margin_m": float(margin.min()),
        "mean_margin_m": float(margin.mean()),
        "time_below_margin_s": float(np.sum(margin < margin_threshold) * dt),
        "max_lumbar_total_nm": float(lumbar.max()),
        "mean_lumbar_total_nm": float(lumbar.mean()),
    }

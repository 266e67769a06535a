"""Labelled results (an edge: degrees, names, files): one episode, a study, a sweep.

Every kind of result becomes an :class:`xarray.Dataset` with the same variable names,
units and descriptions, and every file srl_jax writes opens with :func:`open_results`:

* one episode: :func:`result_dataset` (also ``Result.to_xarray``), dims ``step``,
  ``limb``, ``axis``;
* the paper study: :func:`study_dataset`, the same with ``mass_percent_bm`` and ``case``
  in front (``srl-jax paper`` writes it as ``timeseries.nc``);
* a sweep: one row per ``episode`` (``srl-jax sweep`` writes ``results.nc``), its axes
  and summaries described by :func:`describe_sweep`.

Angles are in degrees, as in the configs and reports; moments in N m; time in s.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from srl_jax.core.checks import InputError

__all__ = [
    "describe_sweep",
    "format_population",
    "open_results",
    "population_summary",
    "quantity_label",
    "result_dataset",
    "study_dataset",
]

FRAME = "H: origin T10, x anterior, y left, z up"

# name -> (dims after the leading ones, scale to report units, units, description)
_SERIES = {
    "moment_norm": (("step",), 1.0, "N m", "|M| about T10"),
    "moment_norm_off": (("step",), 1.0, "N m", "|M| about T10 without compensation"),
    "moment": (("step", "axis"), 1.0, "N m", "M about T10 in the body frame H"),
    "theta": (("step", "limb"), math.degrees(1.0), "deg", "limb angle"),
    "theta_nominal": (("step", "limb"), math.degrees(1.0), "deg", "nominal limb angle"),
    "omega": (("step", "limb"), math.degrees(1.0), "deg/s", "limb rate"),
    "alpha": (("step", "limb"), math.degrees(1.0), "deg/s^2", "applied limb acceleration"),
    "cost": (("step",), 1.0, "N m", "the layer's predicted cost of its choice (inf: none)"),
    "n_feasible": (("step",), None, "1", "feasible candidates of the step"),
    "active": (("step",), None, "1", "the layer optimised (1) or kept the nominal (0)"),
    "fallback": (("step",), None, "1", "no candidate was feasible: the limbs braked (1)"),
    "compensating": (("limb",), None, "1", "the layer may change this limb (1)"),
}

# The balance series (issue 28), where a result reports them: name -> (units, description).
_BALANCE = {
    "com_support": ("m", "whole-body centre of mass from the support's centre, horizontally"),
    "margin": ("m", "margin of stability (extrapolated centre of mass, Hof et al. 2005)"),
    "lumbar_total": ("N m", "|moment at L5/S1| of the wearer's upper body and the robot"),
}

_SWEEP = {
    "max_moment_nm": ("N m", "max |M| about T10, compensated"),
    "mean_moment_nm": ("N m", "mean |M| about T10, compensated"),
    "max_moment_off_nm": ("N m", "max |M| about T10, uncompensated"),
    "mean_moment_off_nm": ("N m", "mean |M| about T10, uncompensated"),
    "max_deviation_deg": ("deg", "largest deviation of a compensating limb"),
    "steps_outside_band": ("1", "steps with a compensating limb outside the band"),
    "fallback_steps": ("1", "steps where the limbs braked"),
    "reduction_max_percent": ("%", "reduction of max |M| by compensation"),
    "reduction_mean_percent": ("%", "reduction of mean |M| by compensation"),
    "moment_norm": ("N m", "|M| about T10, compensated"),
    "moment_norm_off": ("N m", "|M| about T10, uncompensated"),
    "mean_objective": ("N m", "mean of the config's objective, compensated"),
    "mean_objective_off": ("N m", "mean of the config's objective, uncompensated"),
    "mass_percent_bm": ("%BM", "limb mass"),
    "com_fraction": ("1", "COM position as a fraction of limb length"),
    "alpha_max_deg_s2": ("deg/s^2", "acceleration limit"),
    "delta_max_deg": ("deg", "deviation band"),
    "body_percentile": ("percentile", "wearer's body size"),
    "seed": ("1", "seed"),
    "compensating": ("", "compensating limbs"),
    "case": ("", "case"),
    "subject": ("1", "subject (row of the ANSUR II men)"),
    "body_mass_kg": ("kg", "wearer's body mass"),
    "bend_flexion_deg": ("deg", "the trunk's bend: flexion"),
    "bend_lateral_deg": ("deg", "the trunk's bend: lateral bending"),
    "bend_axial_deg": ("deg", "the trunk's bend: axial rotation"),
    "bend_start_s": ("s", "the trunk's bend: start"),
    "bend_duration_s": ("s", "the trunk's bend: duration of the move"),
    "imu_noise_deg": ("deg", "the IMU's noise on the angles"),
    "imu_noise_deg_s": ("deg/s", "the IMU's noise on the rates"),
    "imu_latency_steps": ("1", "the IMU's latency in control periods"),
    "stature_m": ("m", "wearer's stature"),
}
_PER_LIMB = {"theta0_deg": ("deg", "initial angle"), "omega0_deg_s": ("deg/s", "initial rate")}


def _roles(config, compensating: np.ndarray) -> list[str]:
    roles = {i: "passive" for i in config.moving_limbs}
    roles.update({int(i): "compensating" for i in np.flatnonzero(compensating)})
    roles.update({i: "fixed" for i in config.fixed_limbs})
    roles[config.disturbing_limb] = "disturbing"
    return [roles[i] for i in range(len(config.limb_names))]


TRUNK_AXES = ["flexion", "lateral", "axial"]
"""The trunk's angles, in the order they are applied (:mod:`srl_jax.physics.trunk`)."""


def result_dataset(result, config=None, trunk: bool | None = None, balance: bool | None = None):
    """One episode's :class:`~srl_jax.core.types.Result` as an :class:`xarray.Dataset`.

    Dims ``step``, ``limb``, ``axis``; coordinates ``t`` (s), the limb names and (with the
    config) each limb's ``role`` (compensating, passive, disturbing, fixed; which limbs
    compensated is the result's own); every variable
    has ``units`` and ``long_name``. Angles in degrees. Without ``config`` the limbs are
    named by index. Where the wearer's trunk moves, ``trunk`` (step, trunk_axis) holds its
    angles; ``trunk=True`` adds it (zeros) for a still one too (a study's cases side by side).
    The balance series, where reported; ``balance=True`` adds them (NaN) where not.
    """
    import xarray as xr

    n = np.asarray(result.theta).shape[-1]
    data = {}
    for name, (dims, scale, units, description) in _SERIES.items():
        value = np.asarray(getattr(result, name))
        value = value.astype(np.int8) if value.dtype == bool else value
        data[name] = (
            dims,
            value * scale if scale else value,
            {"units": units, "long_name": description},
        )
    steps = np.asarray(result.t).shape[-1]
    if trunk or (trunk is None and result.trunk is not None):
        angle = np.zeros((steps, 3)) if result.trunk is None else np.asarray(result.trunk)
        data["trunk"] = (
            ("step", "trunk_axis"),
            np.degrees(angle),
            {"units": "deg", "long_name": "the wearer's trunk angles about its pivot"},
        )
    for name, (units, description) in _BALANCE.items():
        value = getattr(result, name, None)
        if value is None and balance:
            value = np.full(steps, np.nan)
        if value is not None:
            data[name] = ("step", np.asarray(value), {"units": units, "long_name": description})
    coords = {
        "step": np.arange(steps),
        "t": ("step", np.asarray(result.t, dtype=float), {"units": "s", "long_name": "time"}),
        "limb": [str(i) for i in range(n)] if config is None else list(config.limb_names),
        "axis": ["x", "y", "z"],
    }
    if "trunk" in data:
        coords["trunk_axis"] = TRUNK_AXES
    attrs = {"frame": FRAME}
    if config is not None:
        coords["role"] = ("limb", _roles(config, np.asarray(result.compensating)))
        attrs.update(
            config=config.source,
            delta_max_deg=config.planner.delta_max_deg,
            alpha_max_deg_s2=config.planner.alpha_max_deg_s2,
        )
    return xr.Dataset(data, coords=coords, attrs=attrs)


def study_dataset(study: dict, config):
    """A :func:`srl_jax.paper_study` as one :class:`xarray.Dataset`.

    The variables of :func:`result_dataset` with dims ``mass_percent_bm`` and ``case`` in
    front (``srl-jax paper`` writes it as ``timeseries.nc``).
    """
    import xarray as xr

    pcts, names = study["mass_percent_bm"], study["cases"]
    results = [r for per in study["results"].values() for r in per.values()]
    moving = any(r.trunk is not None for r in results)
    balance = any(r.com_support is not None for r in results)
    per_mass = [
        xr.concat(
            [
                result_dataset(study["results"][p][n], config, trunk=moving, balance=balance)
                for n in names
            ],
            dim="case",
            coords="minimal",
            compat="override",
            join="override",
        )
        for p in pcts
    ]
    ds = xr.concat(
        per_mass, dim="mass_percent_bm", coords="minimal", compat="override", join="override"
    )
    ds = ds.assign_coords(
        mass_percent_bm=(
            "mass_percent_bm",
            np.asarray(pcts, float),
            {"units": "%BM", "long_name": "limb mass"},
        ),
        case=list(names),
    )
    return ds


def _describe(name: str) -> tuple[str, str]:
    """(units, description) of a sweep column (``theta0_deg_1``, ``mass_percent_bm``, ...)."""
    for quantity, (units, description) in _PER_LIMB.items():
        for sep in "._":
            if name.startswith(quantity + sep):
                return units, f"{description} of limb #{name[len(quantity) + 1 :]}"
    return _SWEEP.get(name, ("", name))


def quantity_label(name: str, attrs: dict | None = None) -> str:
    """A readable axis label of a column: ``initial angle of limb #1 (deg)``."""
    units, description = _describe(name)
    attrs = attrs or {}
    units, description = attrs.get("units", units), attrs.get("long_name", description)
    return f"{description} ({units})" if units not in ("", "1") else description


def describe_sweep(ds):
    """A sweep's dataset with ``units`` and ``long_name`` on every known variable."""
    for name in ds.data_vars:
        units, description = _describe(name)
        if description != name:
            ds[name].attrs.update(units=units, long_name=description)
    return ds


def open_results(path: str | Path):
    """Open what srl_jax wrote, loaded into memory: a sweep, a study or one episode.

    ``path`` is a netCDF file (``results.nc``, ``timeseries.nc``, a
    ``Result.to_xarray().to_netcdf(...)``), or a folder: a sweep's (its ``results.nc``) or
    ``srl-jax paper``'s (its ``timeseries.nc``).
    """
    import xarray as xr

    path = Path(path)
    if path.is_dir():
        found = [path / f for f in ("results.nc", "timeseries.nc") if (path / f).exists()]
        if not found:
            hint = ""
            if (path / "sweep.json").exists():
                total = json.loads((path / "sweep.json").read_text()).get("n_episodes")
                hint = f" (a sweep of {total} episodes not finished: rerun it to complete)"
            raise InputError(
                f"{path}: holds no results.nc or timeseries.nc{hint}; allowed: a folder "
                "srl-jax sweep or srl-jax paper wrote, or a netCDF file"
            )
        path = found[0]
    if not path.exists():
        raise InputError(f"{path}: no such file; allowed: a netCDF file or a results folder")
    return xr.load_dataset(path, engine="h5netcdf")


PERCENTILES = (5, 50, 95)


def population_summary(ds, by: str | None = None) -> dict:
    """How compensation does across the wearers of a sweep with a ``subject`` axis.

    For all episodes, or for each value of ``by`` (e.g. ``"case"``): the number of
    episodes, the 5th/50th/95th percentiles across them of max and mean |M| with and
    without compensation (N m) and of the reductions (%), the share of episodes where
    compensation lowers max and mean |M|, and the worst-off wearer's figures: the 95th
    percentile of max |M| (the load 1 in 20 wearers meets or exceeds), with and without.

    Returns ``{group: {...}}``, JSON-ready (``"all"`` when ``by`` is None).
    """
    groups = {"all": ds} if by is None else {str(k): g for k, g in ds.groupby(by)}
    out = {}
    for name, g in groups.items():

        def pct(var, g=g):
            values = np.asarray(g[var].values, float)
            return {f"p{p:02d}": float(np.percentile(values, p)) for p in PERCENTILES}

        out[name] = {
            "episodes": int(g.sizes["episode"]),
            "wearers": int(np.unique(g["subject"].values).size) if "subject" in g else None,
            "max_moment_nm": pct("max_moment_nm"),
            "max_moment_off_nm": pct("max_moment_off_nm"),
            "mean_moment_nm": pct("mean_moment_nm"),
            "mean_moment_off_nm": pct("mean_moment_off_nm"),
            "reduction_max_percent": pct("reduction_max_percent"),
            "reduction_mean_percent": pct("reduction_mean_percent"),
            "helped_max_percent": 100.0 * float((g.reduction_max_percent > 0).mean()),
            "helped_mean_percent": 100.0 * float((g.reduction_mean_percent > 0).mean()),
        }
    return out


def format_population(summary: dict) -> str:
    """A text table of :func:`population_summary`: one row per group."""
    head = (
        f"{'group':<10}{'episodes':>9}{'max|M| p50':>12}{'p95':>8}{'off p95':>9}"
        f"{'mean|M| p50':>13}{'red.max p50 %':>15}{'red.mean p50 %':>16}{'helped %':>10}"
    )
    rows = [
        "across wearers (N m; p95: the 95th percentile, what 1 wearer in 20 meets or exceeds)",
        head,
    ]
    for name, s in summary.items():
        rows.append(
            f"{name:<10}{s['episodes']:>9d}{s['max_moment_nm']['p50']:>12.2f}"
            f"{s['max_moment_nm']['p95']:>8.2f}{s['max_moment_off_nm']['p95']:>9.2f}"
            f"{s['mean_moment_nm']['p50']:>13.2f}{s['reduction_max_percent']['p50']:>15.2f}"
            f"{s['reduction_mean_percent']['p50']:>16.2f}{s['helped_mean_percent']:>10.1f}"
        )
    return "\n".join(rows)

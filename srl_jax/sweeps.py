"""Batched sweeps: many episodes over initial states and system parameters.

A sweep spec (YAML, validated like a config) names a base config and the axes to vary:

* ``theta0_deg.<limb>``, ``omega0_deg_s.<limb>``: a compensating limb's initial angle/rate;
* ``mass_percent_bm`` (every limb), ``com_fraction`` (every limb), ``alpha_max_deg_s2``,
  ``delta_max_deg``, ``body_percentile`` (5, 50, 95) and ``seed``;
* ``compensating``: which limbs compensate, ``values: [["1", "3"], ["1", "3", "4"]]``
  (the others keep their nominal motion); the results label each set ``"1+3"``;
* ``case``: which of the config's cases gives the initial state, ``values: ["1-1", "2-1"]``;
* ``subject``: the wearer, a man of the ANSUR II survey (``population: ansur2_male``: drawn
  at random, or every one of the 4,082 in a grid; ``count: 1000``: that many distinct men
  drawn with the spec's seed; or ``values``: their rows). Each
  episode's body (mass, stature, reach, mounts, T10) is his; the results add his
  ``body_mass_kg`` and ``stature_m``.

``mode: grid`` takes every combination of the axes' ``values``; ``mode: random`` draws
``episodes`` episodes, each axis uniformly in ``[low, high]`` (or from its ``values``).
Axes not named keep the base case's value (``base_case``) or the base config's.

Every episode runs with the layer on and is compared with its uncompensated twin (the
same start without compensation, computed in the episode's own scan,
``Result.moment_norm_off``). Episode i's draws and PRNG key depend on (seed, i) only, so
results do not depend on the chunk size or the number of processes (nor, but for rare
last-bit differences, on the number of devices: docs/scaling.md). The sweep
runs as chunks: one compiled function
vmapped over a chunk, each chunk sharded over all local devices along a 1-D mesh
(``jax.sharding.NamedSharding``), each chunk's results written atomically as its own netCDF
file, so host and device memory stay bounded and a killed sweep resumes where it stopped.
As one of several processes (:mod:`srl_jax.processes`, ``jax.distributed``), each process
runs its share of the chunks and process 0 merges them (docs/scaling.md).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import warnings
from pathlib import Path
from typing import Annotated, Literal

import jax
import jax.numpy as jnp
import numpy as np
import pydantic
from pydantic import Field, model_validator

from srl_jax.checks import InputError, check_dtype, quantity_problem
from srl_jax.config import (
    Config,
    ConfigError,
    _Strict,
    format_validation_error,
    load_config,
    read_yaml,
    validated,
)
from srl_jax.dynamics import is_analytic
from srl_jax.objective import build_objective
from srl_jax.results import describe_sweep
from srl_jax.rollout import Scenario, evaluate_plan, rollout, summarize
from srl_jax.system import (
    PlannerConfig,
    System,
    body_of,
    build_analytic_system,
    build_planner,
    build_system,
)

__all__ = [
    "AxisSpec",
    "SweepSpec",
    "load_sweep",
    "run_sweep",
    "sweep",
    "episode_keys",
    "sweep_chunk",
]

SCALAR_AXES = (
    "mass_percent_bm",
    "com_fraction",
    "alpha_max_deg_s2",
    "delta_max_deg",
    "body_percentile",
    "seed",
)


class AxisSpec(_Strict):
    """One swept quantity: explicit ``values`` (grid, or random choice) or ``[low, high]``.

    The ``compensating`` axis takes lists of limb names as its values, ``case`` case labels,
    and ``subject`` a ``population`` (or subjects' rows as ``values``).
    """

    values: (
        tuple[Annotated[float, Field(strict=True)], ...]
        | tuple[tuple[Annotated[str, Field(min_length=1)], ...], ...]
        | tuple[Annotated[str, Field(min_length=1)], ...]
        | None
    ) = None
    low: Annotated[float, Field(strict=True)] | None = None
    high: Annotated[float, Field(strict=True)] | None = None
    population: Literal["ansur2_male"] | None = None
    count: Annotated[int, Field(strict=True, ge=1)] | None = None

    @property
    def size(self) -> int:
        """How many values a grid takes from this axis."""
        if self.population is not None:
            from srl_jax.anthropometry import n_subjects

            return self.count or n_subjects()
        return len(self.values)

    @model_validator(mode="after")
    def _check(self) -> AxisSpec:
        if self.population is not None:
            if self.values is not None or self.low is not None or self.high is not None:
                raise ValueError("give either 'population' or 'values'/'low'/'high', not both")
            from srl_jax.anthropometry import n_subjects

            if self.count is not None and self.count > n_subjects():
                raise ValueError(f"count {self.count} exceeds the {n_subjects()} subjects")
            return self
        if self.count is not None:
            raise ValueError("'count' is for a 'population' (a sample of its subjects)")
        if self.values is None and (self.low is None or self.high is None):
            raise ValueError("give 'values', or both 'low' and 'high'")
        if self.values is not None and (self.low is not None or self.high is not None):
            raise ValueError("give either 'values' or 'low'/'high', not both")
        if self.values is not None and len(self.values) == 0:
            raise ValueError("'values' must not be empty")
        if self.low is not None and not self.low <= self.high:
            raise ValueError(f"low {self.low} must not exceed high {self.high}")
        return self


MAX_EPISODES = 10**9
"""The most episodes one sweep may hold."""
MAX_SERIES_VALUES = 10**9
"""The most time-series values (episodes x steps) a sweep with ``time_series`` may write."""


class SweepSpec(_Strict):
    """A sweep: the base config, the mode, the axes, and how to run it."""

    config: str = "configs/paper.yaml"
    base_case: str | None = None
    mode: Literal["grid", "random"] = "random"
    episodes: Annotated[int, Field(strict=True, ge=1, le=MAX_EPISODES)] | None = None
    seed: Annotated[int, Field(strict=True, ge=0, le=2**32 - 1)] = 0
    chunk_size: Annotated[int, Field(strict=True, ge=1, le=10**7)] = 1024
    batch: Annotated[int, Field(strict=True, ge=1, le=10**6)] = 64
    time_series: bool = False
    axes: dict[str, AxisSpec]
    source: str = "<string>"

    @model_validator(mode="after")
    def _check(self) -> SweepSpec:
        if self.mode == "random" and self.episodes is None:
            raise ValueError("mode 'random' needs 'episodes'")
        if self.mode == "grid":
            if self.episodes is not None:
                raise ValueError("mode 'grid' takes no 'episodes' (it is the grid's size)")
            bad = [k for k, a in self.axes.items() if a.values is None and a.population is None]
            if bad:
                raise ValueError(f"mode 'grid' needs 'values' on every axis, not on {bad}")
            if self.n_episodes > MAX_EPISODES:
                raise ValueError(
                    f"the grid has {self.n_episodes:.3g} episodes; allowed: <= {MAX_EPISODES:.0e}"
                )
        return self

    @property
    def n_episodes(self) -> int:
        """How many episodes the sweep has."""
        if self.mode == "random":
            return self.episodes
        return math.prod(a.size for a in self.axes.values())

    def dump(self, exclude: set[str]) -> dict:
        """The spec's fields, leaving out the axes' unset ``population``.

        So a spec written before the subject axis existed keeps its fingerprint.
        """
        data = self.model_dump(exclude=exclude)
        for axis in data.get("axes", {}).values():
            if axis.get("population") is None:
                axis.pop("population", None)
        return data

    def fingerprint(self) -> str:
        """A hash of everything that determines the results (not the chunk size)."""
        data = self.dump(exclude={"chunk_size", "batch", "source"})
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


_AXIS_QUANTITIES = {
    "theta0_deg": "angle_deg",
    "omega0_deg_s": "rate_deg_s",
    "mass_percent_bm": "mass_percent_bm",
    "alpha_max_deg_s2": "alpha_max_deg_s2",
    "delta_max_deg": "delta_max_deg",
}
"""Each axis's quantity in :data:`srl_jax.checks.QUANTITIES` (its unit and range)."""


def _check_axes(spec: SweepSpec, config: Config) -> None:
    system_axes = {"mass_percent_bm", "com_fraction", "body_percentile"} & set(spec.axes)
    if config.backend != "analytic" and system_axes:
        raise ConfigError(
            f"{spec.source}: axes: {sorted(system_axes)} are not allowed with backend "
            f"{config.backend!r} (its model is fixed); allowed: initial states, "
            "alpha_max_deg_s2, delta_max_deg, seed"
        )
    moving_names = [config.limb_names[i] for i in config.moving_limbs]
    if "subject" in spec.axes and config.backend != "analytic":
        raise ConfigError(
            f"{spec.source}: axes.subject: not allowed with backend {config.backend!r} (its "
            "model is fixed); allowed: the analytic backend"
        )
    if "subject" in spec.axes and "body_percentile" in spec.axes:
        raise ConfigError(
            f"{spec.source}: axes: subject and body_percentile both choose the body; "
            "allowed: one of them"
        )
    if "case" in spec.axes and spec.base_case is not None:
        raise ConfigError(
            f"{spec.source}: base_case {spec.base_case!r} and axes.case both choose the "
            "initial state; allowed: one of them"
        )
    allowed = [*SCALAR_AXES, "compensating", "case", "subject"] + [
        f"{q}.{n}" for q in ("theta0_deg", "omega0_deg_s") for n in moving_names
    ]
    for name, axis in spec.axes.items():
        if name not in allowed:
            raise ConfigError(f"{spec.source}: axes.{name}: unknown axis; allowed: {allowed}")
        if axis.population is not None and name != "subject":
            raise ConfigError(
                f"{spec.source}: axes.{name}: population is not allowed; allowed: on the "
                "'subject' axis"
            )
        if name == "subject":
            _check_subjects(spec, axis)
            continue
        values = axis.values if axis.values is not None else (axis.low, axis.high)
        if name == "case":
            bad = [v for v in values if not isinstance(v, str) or v not in config.cases]
            if axis.values is None or bad:
                raise ConfigError(
                    f"{spec.source}: axes.case: values {list(values)} are not allowed; "
                    f"allowed: case labels of {config.source}, {sorted(config.cases)}"
                )
            continue
        if any(isinstance(v, str) for v in values):
            raise ConfigError(
                f"{spec.source}: axes.{name}: values {list(values)} are not allowed; allowed: "
                "numbers (labels are for the 'case' axis)"
            )
        names_given = any(isinstance(v, tuple) for v in values)
        if name == "compensating":
            if axis.values is None or not names_given:
                raise ConfigError(
                    f"{spec.source}: axes.compensating: values {values} are not allowed; "
                    f"allowed: lists of limb names of {moving_names}, e.g. values: "
                    f"[{moving_names[:2]}, {moving_names}]"
                )
            for subset in values:
                try:
                    config.replace(compensating=list(subset))
                except ConfigError as error:
                    message = str(error).split("compensating: ", 1)[-1]
                    raise ConfigError(f"{spec.source}: axes.compensating: {message}") from None
            continue
        if names_given:
            raise ConfigError(
                f"{spec.source}: axes.{name}: values {list(values)} are not allowed; allowed: "
                "numbers (lists of limb names are for the 'compensating' axis)"
            )
        if name == "body_percentile" and (
            axis.values is None or not set(values) <= {5.0, 50.0, 95.0}
        ):
            raise ConfigError(
                f"{spec.source}: axes.body_percentile: values {values} are not "
                "allowed; allowed: values from 5, 50, 95"
            )
        if name == "seed" and (axis.values is None or any(v != int(v) or v < 0 for v in values)):
            raise ConfigError(
                f"{spec.source}: axes.seed: values {values} are not allowed; "
                "allowed: a list of non-negative integers"
            )
        quantity = _AXIS_QUANTITIES.get(name.split(".")[0])
        problem = quantity and quantity_problem(quantity, values)
        if problem:
            raise ConfigError(f"{spec.source}: axes.{name}: {problem}")
        if name == "seed" and max(values) > 2**32 - 1:
            raise ConfigError(
                f"{spec.source}: axes.seed: values {values} are not allowed; allowed: "
                "integers in [0, 2^32)"
            )
        if name == "com_fraction" and (min(values) <= 0 or max(values) > 1):
            raise ConfigError(
                f"{spec.source}: axes.com_fraction: values {values} are not "
                "allowed; allowed: in (0, 1]"
            )
    series = spec.n_episodes * config.planner.n_steps
    if spec.time_series and series > MAX_SERIES_VALUES:
        raise ConfigError(
            f"{spec.source}: time_series: {spec.n_episodes} episodes x "
            f"{config.planner.n_steps} steps = {series:.3g} values per series is too many "
            f"to merge into one file; allowed: <= {MAX_SERIES_VALUES:.0e} (fewer episodes, "
            "or time_series: false)"
        )
    if spec.base_case is not None and spec.base_case not in config.cases:
        raise ConfigError(
            f"{spec.source}: base_case: value {spec.base_case!r} is not allowed; "
            f"allowed: {sorted(config.cases)}"
        )


def _check_subjects(spec: SweepSpec, axis: AxisSpec) -> None:
    from srl_jax.anthropometry import n_subjects

    if axis.population is not None:
        return
    n = n_subjects()
    values = axis.values if axis.values is not None else (axis.low, axis.high)
    if axis.values is None or any(
        not isinstance(v, float | int) or v != int(v) or not 0 <= v < n for v in values
    ):
        raise ConfigError(
            f"{spec.source}: axes.subject: values {list(values)} are not allowed; allowed: "
            f"'population: ansur2_male' (every subject, or drawn at random), or values: "
            f"rows 0..{n - 1} of srl_jax/data/ansur2_male_subjects.csv"
        )


def load_sweep(path: str | Path) -> tuple[SweepSpec, Config]:
    """Read and validate a sweep spec and its base config.

    The base config's path is taken relative to the working directory, else to the spec's
    folder.
    """
    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: <top level>: a sweep spec must be a mapping of fields")
    try:
        spec = SweepSpec.model_validate({**data, "source": str(path)})
    except pydantic.ValidationError as error:
        raise ConfigError(format_validation_error(str(path), error)) from None
    config_path = Path(spec.config)
    if not config_path.is_absolute() and not config_path.exists():
        config_path = path.parent / spec.config
    config = load_config(config_path)
    _check_axes(spec, config)
    return spec, config


# --- episode parameters --------------------------------------------------------------


def _episode_columns(spec: SweepSpec, config: Config, index: np.ndarray) -> dict[str, np.ndarray]:
    """Each axis's value for the episodes ``index`` (pure function of (seed, index))."""
    names = list(spec.axes)
    columns: dict[str, np.ndarray] = {}
    if spec.mode == "grid":
        shape = [spec.axes[n].size for n in names]
        multi = np.unravel_index(index, shape) if names else ()
        for n, m in zip(names, multi, strict=True):
            columns[n] = _axis_values(spec, n)[m]
        return _with_bodies(columns)
    key = jax.random.key(spec.seed)
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.asarray(index, jnp.uint32))
    u = np.asarray(
        jax.vmap(lambda k: jax.random.uniform(k, (len(names),), jnp.float32))(keys), dtype=float
    )
    for j, n in enumerate(names):
        axis = spec.axes[n]
        if axis.values is not None or axis.population is not None:
            choice = np.minimum((u[:, j] * axis.size).astype(int), axis.size - 1)
            columns[n] = _axis_values(spec, n)[choice]
        else:
            columns[n] = axis.low + (axis.high - axis.low) * u[:, j]
    return _with_bodies(columns)


def _with_bodies(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """With a subject axis: each episode's wearer's body mass (kg) and stature (m) too."""
    if "subject" in columns:
        from srl_jax.anthropometry import subject_table

        table, rows = subject_table(), columns["subject"].astype(int)
        columns["body_mass_kg"] = np.asarray(table["body_mass"])[rows]
        columns["stature_m"] = np.asarray(table["stature"])[rows]
    return columns


def subset_label(names) -> str:
    """The label of a set of compensating limbs in a sweep's results: ``"1+3"``."""
    return "+".join(names)


def _axis_values(spec: SweepSpec, name: str) -> np.ndarray:
    axis = spec.axes[name]
    if name == "compensating":
        return np.asarray([subset_label(v) for v in axis.values], dtype=object)
    if name == "case":
        return np.asarray(axis.values, dtype=object)
    if axis.population is not None:
        from srl_jax.anthropometry import n_subjects

        if axis.count is None:
            return np.arange(n_subjects())
        # ``count`` distinct subjects, a function of the spec's seed (in subject order).
        order = jax.random.permutation(jax.random.key(spec.seed), n_subjects())
        return np.sort(np.asarray(order)[: axis.count])
    return np.asarray(axis.values, dtype=int if name == "subject" else float)


def _body(config: Config, kind: str, which: int):
    """The body of a percentile (with the config's overrides) or of one surveyed subject."""
    if kind == "percentile":
        human = config.human.model_copy(update={"percentile": which})
        return body_of(config.model_copy(update={"human": human}))
    from srl_jax.anthropometry import body_of_subject

    return body_of_subject(which)


def _episode_inputs(
    spec: SweepSpec, config: Config, columns: dict[str, np.ndarray], size: int, dtype
):
    """Batched (System, PlannerParams, Scenario) for ``size`` episodes of ``columns``."""
    base_case = config.cases[spec.base_case] if spec.base_case else None
    comp = config.moving_limbs
    static, base_params = build_planner(config)
    if config.backend != "analytic":
        system = build_system(config)  # one model, shared by every episode
        return (
            static,
            system,
            *_numeric_inputs(spec, config, columns, size, base_params, base_case, comp, dtype),
        )
    if "subject" in columns:
        bodies = [("subject", int(x)) for x in columns["subject"]]
    else:
        pct = columns.get("body_percentile", np.full(size, float(config.human.percentile)))
        bodies = [("percentile", int(p)) for p in pct]
    wearers = {key: _body(config, *key) for key in set(bodies)}
    systems = {key: build_analytic_system(config, body=b) for key, b in wearers.items()}
    stack = {
        f: np.stack([np.asarray(getattr(systems[key], f)) for key in bodies])
        for f in ("pivot", "axis", "zero_direction", "com_distance", "mass", "gravity")
    }
    if "mass_percent_bm" in columns:
        bm = np.asarray([wearers[key].body_mass for key in bodies])
        stack["mass"] = np.repeat(
            (columns["mass_percent_bm"] / 100 * bm)[:, None], len(config.limbs), 1
        )
    if "com_fraction" in columns:
        lengths = stack["com_distance"] / np.asarray([limb.com_fraction for limb in config.limbs])
        stack["com_distance"] = lengths * columns["com_fraction"][:, None]
    system = System(**{k: jnp.asarray(v, dtype) for k, v in stack.items()})
    params, *rest = _numeric_inputs(
        spec, config, columns, size, base_params, base_case, comp, dtype
    )
    if static.objective:  # each wearer's own L5/S1, T10 height and weight
        objectives = {k: build_objective(config, body=b, dtype=dtype) for k, b in wearers.items()}
        params = params._replace(
            objective=jax.tree.map(lambda *xs: jnp.stack(xs), *(objectives[k] for k in bodies))
        )
    return static, system, params, *rest


def _numeric_inputs(spec, config, columns, size, base_params, base_case, comp, dtype):
    """Batched PlannerParams and Scenario, and the seeds, of the episodes of ``columns``."""

    def scalar(name, base):
        return jnp.asarray(columns[name] if name in columns else np.full(size, float(base)), dtype)

    params = jax.tree.map(
        lambda v: jnp.broadcast_to(jnp.asarray(v, dtype), (size, *jnp.shape(v))), base_params
    )
    # A limit axis replaces the config's (per-joint limits of an MJCF model are kept else).
    params = params._replace(
        **{
            field: jnp.deg2rad(scalar(axis, getattr(config.planner, axis)))
            for field, axis in (("alpha_max", "alpha_max_deg_s2"), ("delta_max", "delta_max_deg"))
            if axis in columns
        }
    )

    def per_limb(quantity):  # theta0_deg or omega0_deg_s: a case field and an axis prefix
        if "case" in columns:  # each episode's own case
            base = np.asarray([getattr(config.cases[c], quantity) for c in columns["case"]], float)
        else:
            row = getattr(base_case, quantity) if base_case else [0.0] * len(comp)
            base = np.broadcast_to(np.asarray(row, float), (size, len(comp)))
        cols = []
        for n, i in enumerate(comp):
            name = f"{quantity}.{config.limb_names[i]}"
            cols.append(columns[name] if name in columns else base[:, n])
        return jnp.asarray(np.radians(np.stack(cols, axis=1)), dtype)

    theta0 = per_limb("theta0_deg")
    omega0 = per_limb("omega0_deg_s")
    scenario = Scenario(theta0, omega0, jnp.ones(size, bool), theta0, omega0)
    seeds = columns.get("seed", np.zeros(size))
    return params, scenario, seeds


# --- the compiled chunk -------------------------------------------------------------------


def _summary(config: PlannerConfig, with_series: bool, system, params, scenario, key):
    on = rollout(config, system, params, scenario, key)
    # The uncompensated twin from the same scan (dev0 + v0 t, no cumulative sum; a
    # cumulative sum here rounded differently on 1 and 2 devices).
    off = on._replace(moment_norm=on.moment_norm_off)
    s = summarize(on, off, config.compensating, params.delta_max)
    out = dict(
        max_moment_nm=s.max_moment,
        mean_moment_nm=s.mean_moment,
        max_moment_off_nm=s.max_moment_off,
        mean_moment_off_nm=s.mean_moment_off,
        max_deviation_deg=jnp.rad2deg(jnp.max(s.max_deviation)),
        steps_outside_band=s.steps_outside_band,
        fallback_steps=s.fallback_steps,
    )
    if config.objective:  # the objective's mean over the episode, with and without
        from srl_jax.objective import objective_series

        twin = evaluate_plan(config, system, params, scenario)
        out["mean_objective"] = jnp.mean(objective_series(config, system, params, on))
        out["mean_objective_off"] = jnp.mean(objective_series(config, system, params, twin))
    if with_series:
        out["moment_norm"] = on.moment_norm
        out["moment_norm_off"] = on.moment_norm_off
    return out


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def sweep_chunk(
    config: PlannerConfig, with_series: bool, batch: int, system, params, scenario, keys
):
    """Per-episode summaries of episodes (leading axis of every input, a multiple of batch).

    The episodes are vmapped ``batch`` at a time (``lax.map`` with ``batch_size``), so every
    episode is computed by the same compiled code whatever the chunk's size: results do not
    change with the chunk size, to the bit.
    """
    if not is_analytic(system):  # one MJX model for every episode: closed over, not mapped
        summary = functools.partial(_summary, config, with_series, system)
        return jax.lax.map(lambda xs: summary(*xs), (params, scenario, keys), batch_size=batch)
    summary = functools.partial(_summary, config, with_series)
    return jax.lax.map(lambda xs: summary(*xs), (system, params, scenario, keys), batch_size=batch)


def episode_keys(spec_seed: int, seed, index) -> jax.Array:
    """The PRNG keys of sweep episodes: fold_in(fold_in(key(spec seed), seed axis), index).

    ``seed`` and ``index`` are arrays (or ints) of the episodes' ``seed`` axis values (0
    where the sweep has none) and their indices. ``srl_jax.simulate(..., key=k)`` with one
    of these keys and the row's parameters reproduces that row.
    """
    base = jax.random.key(spec_seed)
    fold = lambda s, i: jax.random.fold_in(jax.random.fold_in(base, s), i)  # noqa: E731
    seed, index = jnp.asarray(seed, jnp.uint32), jnp.asarray(index, jnp.uint32)
    return fold(seed, index) if seed.ndim == 0 else jax.vmap(fold)(seed, index)


def _shard(tree, mesh):
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("episodes"))
    return jax.device_put(tree, sharding)


def _pad(tree, size: int):
    def pad(x):
        extra = size - x.shape[0]
        return x if extra == 0 else jnp.concatenate([x, jnp.repeat(x[-1:], extra, 0)])

    return jax.tree.map(pad, tree)


def _chunk_results(spec, config, index: np.ndarray, devices, dtype) -> dict[str, np.ndarray]:
    columns = _episode_columns(spec, config, index)
    if "compensating" not in columns:
        return {**columns, **_run_episodes(spec, config, columns, index, devices, dtype)}
    # Each set of compensating limbs is its own compiled planner: run the episodes of each
    # set together and put their rows back in episode order.
    labels, out = columns["compensating"], {}
    numeric = {k: v for k, v in columns.items() if k != "compensating"}
    for subset in spec.axes["compensating"].values:
        rows = np.flatnonzero(labels == subset_label(subset))
        if rows.size == 0:
            continue
        part = _run_episodes(
            spec,
            config.replace(compensating=list(subset)),
            {k: v[rows] for k, v in numeric.items()},
            index[rows],
            devices,
            dtype,
        )
        for k, v in part.items():
            out.setdefault(k, np.zeros((len(index), *v.shape[1:]), v.dtype))[rows] = v
    return {**columns, **out}


def _run_episodes(spec, config, columns, index, devices, dtype) -> dict[str, np.ndarray]:
    """The compiled sweep of the episodes ``index`` (one set of compensating limbs).

    The episodes go through in groups of ``batch`` per device: every device runs exactly
    one batch per call, the same compiled program whatever the chunk size and the number
    of devices (a loop of one trip or of several compiles differently, and the bits of a
    decision on the band's edge could differ).
    """
    static, system, params, scenario, seeds = _episode_inputs(
        spec, config, columns, len(index), dtype
    )
    keys = episode_keys(spec.seed, np.asarray(seeds, np.uint32), np.asarray(index, np.uint32))
    shared = not is_analytic(system)  # one MJX model for every episode: replicated
    run, mesh = _per_batch(static, spec.time_series, spec.batch, tuple(devices), shared)
    group = spec.batch * len(devices)
    padded = -(-len(index) // group) * group
    batched = _pad((params, scenario, keys) if shared else (system, params, scenario, keys), padded)
    whole = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec())
    model = jax.device_put(system, whole) if shared else None
    outs = []
    for start in range(0, padded, group):
        piece = _shard(jax.tree.map(lambda x, s=start: x[s : s + group], batched), mesh)
        outs.append(jax.device_get(run(model, *piece) if shared else run(*piece)))
    return {k: np.concatenate([o[k] for o in outs])[: len(index)] for k in outs[0]}


@functools.lru_cache(maxsize=64)
def _per_batch(static: PlannerConfig, with_series: bool, batch: int, devices: tuple, shared: bool):
    """jit(shard_map(sweep_chunk)) over the devices' mesh, ``batch`` episodes per device."""
    mesh = jax.sharding.Mesh(np.asarray(devices), ("episodes",))
    part, whole = jax.sharding.PartitionSpec("episodes"), jax.sharding.PartitionSpec()
    body = functools.partial(sweep_chunk, static, with_series, batch)
    specs = (whole, part, part, part) if shared else (part,) * 4  # system, params, scenario, keys
    run = jax.shard_map(body, mesh=mesh, in_specs=specs, out_specs=part, check_vma=False)
    return jax.jit(run), mesh


def _to_dataset(results: dict[str, np.ndarray], index: np.ndarray, spec: SweepSpec):
    import xarray as xr

    data = {}
    for name, value in results.items():
        dims = ("episode", "step") if value.ndim == 2 else ("episode",)
        data[name.replace(".", "_")] = (dims, value)
    ds = xr.Dataset(data, coords={"episode": index})
    ds["reduction_max_percent"] = 100 * (1 - ds.max_moment_nm / ds.max_moment_off_nm)
    ds["reduction_mean_percent"] = 100 * (1 - ds.mean_moment_nm / ds.mean_moment_off_nm)
    ds.attrs.update(
        sweep=spec.source,
        fingerprint=spec.fingerprint(),
        axes=json.dumps(list(spec.axes)),
        mode=spec.mode,
    )
    return describe_sweep(ds)


def run_sweep(
    spec: SweepSpec,
    config: Config,
    out: str | Path,
    *,
    devices=None,
    progress: bool = True,
    dtype=None,
) -> Path:
    """Run (or resume) a sweep into ``out``; returns the merged ``results.nc``.

    Each chunk k covers episodes [k chunk_size, (k + 1) chunk_size) and is written as
    ``out/chunks/chunk_{k:06d}.nc`` through a temporary file and an atomic rename; chunks
    already there are skipped.

    As one of N processes of a job (:func:`srl_jax.processes.join`, ``jax.distributed``;
    ``out`` on a file system they share), process p runs the missing chunks k with
    k % N == p on its local devices; when all are written, process 0 merges them, and every
    process returns once ``results.nc`` is there. The chunks do not depend on N, so a job
    killed in any process completes when rerun with any number of processes, every
    episode exactly once.
    """
    from tqdm.auto import tqdm

    from srl_jax.processes import barrier
    from srl_jax.report import write_atomic

    config, dtype = validated(config), check_dtype(dtype)
    out = Path(out)
    spec = _resumable(spec, out, dtype)
    chunks_dir = out / "chunks"
    chunks_dir.mkdir(parents=True, exist_ok=True)
    p_index, p_count = jax.process_index(), jax.process_count()
    manifest = out / "sweep.json"
    if p_index == 0:
        if not manifest.exists():
            info = dict(
                fingerprint=spec.fingerprint(),
                n_episodes=spec.n_episodes,
                chunk_size=spec.chunk_size,
                dtype=_dtype_name(dtype),
                spec=spec.dump(exclude={"source"}),
            )
            write_atomic(manifest, lambda p: p.write_text(json.dumps(info, indent=2)))
        for stale in chunks_dir.glob(".*.tmp"):  # a killed run's half-written files
            stale.unlink(missing_ok=True)
    barrier("srl_jax.sweep: set up")  # nobody writes before the stale files are gone

    devices = list(jax.local_devices() if devices is None else devices)
    n_chunks = -(-spec.n_episodes // spec.chunk_size)
    mine = [k for k in range(n_chunks) if k % p_count == p_index]
    todo = [k for k in mine if not (chunks_dir / f"chunk_{k:06d}.nc").exists()]
    done_episodes = sum(
        min(spec.chunk_size, spec.n_episodes - k * spec.chunk_size) for k in mine if k not in todo
    )
    bar = tqdm(
        total=sum(min(spec.chunk_size, spec.n_episodes - k * spec.chunk_size) for k in mine),
        initial=done_episodes,
        unit="episode",
        desc="sweep" if p_count == 1 else f"sweep, process {p_index}/{p_count}",
        disable=not progress,
        smoothing=0.1,
    )
    for k in todo:
        index = np.arange(k * spec.chunk_size, min((k + 1) * spec.chunk_size, spec.n_episodes))
        ds = _to_dataset(_chunk_results(spec, config, index, devices, dtype), index, spec)
        write_atomic(
            chunks_dir / f"chunk_{k:06d}.nc", lambda p, ds=ds: ds.to_netcdf(p, engine="h5netcdf")
        )
        bar.update(len(index))
    bar.close()
    barrier("srl_jax.sweep: chunks written")
    if p_index == 0:
        merge_chunks(out, n_chunks)
    barrier("srl_jax.sweep: merged")
    return out / "results.nc"


def _dtype_name(dtype) -> str:
    return jnp.dtype(dtype or jnp.result_type(float)).name


def _resumable(spec: SweepSpec, out: Path, dtype) -> SweepSpec:
    """The spec to run into ``out``: refused if ``out`` holds another sweep, saying why.

    A folder started with another chunk size resumes with that one (the results do not
    depend on it). The batch and the precision change float32 results in their last
    digits, so a resume must use the folder's, or chunks of two would mix.
    """
    manifest = out / "sweep.json"
    if not manifest.exists():
        return spec
    old = json.loads(manifest.read_text())
    if old["fingerprint"] != spec.fingerprint():
        mine = json.loads(json.dumps(spec.dump(exclude={"chunk_size", "batch", "source"})))
        theirs = {k: v for k, v in old.get("spec", {}).items() if k not in ("chunk_size", "batch")}
        fields = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        raise InputError(
            f"{out}: holds another sweep (fingerprint {old['fingerprint']}, this spec's "
            f"{spec.fingerprint()}; they differ in {', '.join(fields) or 'their axes'}); "
            "allowed: the same spec to resume, or a new folder"
        )
    old_batch = old.get("spec", {}).get("batch", spec.batch)
    if old_batch != spec.batch:
        raise InputError(
            f"{out}: was run with batch {old_batch}, not {spec.batch} (the batch changes "
            "float32 results in their last digits: chunks of two batches would mix); "
            f"allowed: --batch {old_batch} to resume, or a new folder"
        )
    old_dtype = old.get("dtype", _dtype_name(dtype))
    if old_dtype != _dtype_name(dtype):
        raise InputError(
            f"{out}: was run in {old_dtype}, not {_dtype_name(dtype)}; allowed: --precision "
            f"{old_dtype} to resume, or a new folder"
        )
    if old["chunk_size"] != spec.chunk_size:
        warnings.warn(
            f"{out}: resuming with the folder's chunk size {old['chunk_size']} (asked "
            f"{spec.chunk_size}): the results do not depend on it",
            stacklevel=3,
        )
        spec = spec.model_copy(update={"chunk_size": old["chunk_size"]})
    return spec


def _strings_as_objects(ds):
    """Text columns as Python strings: concatenating fixed-width ones truncates to the first."""
    for name in ds.data_vars:
        if ds[name].dtype.kind == "U":
            ds[name] = ds[name].astype(object)
    return ds


def merge_chunks(out: Path, n_chunks: int) -> Path:
    """Concatenate the chunk files into ``out/results.nc`` (atomically)."""
    import xarray as xr

    from srl_jax.report import write_atomic

    paths = [out / "chunks" / f"chunk_{k:06d}.nc" for k in range(n_chunks)]
    missing = [p.name for p in paths if not p.exists()]
    if missing:
        raise RuntimeError(f"{out}: chunks not written yet: {missing[:5]}...")
    parts = [_strings_as_objects(xr.load_dataset(p, engine="h5netcdf")) for p in paths]
    merged = xr.concat(parts, dim="episode")
    write_atomic(out / "results.nc", lambda p: merged.to_netcdf(p, engine="h5netcdf"))
    return out / "results.nc"


def sweep(config: Config, spec: SweepSpec | dict, *, devices=None, dtype=None):
    """Run a sweep in memory and return its :class:`xarray.Dataset` (small sweeps).

    ``spec`` is a :class:`SweepSpec` or a mapping of its fields (``config`` is ignored:
    the given config is the base).
    """
    import xarray as xr

    config, dtype = validated(config), check_dtype(dtype)
    if isinstance(spec, dict):
        try:
            spec = SweepSpec.model_validate({**spec, "source": "<sweep>"})
        except pydantic.ValidationError as error:
            raise ConfigError(format_validation_error("<sweep>", error)) from None
    _check_axes(spec, config)
    devices = list(jax.local_devices() if devices is None else devices)
    chunks = [
        np.arange(start, min(start + spec.chunk_size, spec.n_episodes))
        for start in range(0, spec.n_episodes, spec.chunk_size)
    ]
    if jax.process_count() == 1:
        parts = [
            _to_dataset(_chunk_results(spec, config, index, devices, dtype), index, spec)
            for index in chunks
        ]
        return xr.concat(parts, dim="episode")
    return _to_dataset(
        _gathered(spec, config, chunks, devices, dtype), np.arange(spec.n_episodes), spec
    )


def _gathered(spec, config, chunks, devices, dtype) -> dict[str, np.ndarray]:
    """Every episode's results, on every process of the job.

    Process p runs the chunks k with k % N == p; their outputs are gathered across the
    processes (the columns are a function of the episode index: recomputed). A
    process with no chunk runs episode 0 for the outputs' shapes and discards it.
    """
    from srl_jax.processes import allgather

    p_index, p_count = jax.process_index(), jax.process_count()
    share = lambda p: [index for k, index in enumerate(chunks) if k % p_count == p]  # noqa: E731
    longest = max(max(1, sum(map(len, share(p)))) for p in range(p_count))
    mine = share(p_index)
    parts = [
        _chunk_results(spec, config, index, devices, dtype) for index in mine or [chunks[0][:1]]
    ]
    full = _episode_columns(spec, config, np.arange(spec.n_episodes))
    outputs = {  # the computed ones: the columns (axes, a wearer's body) are in ``full``
        name: np.concatenate([part[name] for part in parts])
        for name in parts[0]
        if name not in full
    }
    index = np.full(longest, -1)
    if mine:
        index[: sum(map(len, mine))] = np.concatenate(mine)

    def pad(value):
        return np.concatenate(
            [value, np.zeros((longest - len(value), *value.shape[1:]), value.dtype)]
        )

    gathered, where = allgather(({n: pad(v if mine else v[:0]) for n, v in outputs.items()}, index))
    for name, values in gathered.items():
        result = np.zeros((spec.n_episodes, *values.shape[2:]), values.dtype)
        for p in range(p_count):
            valid = where[p] >= 0
            result[where[p][valid]] = values[p][valid]
        full[name] = result
    return full

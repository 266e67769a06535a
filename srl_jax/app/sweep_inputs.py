"""A sweep's inputs: each episode's axis values, its system, parameters, scenario and key.

Episode i's draws and PRNG key depend on (seed, i) only (:func:`episode_keys`).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from srl_jax.app.sweep_spec import SweepSpec
from srl_jax.core.checks import check_dtype
from srl_jax.core.types import Scenario, System
from srl_jax.physics.backend import backend_of
from srl_jax.setup.anthropometry import body_from_table, body_of_subject, n_subjects, subject_table
from srl_jax.setup.build import (
    build_analytic_system,
    build_loads,
    build_objective,
    build_planner,
    build_valid,
)
from srl_jax.setup.config import (
    Config,
)

__all__ = ["episode_columns", "episode_inputs", "episode_keys", "subset_label"]


def episode_columns(spec: SweepSpec, config: Config, index: np.ndarray) -> dict[str, np.ndarray]:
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
        if axis.count is None:
            return np.arange(n_subjects())
        # ``count`` distinct subjects, a function of the spec's seed (in subject order).
        order = jax.random.permutation(jax.random.key(spec.seed), n_subjects())
        return np.sort(np.asarray(order)[: axis.count])
    return np.asarray(axis.values, dtype=int if name == "subject" else float)


def _body(config: Config, kind: str, which: int):
    """The body of a percentile (with the config's overrides) or of one surveyed subject."""
    if kind == "percentile":  # as body_of(config) at that percentile, with no new config
        return body_from_table(which)._replace(**config.human.overrides)

    return body_of_subject(which)


def episode_inputs(
    spec: SweepSpec, config: Config, columns: dict[str, np.ndarray], size: int, dtype
):
    """Batched (System, PlannerParams, Scenario) for ``size`` episodes of ``columns``."""
    base_case = config.cases[spec.base_case] if spec.base_case else None
    comp = config.moving_limbs
    static, base_params, system = build_valid(config, dtype=check_dtype(None))
    if backend_of(system).shared_model:  # one model, shared by every episode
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
    if params.loads is not None:  # a load at a limb's tip: each wearer's own reach
        reach = {k: build_loads(config, body=b, dtype=dtype).distance for k, b in wearers.items()}
        distance = jnp.stack([reach[k] for k in bodies])
        params = params._replace(loads=dataclasses.replace(params.loads, distance=distance))
    if static.objective:  # each wearer's own L5/S1, T10 height and weight
        objectives = {k: build_objective(config, body=b, dtype=dtype) for k, b in wearers.items()}
        params = params._replace(
            objective=jax.tree.map(lambda *xs: jnp.stack(xs), *(objectives[k] for k in bodies))
        )
    if params.balance is not None or params.trunk is not None:
        # Each wearer's own segments and support, and the pivot at his own L5/S1.
        own = {k: build_planner(config, dtype=dtype, body=b)[1] for k, b in wearers.items()}
        if params.balance is not None:
            params = params._replace(
                balance=jax.tree.map(lambda *xs: jnp.stack(xs), *(own[k].balance for k in bodies))
            )
        if params.trunk is not None:
            pivot = jnp.stack([own[k].trunk.pivot for k in bodies])
            params = params._replace(trunk=dataclasses.replace(params.trunk, pivot=pivot))
    return static, system, params, *rest


def _numeric_inputs(spec, config, columns, size, base_params, base_case, comp, dtype):
    """Batched PlannerParams and Scenario, and the seeds, of the episodes of ``columns``."""

    def scalar(name, base):
        return jnp.asarray(columns[name] if name in columns else np.full(size, float(base)), dtype)

    def batched(v):  # floats in the sweep's dtype; integers (a PRNG key, a latency) kept
        floating = jnp.issubdtype(jnp.result_type(v), jnp.floating)
        return jnp.broadcast_to(jnp.asarray(v, dtype if floating else None), (size, *jnp.shape(v)))

    params = jax.tree.map(batched, base_params)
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

    if base_params.loads is not None:
        params = params._replace(loads=_swept_loads(config, columns, params.loads, dtype))
    if base_params.trunk is not None:
        params = params._replace(trunk=_swept_trunk(columns, params.trunk, dtype))
    theta0 = per_limb("theta0_deg")
    omega0 = per_limb("omega0_deg_s")
    scenario = Scenario(theta0, omega0, jnp.ones(size, bool), theta0, omega0)
    seeds = columns.get("seed", np.zeros(size))
    return params, scenario, seeds


def _swept_loads(config: Config, columns, loads, dtype):
    """The batched :class:`~srl_jax.core.types.LoadSchedule` with the load axes applied.

    Payloads come first in the schedule, then contacts (:func:`srl_jax.build_loads`).
    """
    n_pay = len(config.payloads)
    mass, start, force = loads.mass, loads.start, loads.force
    if "payload_mass_kg" in columns:
        value = jnp.asarray(columns["payload_mass_kg"], dtype)[:, None]
        mass = mass.at[:, :n_pay].set(value)
    if "payload_pick_s" in columns:
        start = start.at[:, :n_pay].set(jnp.asarray(columns["payload_pick_s"], dtype)[:, None])
    if "contact_force_n" in columns:
        part = force[:, n_pay:]
        unit = part / jnp.linalg.norm(part, axis=-1, keepdims=True)
        value = jnp.asarray(columns["contact_force_n"], dtype)[:, None, None]
        force = force.at[:, n_pay:].set(unit * value)
    return dataclasses.replace(loads, mass=mass, start=start, force=force)


def _swept_trunk(columns, trunk, dtype):
    """The batched :class:`~srl_jax.physics.trunk.TrunkSchedule` with the trunk axes applied."""
    target = trunk.target
    for k, name in enumerate(("bend_flexion_deg", "bend_lateral_deg", "bend_axial_deg")):
        if name in columns:
            target = target.at[:, k].set(jnp.deg2rad(jnp.asarray(columns[name], dtype)))
    noise = trunk.noise
    for k, name in enumerate(("imu_noise_deg", "imu_noise_deg_s")):
        if name in columns:
            noise = noise.at[:, k].set(jnp.deg2rad(jnp.asarray(columns[name], dtype)))
    fields = dict(target=target, noise=noise)
    for field, name in (("start", "bend_start_s"), ("duration", "bend_duration_s")):
        if name in columns:
            fields[field] = jnp.asarray(columns[name], dtype)
    if "imu_latency_steps" in columns:
        fields["latency"] = jnp.asarray(np.round(columns["imu_latency_steps"]), jnp.int32)
    return dataclasses.replace(trunk, **fields)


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

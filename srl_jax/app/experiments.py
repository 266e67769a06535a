"""Experiments: one episode from a config (:func:`simulate`) and the paper's whole study.

This is where config-level names (case labels, degrees, percent of body mass) meet the
core's SI pytrees.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from srl_jax.control import offline
from srl_jax.control.offline import (
    OptimumSettings,
    optimise_episode,
    progress_bar,
)
from srl_jax.control.rollout import BAND_TOLERANCE, episode, rollout, summarize, uncompensated
from srl_jax.core.checks import InputError, InputTypeError, check_dtype, check_quantity, prng_key
from srl_jax.core.types import PlannerConfig, Result, Scenario
from srl_jax.io.report import balance_metrics
from srl_jax.physics.backend import backend_of
from srl_jax.physics.feasibility import stopping_point
from srl_jax.physics.mjx_backend import mjx_system
from srl_jax.setup.build import body_of, build_analytic_system, build_valid
from srl_jax.setup.config import Config, replace, validated

__all__ = [
    "BAND_TOLERANCE",
    "episode_metrics",
    "optimum",
    "paper_study",
    "scenario_of",
    "simulate",
    "with_compensating",
    "with_limb_mass",
]


def _as_vector(name: str, value: Any, size: int, dtype, quantity: str) -> jax.Array:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(
            f"{name}: value {value!r} is not allowed; allowed: ({size},) numbers (rad or rad/s)"
        ) from None
    if array.shape != (size,):
        raise InputError(
            f"{name}: shape {array.shape} is not allowed; expected ({size},), one value per "
            "compensating limb (rad or rad/s)"
        )
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name}: value {array.tolist()} is not allowed: must be finite")
    check_quantity(quantity, name, array)
    return jnp.asarray(array, dtype=dtype)


def scenario_of(
    config: Config,
    case: str | None = None,
    *,
    theta0=None,
    omega0=None,
    compensate: bool | None = None,
    dtype=None,
    theta_start=None,
    omega_start=None,
) -> Scenario:
    """The :class:`Scenario` of a named config case, or of explicit SI initial states.

    ``compensate``: run the layer (default: the case's ``compensate``, True for an explicit
    state); given with a case, it overrides the case's.

    The state is one value per moving limb (``config.moving_limbs``: the compensating and
    the passive ones). ``theta_start``/``omega_start`` (m,) start the compensating limbs off
    their nominal (default: on it); they must lie inside the band and, under the braking
    rule, be able to stop inside it. A passive limb starts on its nominal.
    """
    return _scenario_of(
        validated(config),
        case,
        theta0=theta0,
        omega0=omega0,
        compensate=compensate,
        dtype=check_dtype(dtype),
        theta_start=theta_start,
        omega_start=omega_start,
    )


def _scenario_of(
    config: Config, case, *, theta0, omega0, compensate, dtype, theta_start=None, omega_start=None
) -> Scenario:
    """:func:`scenario_of` of a config validated already, with a checked dtype."""
    c = len(config.moving_limbs)
    if case is not None:
        if not isinstance(case, str):
            raise InputTypeError(
                f"case: {case!r} is not allowed; allowed: a case label of {config.source} "
                f"({sorted(config.cases)}); give an initial state as theta0=, omega0= (SI)"
            )
        if theta0 is not None or omega0 is not None:
            raise InputError("give either case= or theta0=/omega0=, not both")
        if case not in config.cases:
            raise InputError(
                f"case {case!r} is not in {config.source}; allowed: {sorted(config.cases)}"
            )
        spec = config.cases[case]
        theta0 = [math.radians(x) for x in spec.theta0_deg]
        omega0 = [math.radians(x) for x in spec.omega0_deg_s]
        compensate = spec.compensate if compensate is None else compensate
    elif theta0 is None or omega0 is None:
        missing = " and ".join(n for n, v in (("theta0", theta0), ("omega0", omega0)) if v is None)
        raise InputError(
            f"{missing}: missing: give a case (one of {sorted(config.cases)}) or both theta0= "
            f"(rad) and omega0= (rad/s), {c} values each (one per compensating limb)"
        )
    if compensate is None:
        compensate = True
    theta0 = _as_vector("theta0", theta0, c, dtype, "angle_rad")
    omega0 = _as_vector("omega0", omega0, c, dtype, "rate_rad_s")
    if not isinstance(compensate, bool | np.bool_):
        raise InputTypeError(
            f"compensate: value {compensate!r} is not allowed: must be True or False"
        )
    scenario = Scenario.on_nominal(theta0, omega0, bool(compensate), dtype=dtype)
    if theta_start is None and omega_start is None:
        return scenario
    th = _as_vector(
        "theta_start", theta0 if theta_start is None else theta_start, c, dtype, "angle_rad"
    )
    om = _as_vector(
        "omega_start", omega0 if omega_start is None else omega_start, c, dtype, "rate_rad_s"
    )
    _check_start(config, np.asarray(th - theta0, float), np.asarray(om - omega0, float))
    return scenario._replace(theta_start=th, omega_start=om)


def _check_start(config: Config, dev: np.ndarray, v: np.ndarray) -> None:
    passive = [n for n, i in enumerate(config.moving_limbs) if i in config.passive_limbs]
    moved = [config.limb_names[config.moving_limbs[n]] for n in passive if dev[n] or v[n]]
    if moved:
        raise InputError(
            f"theta_start/omega_start: limbs {moved} do not compensate and keep their nominal "
            "motion; allowed: their theta0/omega0 values (start them off it in a config "
            "where they compensate)"
        )
    keep = [n for n, i in enumerate(config.moving_limbs) if i in config.compensating_limbs]
    dev, v = dev[keep], v[keep]
    delta = math.radians(config.planner.delta_max_deg)
    a_max = math.radians(config.planner.alpha_max_deg_s2)
    if np.any(np.abs(dev) > delta):
        raise InputError(
            f"theta_start: deviation {np.degrees(dev).round(3).tolist()} deg from theta0 is "
            f"outside the band; allowed: within +-{config.planner.delta_max_deg:g} deg"
        )
    stop = np.asarray(stopping_point(dev, v, a_max))
    if config.planner.feasibility == "braking" and np.any(np.abs(stop) > delta):
        raise InputError(
            f"omega_start: relative rate {np.degrees(v).round(3).tolist()} deg/s cannot stop "
            f"inside the band braking at {config.planner.alpha_max_deg_s2:g} deg/s^2 "
            f"(stops at {np.degrees(stop).round(3).tolist()} deg); allowed: "
            f"|dev + v|v|/(2 alpha_max)| <= {config.planner.delta_max_deg:g} deg"
        )


def simulate(
    config: Config,
    case: str | None = None,
    *,
    theta0=None,
    omega0=None,
    compensate: bool | None = None,
    seed: int = 0,
    dtype=None,
    theta_start=None,
    omega_start=None,
    key=None,
    compensating: Sequence[str] | None = None,
) -> Result:
    """Simulate one episode of a config.

    Either name a case of the config (``simulate(config, "2-1")``) or give the initial
    state of the moving limbs (every limb but the disturbing one), in config order, in SI
    units (``simulate(config, theta0=[...], omega0=[...], compensate=True)``): one of the
    two is required (there is no default state).

    ``compensating=["1", "3"]`` lets only those limbs compensate; the others keep their
    nominal motion (the config field ``compensating`` does the same).

    Args:
        config: a validated config (:func:`srl_jax.load_config`), or the path of one.
        case: a case label of the config, e.g. ``"2-1"``.
        theta0: (c,) initial angles of the compensating limbs (rad).
        omega0: (c,) their constant nominal rates (rad/s).
        compensate: run the compensation layer (default: the case's ``compensate``, True
            for an explicit state); given with a case, it overrides the case's
            (``simulate(config, "2-1", compensate=False)`` is case 2-1 uncompensated).
        seed: PRNG seed of the candidate draws (an integer in [0, 2^64)).
        dtype: float dtype of the computation (default: JAX's default float; float32 or
            float64, which needs ``jax_enable_x64``).
        theta_start: (c,) actual initial angles, if not on the nominal (rad).
        omega_start: (c,) actual initial rates, if not on the nominal (rad/s).
        key: a PRNG key to use instead of ``seed``'s (e.g. a sweep episode's,
            :func:`srl_jax.app.sweep_inputs.episode_keys`, to reproduce that row).
        compensating: names of the limbs that compensate (default: the config's).

    Returns:
        The episode's :class:`~srl_jax.core.types.Result`.

    Raises:
        InputError: (a ValueError) a value out of range, a missing state, a bad dtype.
        InputTypeError: (a TypeError) an argument of the wrong kind.
    """
    config = for_case(with_compensating(validated(config), compensating), case)
    if key is None:
        key = prng_key(seed)
    elif not (isinstance(key, jax.Array) and jnp.issubdtype(key.dtype, jax.dtypes.prng_key)):
        raise InputTypeError(
            f"key: {type(key).__name__} is not allowed; allowed: a typed PRNG key "
            "(jax.random.key), or give seed="
        )
    dtype = check_dtype(dtype)
    scenario = _scenario_of(
        config,
        case,
        theta0=theta0,
        omega0=omega0,
        compensate=compensate,
        dtype=dtype,
        theta_start=theta_start,
        omega_start=omega_start,
    )
    static, params, system = build_valid(config, dtype=dtype)
    return episode(static, system, params, scenario, key)


def for_case(config: Config, case) -> Config:
    """The config a case runs with: with the case's own ``wearer`` if it has one."""
    if isinstance(case, str) and case in config.cases and config.cases[case].wearer is not None:
        return replace(config, {"wearer": config.cases[case].wearer.model_dump()})
    return config


def with_compensating(config: Config, compensating: Sequence[str] | None) -> Config:
    """``config`` with only the limbs named in ``compensating`` compensating (None: as is)."""
    if compensating is None:
        return config
    if isinstance(compensating, str) or not all(isinstance(n, str) for n in compensating):
        raise InputTypeError(
            f"compensating: value {compensating!r} is not allowed; allowed: a list of limb "
            f"names of {[config.limb_names[i] for i in config.moving_limbs]}, e.g. ['1', '3']"
        )

    return replace(config, {"compensating": list(compensating)})


def optimum(
    config: Config,
    case: str | None = None,
    *,
    theta0=None,
    omega0=None,
    objective: str = "mean",
    terminal_braking: bool = True,
    seed: int = 0,
    compensating: Sequence[str] | None = None,
    progress: bool = False,
) -> Result:
    """The offline optimum of one episode (:mod:`srl_jax.control.offline`), in float64.

    The whole acceleration sequence is optimised at once under the box and the band (and,
    by default, the braking condition at the end), from two starts: no compensation, and
    the online layer's plan for the same case and seed. The best feasible one is returned.

    Args:
        config: a validated config.
        case: a case label of the config (or give ``theta0``/``omega0`` in SI units).
        theta0: (c,) initial angles of the compensating limbs (rad).
        omega0: (c,) their constant nominal rates (rad/s).
        objective: ``mean`` (mean |M|) or ``max`` (a smooth max of |M|).
        terminal_braking: require the braking condition at the episode's end.
        seed: seed of the online plan used as a start.
        compensating: names of the limbs that compensate (default: the config's).
        progress: show a progress bar with the current objective and violation.

    Returns:
        A :class:`~srl_jax.core.types.Result` (float64) like :func:`simulate`'s.

    Raises:
        RuntimeError: if no start converged to a feasible plan.
    """
    if objective not in ("mean", "max"):
        raise InputError(f"objective: value {objective!r} is not allowed; allowed: mean, max")
    config, key = with_compensating(validated(config), compensating), prng_key(seed)
    with jax.enable_x64(True):
        scenario = _scenario_of(
            config, case, theta0=theta0, omega0=omega0, compensate=None, dtype=jnp.float64
        )
        static, params, system = build_valid(config, dtype=jnp.float64)
        online = episode(static, system, params, scenario, key)
        comp = jnp.asarray(static.compensating)
        starts = jnp.stack([jnp.zeros_like(online.alpha[:, comp]), online.alpha[:, comp]])
        settings = OptimumSettings(
            objective=objective, terminal_braking=terminal_braking, progress=progress
        )
        bar = progress_bar(settings.outer * len(starts)) if progress else contextlib.nullcontext()
        with bar:
            result, _, violation = optimise_episode(
                static, system, params, scenario, starts, settings
            )
        if float(violation) > offline.VIOLATION_TOLERANCE:
            raise RuntimeError(
                f"the offline optimum did not converge to a feasible plan (violation "
                f"{float(violation):.3g} > {offline.VIOLATION_TOLERANCE:g})"
            )
        return jax.tree.map(np.asarray, result)


def with_limb_mass(config: Config, system, percent_bm: float):
    """``system`` with every limb's mass set to ``percent_bm`` % of the body mass.

    For the MJX backend the model is rebuilt from the analytic system with that mass.
    """
    mass = percent_bm / 100.0 * body_of(config).body_mass
    if backend_of(system).closed_form:
        return system._replace(mass=jnp.full_like(system.mass, mass))

    analytic = build_analytic_system(config)
    return mjx_system(analytic._replace(mass=jnp.full_like(analytic.mass, mass)))


def episode_metrics(
    result: Result,
    reference: Result,
    *,
    delta_max: float,
    compensating: Sequence[int],
    limb_names: Sequence[str],
    body_mass: float,
    margin_threshold: float = 0.05,
) -> dict[str, Any]:
    """SPEC section 7's report of one episode against its uncompensated reference.

    Returns a JSON-ready dict: max and mean |M| (N m and N m/kg), largest deviation of each
    compensating limb (deg), steps outside the band, and the reductions (percent); where
    the episode reports its wearer's balance, ``balance`` and ``balance_off``
    (:func:`srl_jax.io.report.balance_metrics`, the margin counted below
    ``margin_threshold``, m).
    """
    summary = summarize(result, reference, tuple(compensating), delta_max)
    max_m, mean_m = float(summary.max_moment), float(summary.mean_moment)
    return {
        "max_moment_nm": max_m,
        "mean_moment_nm": mean_m,
        "max_moment_nm_per_kg": max_m / body_mass,
        "mean_moment_nm_per_kg": mean_m / body_mass,
        "max_deviation_deg": {
            limb_names[i]: math.degrees(float(summary.max_deviation[n]))
            for n, i in enumerate(compensating)
        },
        "steps_outside_band": int(summary.steps_outside_band),
        "fallback_steps": int(summary.fallback_steps),
        "reduction_max_percent": 100.0 * (1.0 - max_m / float(summary.max_moment_off)),
        "reduction_mean_percent": 100.0 * (1.0 - mean_m / float(summary.mean_moment_off)),
        **(
            {}
            if result.com_support is None
            else {
                "balance": balance_metrics(result, margin_threshold),
                "balance_off": balance_metrics(reference, margin_threshold),
            }
        ),
    }


@functools.partial(jax.jit, static_argnums=0)
def _episodes(config: PlannerConfig, system, params, scenarios: Scenario, key):
    """Episodes of a batch of scenarios (leading axis) and their uncompensated references."""
    on = jax.vmap(rollout, in_axes=(None, None, None, 0, None))(
        config, system, params, scenarios, key
    )
    off = jax.vmap(uncompensated, in_axes=(None, None, None, 0))(config, system, params, scenarios)
    return on, off


def paper_study(config: Config, *, seed: int = 0, dtype=None, progress: bool = True) -> dict:
    """The paper's simulation: every case of the config over the limb-mass sweep.

    Every case is measured against its uncompensated twin (same initial state, layer off,
    :func:`srl_jax.control.rollout.uncompensated`) for its reductions. Each mass of
    ``config.mass_sweep_percent_bm`` is one compiled, vmapped call over the cases.

    Returns:
        ``{"mass_percent_bm": [...], "cases": [...], "results": {pct: {case: Result}},
        "references": {...}, "metrics": {pct: {case: dict}}}``.
    """
    from tqdm.auto import tqdm

    config, key, dtype = validated(config), prng_key(seed), check_dtype(dtype)
    names = list(config.cases)
    # Cases with their own wearer (a trunk motion of their own) run as their own batch.
    groups: dict[str, list[str]] = {}
    for name in names:
        wearer = config.cases[name].wearer
        groups.setdefault("" if wearer is None else wearer.model_dump_json(), []).append(name)
    built = {}
    for members in groups.values():
        group_config = for_case(config, members[0])
        static, params, system = build_valid(group_config, dtype=dtype)
        scenarios = [
            _scenario_of(config, name, theta0=None, omega0=None, compensate=None, dtype=dtype)
            for name in members
        ]
        batch = jax.tree.map(lambda *xs: jnp.stack(xs), *scenarios)
        built[tuple(members)] = (group_config, static, params, system, batch)
    limb_names = config.limb_names
    body_mass = body_of(config).body_mass
    delta_max = float(params.delta_max)
    out: dict[str, Any] = {
        "mass_percent_bm": list(config.mass_sweep_percent_bm),
        "cases": names,
        "results": {},
        "references": {},
        "metrics": {},
    }
    masses = tqdm(
        config.mass_sweep_percent_bm, desc="limb mass sweep", unit="mass", disable=not progress
    )
    for pct in masses:
        masses.set_postfix_str(f"{pct:g} %BM")
        refs, results = {}, {}
        for members, (group_config, static, params, system, batch) in built.items():
            on, off = jax.tree.map(
                np.asarray,
                _episodes(static, with_limb_mass(group_config, system, pct), params, batch, key),
            )
            for i, n in enumerate(members):
                refs[n] = jax.tree.map(lambda x, i=i: x[i], off)
                # A case with the layer off is its own reference (the closed form, exactly).
                results[n] = (
                    jax.tree.map(lambda x, i=i: x[i], on) if config.cases[n].compensate else refs[n]
                )
        refs = {n: refs[n] for n in names}
        results = {n: results[n] for n in names}
        out["results"][pct], out["references"][pct] = results, refs
        out["metrics"][pct] = {
            n: episode_metrics(
                results[n],
                refs[n],
                delta_max=delta_max,
                compensating=static.compensating,
                limb_names=limb_names,
                body_mass=body_mass,
                margin_threshold=float(params.balance.margin_threshold)
                if params.balance is not None
                else 0.05,
            )
            for n in names
        }
    return out

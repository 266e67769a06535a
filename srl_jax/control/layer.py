r"""The compensation layer of one control step (SPEC section 6).

At step k the configured planner (:data:`srl_jax.planners.PLANNERS`) solves the step's
problem: for the paper's, the held acceleration of :func:`srl_jax.task.step.step_problem`,

    minimise   (1/H) sum_j |M(x_j(alpha))|
    subject to alpha in [-alpha_max, alpha_max]^c,
               |theta_j - theta_nom_j| <= delta_max                       (band)
               |dev_H + v |v| / (2 alpha_max)| <= delta_max                (braking)

by scoring N candidates in one vmapped call (candidate 0 the nominal acceleration, candidate
1 the previous choice, the rest drawn by the configured sampler); a receding planner, a plan
over knots (:mod:`srl_jax.task.window`). If none is feasible the limbs brake,
alpha = alpha_nom - alpha_max sign(omega - omega_nom), projected onto each limb's exact
feasible interval where that is not empty (so the brake never overshoots relative rest out of
the band; it equals the SPEC's brake whenever that brake is feasible).

This module adds what every planner's step shares: the trace-time checks of the step's
inputs, the activation (``always``, or ``rate`` with a return to the nominal), and the
guard that never returns a non-finite acceleration.
"""

from __future__ import annotations

import warnings
from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.core.checks import InputError, InputTypeError, LimitsWarning
from srl_jax.core.types import (
    LayerState,
    Nominal,
    PlannerConfig,
    PlannerParams,
    StepInfo,
    System,
)
from srl_jax.physics.feasibility import predict
from srl_jax.physics.mjx_scoring import limited_joints
from srl_jax.planners import StepInputs, make_planner

__all__ = ["check_limits_kept", "init_layer", "layer_step"]

KEEPS_LIMITS = "rh_hybrid"
"""The planner named where a model's actuator limits need a receding plan
(configs/recommended.yaml's)."""


def _limited_joints(system) -> list[str]:
    """``name limit`` of each joint with an actuator limit (none on the analytic backend)."""
    if not hasattr(system, "torque_limit"):
        return []
    return [f"{system.joint_names[i]} {system.torque_limit[i]:g}" for i in limited_joints(system)]


def check_limits_kept(config: PlannerConfig, system, n_steps: int | None = None) -> None:
    """Refuse, or warn about, a planner that cannot keep a model's actuator limits.

    The held planner looks one period ahead: it can leave a joint where gravity alone asks
    more than its limit (``benchmarks/limits.py``), so a model with actuator limits is
    refused for it (one line naming the planner that keeps them). A receding planner whose
    window ends before the episode does (``horizon < n_steps``) keeps the limits only
    inside its window: a :class:`~srl_jax.core.checks.LimitsWarning` says so. With the
    window to the episode's end, the shifted previous plan keeps them at every step once
    one plan has (docs/planners.md, "Actuator limits"). Trace-time (static) checks.
    """
    limited = _limited_joints(system)
    if not limited or config.objective:
        return
    if config.kind == "held":
        shown = ", ".join(limited[:3]) + (
            f", ... ({len(limited)} joints)" if len(limited) > 3 else ""
        )
        raise InputError(
            f"planner.kind: value 'held' is not allowed on a model with actuator limits "
            f"({shown} N m or N); allowed: a receding planner over the rest of the episode "
            f"({KEEPS_LIMITS!r} with plan.horizon_s >= the episode, configs/recommended.yaml's "
            "planner section), which keeps them (the held planner looks one period ahead and "
            "can leave a joint where gravity alone asks more than its limit)"
        )
    if n_steps is not None and config.horizon < n_steps:
        warnings.warn(
            f"planner.plan.horizon_s: a window of {config.horizon} periods, shorter than the "
            f"episode's {n_steps}, keeps the model's actuator limits only inside it: a step "
            "may find no plan within them (it then applies the plan asking least of them); "
            "a window to the episode's end keeps them once one plan has",
            LimitsWarning,
            stacklevel=3,
        )


def init_layer(
    key: Array,
    n_compensating: int,
    dtype=None,
    *,
    config: PlannerConfig | None = None,
    params: PlannerParams | None = None,
) -> LayerState:
    """The layer's state before the first step.

    A key, a zero previous choice, and the planner's own initial state (``config`` and
    ``params`` are needed for a receding-horizon planner).
    """
    plan: Any = ()
    if config is not None:
        plan = make_planner(config).init(params, n_compensating, dtype)
    return LayerState(key=key, previous=jnp.zeros((n_compensating,), dtype=dtype), plan=plan)


def layer_step(
    config: PlannerConfig,
    system: System,
    params: PlannerParams,
    state: LayerState,
    theta: Array,
    omega: Array,
    nominal: Nominal,
    compensate: Array = True,
    remaining: Array | None = None,
    window_model=None,
    peak: Array | None = None,
) -> tuple[Array, LayerState, StepInfo]:
    """One control step of the layer, with the planner the config names (``config.kind``).

    Args:
        config: static sizes and modes.
        system: the limbs.
        params: limits and period.
        state: the layer's carried state (see :func:`init_layer`).
        theta: (c,) measured angles of the compensating limbs (rad).
        omega: (c,) their measured rates (rad/s).
        nominal: planned motion of every limb over the horizon (see :class:`Nominal`).
        compensate: () False turns the layer off (the limbs follow the nominal acceleration).
        remaining: () control periods left in the episode, this one included (default:
            the whole window); a receding-horizon planner scores no period past the end.
        window_model: MJX and receding planners only: a
            :class:`~srl_jax.physics.mjx_scoring.WindowModel` of this window's P + 1 rows
            (:func:`srl_jax.physics.mjx_scoring.window_model`), to search on; default None: every
            plan by inverse dynamics.
        peak: () the uncompensated episode's max |M| (N m), for a receding planner with
            ``peak_guard``: every plan it applies keeps its predicted |M| at or below it
            (default None: no guard; :func:`srl_jax.rollout` passes it). On a future the
            planner does not know, inf (no bound), or with ``sensed_guard`` the step's own
            bound (:func:`srl_jax.control.rollout.sensed_bound`).

    Returns:
        alpha (c,) to apply over [t_k, t_k + dt), the new state, and :class:`StepInfo`.
    """
    theta, omega = _check_step_inputs(config, system, state, theta, omega, nominal)
    check_limits_kept(config, system)
    if config.peak_guard and config.kind != "held" and peak is None:
        raise InputError(
            "peak: value None is not allowed with plan.peak_guard; allowed: the "
            "uncompensated episode's max |M| "
            "(srl_jax.control.rollout.uncompensated_peak), or a config without the guard"
        )
    comp_idx = jnp.asarray(config.compensating)
    key, sample_key = jax.random.split(state.key)
    remaining = config.horizon if remaining is None else remaining
    inputs = StepInputs(
        config,
        system,
        params,
        sample_key,
        state.previous,
        state.plan,
        theta,
        omega,
        nominal,
        jnp.asarray(remaining),
        window_model,
        peak,
    )
    choice, plan = make_planner(config).step(inputs)
    lo, hi, tau = choice.lo, choice.hi, choice.tau
    alpha_nom = nominal.alpha[0, comp_idx]
    a_max, delta = params.alpha_max, params.delta_max
    project = lambda a: jnp.where(lo <= hi, jnp.clip(a, lo, hi), a)  # noqa: E731
    dev0, v0 = theta - nominal.theta[0, comp_idx], omega - nominal.omega[0, comp_idx]

    active = jnp.asarray(compensate)
    if config.activation == "rate":
        rate = _nominal_rise_rate(choice.norm_at, theta, omega, alpha_nom, tau)
        active &= rate > params.rate_threshold
        # Inactive: steer back to the nominal, critically damped, within the feasible set.
        gain = a_max / delta
        back = project(alpha_nom - 2.0 * jnp.sqrt(gain) * v0 - gain * dev0)
    else:
        back = alpha_nom
    back = jnp.where(jnp.asarray(compensate), back, alpha_nom)
    alpha = jnp.where(active, choice.alpha, back)
    # Never a non-finite acceleration: from a NaN or infinite state (a failed sensor) the
    # limbs follow the nominal acceleration, the layer's state is kept, and StepInfo says so.
    finite_in = jnp.all(jnp.isfinite(theta)) & jnp.all(jnp.isfinite(omega))
    finite_in &= jnp.all(jnp.isfinite(nominal.theta)) & jnp.all(jnp.isfinite(nominal.omega))
    valid = finite_in & jnp.all(jnp.isfinite(alpha))
    alpha = jnp.where(valid, alpha, jnp.where(jnp.isfinite(alpha_nom), alpha_nom, 0.0))
    new = LayerState(key=key, previous=alpha, plan=plan)
    new = jax.tree.map(lambda a, b: jnp.where(valid, a, b), new, state._replace(key=key))
    info = StepInfo(
        cost=jnp.where(active & valid, choice.cost, jnp.inf),
        n_feasible=choice.n_feasible,
        active=active & valid,
        fallback=active & valid & choice.fallback,
        invalid=~valid,
    )
    return alpha, new, info


def _check_step_inputs(config, system, state, theta, omega, nominal) -> tuple[Array, Array]:
    """Trace-time checks of one step's shapes (one-line errors naming the argument)."""
    c, n = len(config.compensating), system.n_limbs
    theta, omega = jnp.asarray(theta), jnp.asarray(omega)
    for name, x in (("theta", theta), ("omega", omega), ("state.previous", state.previous)):
        if jnp.shape(x) != (c,):
            raise InputError(
                f"layer_step: {name}: shape {jnp.shape(x)} is not allowed; expected ({c},), "
                "one value per compensating limb"
            )
        if not jnp.issubdtype(jnp.result_type(x), jnp.floating):
            raise InputTypeError(
                f"layer_step: {name}: dtype {jnp.result_type(x)} is not allowed; allowed: "
                "a floating dtype"
            )
    if not isinstance(nominal, Nominal):
        raise InputTypeError(
            f"layer_step: nominal: {type(nominal).__name__} is not allowed; allowed: a "
            "srl_jax.Nominal (see srl_jax.nominal_window)"
        )
    rows = config.horizon + 1
    if nominal.load is not None and jnp.shape(nominal.load.mass)[:1] != (rows,):
        raise InputError(
            f"layer_step: nominal.load.mass: shape {jnp.shape(nominal.load.mass)} is not "
            f"allowed; expected ({rows}, L): horizon + 1 = {rows} rows, one column per load"
        )
    for field in ("theta", "omega", "alpha"):
        shape = jnp.shape(getattr(nominal, field))
        if shape != (rows, n):
            raise InputError(
                f"layer_step: nominal.{field}: shape {shape} is not allowed; expected "
                f"({rows}, {n}): horizon + 1 = {rows} rows (this config's horizon is "
                f"{config.horizon} periods), one column per limb"
            )
    return theta, omega


def _nominal_rise_rate(norm_at, theta, omega, alpha_nom, tau) -> Array:
    """d|M|/dt (N m/s) over the horizon if the compensating limbs keep the nominal acceleration.

    ``rate`` activation compares it with ``rate_threshold``: the layer runs while a sudden
    motion makes the predicted nominal |M| rise faster than that.
    """
    theta_j, omega_j = predict(theta, omega, alpha_nom, tau)
    ends = jnp.asarray([0, tau.shape[0]])
    norm = norm_at(
        ends,
        jnp.stack([theta, theta_j[-1]]),
        jnp.stack([omega, omega_j[-1]]),
        jnp.stack([alpha_nom, alpha_nom]),
    )
    return (norm[1] - norm[0]) / tau[-1]

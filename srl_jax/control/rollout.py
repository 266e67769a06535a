"""A whole episode in one compiled call: ``lax.scan`` over the control steps.

An episode starts the compensating limbs at their nominal initial state (or any other
state), moves the disturbing limb along its known motion, and lets the layer choose the
compensating accelerations every control period dt, integrating each period exactly
(constant acceleration). The series it returns is evaluated at t_k = k dt with the state at
t_k and the accelerations applied from t_k (SPEC section 7).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.control.layer import check_limits_kept, init_layer, layer_step
from srl_jax.core.types import (
    LayerState,
    Nominal,
    PlannerConfig,
    PlannerParams,
    Result,
    Scenario,
    System,
    compensating_in_moving,
    moving,
)
from srl_jax.physics.backend import backend_of, system_moment
from srl_jax.physics.balance import balance_series
from srl_jax.physics.loads import loads_at, take_rows, with_trunk
from srl_jax.physics.mjx_scoring import window_model
from srl_jax.physics.motion import constant_velocity, disturbance_motion
from srl_jax.physics.sensing import sense_trunk
from srl_jax.physics.trunk import trunk_at
from srl_jax.planners import StepInputs, make_planner

__all__ = [
    "BAND_TOLERANCE",
    "Result",
    "Scenario",
    "Summary",
    "deviation_of",
    "episode",
    "evaluate_plan",
    "layer_scan",
    "paper_nominal",
    "rollout",
    "sensed_bound",
    "sensed_peak",
    "start_deviation",
    "summarize",
    "uncompensated",
    "uncompensated_peak",
    "future_known",
    "with_balance",
]

BAND_TOLERANCE = 1e-6
"""Slack (rad) above delta_max before a sample counts as outside the band (round-off)."""


def paper_nominal(
    config: PlannerConfig,
    params: PlannerParams,
    scenario: Scenario,
    t: Array,
    seen_at: Array | None = None,
) -> Nominal:
    """The nominal motion of every limb at times t (...,): arrays (..., n).

    Moving limbs (compensating and passive) at constant velocity from (theta0, omega0);
    the disturbing limb from rest to its target at constant acceleration, then still (SPEC
    section 5). The loads in the limbs' hands (``params.loads``) and the trunk's motion
    (``params.trunk``) at the same times, as a planner at ``seen_at`` expects them
    (:func:`~srl_jax.physics.loads.loads_at`, :func:`~srl_jax.physics.trunk.trunk_at`;
    None: as they are). With ``disturbance_future: predicted`` that planner takes the
    disturbing limb at its state at ``seen_at``, going on at its rate then (its
    acceleration only at ``seen_at`` itself, where it is measured).
    """
    limbs = moving(config)
    n = len(limbs) + 1 + len(config.fixed)  # fixed joints rest at 0
    th_c, om_c, al_c = constant_velocity(scenario.theta0, scenario.omega0, t)
    target, duration = params.disturbance_target, params.disturbance_duration
    if config.disturbance_future == "predicted" and seen_at is not None:
        th_s, om_s, al_s = disturbance_motion(target, duration, seen_at)
        tau = jnp.asarray(t) - seen_at
        th_d = th_s + om_s * tau
        om_d = jnp.broadcast_to(om_s, th_d.shape)
        al_d = jnp.where(jnp.abs(tau) < 1e-6, al_s, 0.0)
    else:
        th_d, om_d, al_d = disturbance_motion(target, duration, t)
    comp = jnp.asarray(limbs)

    def assemble(comp_part, disturbance_part):
        out = jnp.zeros(jnp.shape(t) + (n,), comp_part.dtype)
        return out.at[..., comp].set(comp_part).at[..., config.disturbing].set(disturbance_part)

    return Nominal(
        assemble(th_c, th_d),
        assemble(om_c, om_d),
        assemble(al_c, al_d),
        with_trunk(
            loads_at(params.loads, t, seen_at), trunk_at(params.trunk, t, seen_at, params.dt)
        ),
    )


def future_known(config: PlannerConfig, params: PlannerParams) -> bool:
    """Whether the planner knows the trunk's and the disturbance's motion in advance (static)."""
    trunk = params.trunk
    return config.disturbance_future == "known" and (trunk is None or trunk.future == "known")


def uses_window_model(config: PlannerConfig, system) -> bool:
    """Whether an episode fits a :class:`~srl_jax.physics.mjx_scoring.WindowModel` (static).

    A receding-horizon planner on an MJX model with ``mjx_scoring: quadratic``.
    """
    return (
        config.kind.startswith("rh_")
        and not backend_of(system).closed_form
        and config.mjx_scoring == "quadratic"
    )


def layer_scan(
    config: PlannerConfig,
    system,
    params: PlannerParams,
    key: Array,
    n_steps: int,
    window_at: Callable[[Array], Nominal],
    start,
    measure: Callable,
    advance: Callable,
    outputs: Callable,
    compensate: Array = True,
    model=None,
    peak: Array | None = None,
    peak_at: Callable[[Array, Nominal], tuple[Array, Array]] | None = None,
):
    """The layer over ``n_steps`` control periods: the one episode scan (``lax.scan``).

    At step k the nominal window is ``window_at(k)`` (every limb, rows k..k+H); the
    compensating limbs' measured state is ``measure(carry, window) -> (theta_c, omega_c)``;
    the layer chooses their acceleration (:func:`srl_jax.layer_step`, with the periods left,
    ``n_steps - k``); ``advance(carry, window, alpha_c)`` integrates the period and
    ``outputs(k, window, theta, omega, alpha, info)`` gives the step's series, with every
    limb's state (``theta``, ``omega``, ``alpha`` (n,): the window's first row, the
    compensating limbs' replaced). :func:`rollout` carries the deviation from the paper's
    closed-form nominal; :func:`srl_jax.plan_offline` the limbs' own state along sampled
    trajectories.

    Args:
        config: the planner's static side.
        system: the limbs (either backend).
        params: the planner's numbers.
        key: the PRNG key of the layer's state.
        n_steps: control periods.
        window_at: k -> the :class:`Nominal` window of step k.
        start: the carry before the first step.
        measure: (carry, window) -> the compensating limbs' (theta_c, omega_c).
        advance: (carry, window, alpha_c) -> the carry one period on.
        outputs: (k, window, theta, omega, alpha, info) -> the step's series.
        compensate: () False turns the layer off.
        model: a :class:`~srl_jax.physics.mjx_scoring.WindowModel` of every window's rows
            (MJX receding planners), or None.
        peak: () the uncompensated episode's max |M|, for ``peak_guard`` (or None).
        peak_at: instead of ``peak``, (k, window) -> (the uncompensated twin's |M| now,
            its largest over the window) as a planner at step k sees them
            (:func:`sensed_peak`): step k's bound is :func:`sensed_bound`'s, the largest
            |M| now so far carried by the scan.

    Returns:
        ``outputs``' series, stacked over the steps.
    """
    comp = jnp.asarray(config.compensating)

    def step(carry, k):
        state, layer, *seen = carry
        nominal = window_at(k)
        theta_c, omega_c = measure(state, nominal)
        bound = peak
        if peak_at is not None:
            bound, seen = sensed_bound(peak_at, k, nominal, *seen)
        alpha_c, layer, info = layer_step(
            config,
            system,
            params,
            layer,
            theta_c,
            omega_c,
            nominal,
            compensate,
            n_steps - k,
            None if model is None else model.rows(k, config.horizon + 1),
            bound,
        )
        theta = nominal.theta[0].at[comp].set(theta_c)
        omega = nominal.omega[0].at[comp].set(omega_c)
        alpha = nominal.alpha[0].at[comp].set(alpha_c)
        out = outputs(k, nominal, theta, omega, alpha, info)
        carry = (advance(state, nominal, alpha_c), layer)
        return (carry if peak_at is None else (*carry, seen)), out

    check_limits_kept(config, system, n_steps)
    dtype = jnp.result_type(*jax.tree.leaves(start))
    layer0: LayerState = init_layer(
        key, len(config.compensating), dtype, config=config, params=params
    )
    planner = make_planner(config)
    seen0 = () if peak_at is None else (jnp.asarray(0.0, dtype),)
    if planner.start is not None:  # the first plan, solved before the first step
        nominal = window_at(jnp.asarray(0))
        bound = peak if peak_at is None else sensed_bound(peak_at, 0, nominal, *seen0)[0]
        theta_c, omega_c = measure(start, nominal)
        first = StepInputs(
            config,
            system,
            params,
            layer0.key,
            layer0.previous,
            layer0.plan,
            theta_c,
            omega_c,
            nominal,
            jnp.asarray(n_steps),
            None if model is None else model.rows(jnp.asarray(0), config.horizon + 1),
            bound,
        )
        layer0 = layer0._replace(plan=planner.start(first))
    _, series = jax.lax.scan(step, (start, layer0, *seen0), jnp.arange(n_steps))
    return series


def uncompensated_peak(
    config: PlannerConfig, system: System, params: PlannerParams, scenario: Scenario
) -> Array:
    """() the uncompensated episode's max |M| (N m): ``plan.peak_guard``'s bound.

    Known before the first step (the nominal is known to the end); :func:`rollout` passes
    it to every step, and a caller stepping :func:`~srl_jax.control.layer.layer_step` itself
    with the guard passes it as ``peak``. A load the planner does not know in advance
    counts as it is at the first step (what is known then).
    """
    comp = jnp.asarray(config.compensating)
    dev0, rate0 = start_deviation(config, scenario)
    t = jnp.arange(config.n_steps, dtype=scenario.theta0.dtype) * params.dt
    nominal = paper_nominal(config, params, scenario, t, seen_at=t[0])
    theta_off = nominal.theta.at[:, comp].add(dev0 + rate0 * t[:, None])
    omega_off = nominal.omega.at[:, comp].add(rate0)
    m_off = system_moment(system, theta_off, omega_off, nominal.alpha, nominal.load)
    return jnp.max(jnp.linalg.norm(m_off, axis=-1))


def sensed_peak(
    config: PlannerConfig, system: System, params: PlannerParams, scenario: Scenario
) -> Callable[[Array, Nominal], tuple[Array, Array]]:
    """``plan.sensed_guard``'s bound as a planner that does not know the future sees it.

    Returns (k, window) -> (the uncompensated twin's |M| at t_k, its largest |M| over the
    window's rows inside the episode), both at the loads and trunk of ``window`` (step k's
    nominal window: the trunk as sensed at t_k and predicted from there). The twin is the
    uncompensated episode, the compensating limbs on their nominal from the start's
    deviation (:func:`uncompensated_peak`'s). :func:`layer_scan` bounds step k's plans by the
    larger of the window's largest and the largest |M| at t_j of every step j <= k: what
    is known at t_k of the uncompensated episode's peak. Where the future is known it is
    that peak from the first step (with the window at the episode's end).
    """
    comp = jnp.asarray(config.compensating)
    dev0, rate0 = start_deviation(config, scenario)
    dtype = scenario.theta0.dtype
    j = jnp.arange(config.horizon + 1)

    def peak_at(k: Array, window: Nominal) -> tuple[Array, Array]:
        t = (k + j).astype(dtype) * params.dt
        theta = window.theta.at[:, comp].add(dev0 + rate0 * t[:, None])
        omega = window.omega.at[:, comp].add(rate0)
        m = jnp.linalg.norm(system_moment(system, theta, omega, window.alpha, window.load), axis=-1)
        inside = (j < config.horizon) & (j < config.n_steps - k)  # the period starts
        return m[0], jnp.max(jnp.where(inside, m, 0.0))

    return peak_at


def sensed_bound(
    peak_at: Callable[[Array, Nominal], tuple[Array, Array]], k, window: Nominal, seen: Array
) -> tuple[Array, Array]:
    """Step k's ``plan.sensed_guard`` bound, and the twin's largest |M| now so far.

    ``peak_at``: :func:`sensed_peak`'s; ``seen``: the twin's largest |M| now at the steps
    before k (0 at the first). The bound is the larger of that, the twin's |M| now and its
    largest over ``window`` (step k's nominal window).
    """
    now, ahead = peak_at(k, window)
    seen = jnp.maximum(seen, now)
    return jnp.maximum(seen, ahead), seen


def rollout(
    config: PlannerConfig,
    system: System,
    params: PlannerParams,
    scenario: Scenario,
    key: Array,
) -> Result:
    """Run one episode (pure; jit it or use :func:`episode`).

    A trunk whose future the planner does not know is sensed first: the IMU's readings and
    the filter's estimates over the episode (:func:`~srl_jax.physics.sensing.sense_trunk`).
    """
    if params.trunk is not None and params.trunk.future != "known":
        params = params._replace(trunk=sense_trunk(params.trunk, config.n_steps, params.dt))
    comp = jnp.asarray(config.compensating)
    dtype = scenario.theta0.dtype
    j = jnp.arange(config.horizon + 1, dtype=dtype)
    dev0, rate0 = start_deviation(config, scenario)
    model = None
    if uses_window_model(config, system):
        # The window's model, fitted once for the episode's rows (and the last window's).

        rows = jnp.arange(config.n_steps + config.horizon + 1, dtype=dtype)
        model = window_model(
            config, system, params, paper_nominal(config, params, scenario, rows * params.dt)
        )

    def window_at(k):
        t_k = k.astype(dtype) * params.dt
        return paper_nominal(config, params, scenario, t_k + j * params.dt, seen_at=t_k)

    peak = peak_at = None
    if config.peak_guard:  # a bound known at the first step only if the future is known
        if future_known(config, params):
            peak = uncompensated_peak(config, system, params, scenario)
        elif config.sensed_guard:  # else the bound as the planner can know it
            peak_at = sensed_peak(config, system, params, scenario)
        else:
            peak = jnp.asarray(jnp.inf, dtype)

    def measure(state, nominal):
        dev, dev_rate = state
        return nominal.theta[0, comp] + dev, nominal.omega[0, comp] + dev_rate

    def advance(state, nominal, alpha_c):
        # Exact constant-acceleration integration of the deviation from the nominal (whose
        # acceleration is constant over the period): no drift off an unchanged nominal.
        dev, dev_rate = state
        extra, dt = alpha_c - nominal.alpha[0, comp], params.dt
        return dev + dev_rate * dt + 0.5 * extra * dt**2, dev_rate + extra * dt

    def outputs(k, nominal, theta, omega, alpha, info):
        t_k = k.astype(dtype) * params.dt
        load = take_rows(nominal.load, 0)  # the window's first row: the loads as they are
        if params.trunk is not None:  # and the trunk as it is, not as sensed
            load = with_trunk(load, trunk_at(params.trunk, t_k))
        m = system_moment(system, theta, omega, alpha, load)
        norm = jnp.linalg.norm(m)
        theta_off = nominal.theta[0].at[comp].add(dev0 + rate0 * t_k)
        omega_off = nominal.omega[0].at[comp].add(rate0)
        m_off = system_moment(system, theta_off, omega_off, nominal.alpha[0], load)
        norm_off = jnp.linalg.norm(m_off)
        out = (t_k, theta, omega, alpha, nominal.theta[0], m, norm, norm_off, *info[:4])
        return out if load is None or load.trunk is None else (*out, load.trunk.angle)

    series = layer_scan(
        config,
        system,
        params,
        key,
        config.n_steps,
        window_at,
        (dev0, rate0),
        measure,
        advance,
        outputs,
        scenario.compensate,
        model,
        peak,
        peak_at,
    )
    trunk = series[12] if len(series) > 12 else None
    result = Result(*series[:12], compensating=compensating_mask(config), trunk=trunk)
    return with_balance(system, params, result)


def with_balance(system, params: PlannerParams, result: Result) -> Result:
    """The result with its balance series (:mod:`srl_jax.physics.balance`), if reported.

    At the episode's true loads and trunk (``params.balance`` None: the result as it is).
    """
    if params.balance is None:
        return result
    t = result.t
    load = with_trunk(loads_at(params.loads, t), trunk_at(params.trunk, t))
    series = balance_series(system, params.balance, result.theta, result.omega, result.alpha, load)
    return result._replace(
        com_support=series.com_support,
        margin=series.margin,
        lumbar_total=jnp.linalg.norm(series.lumbar_total, axis=-1),
    )


@functools.partial(jax.jit, static_argnums=0)
def episode(
    config: PlannerConfig,
    system: System,
    params: PlannerParams,
    scenario: Scenario,
    key: Array,
) -> Result:
    """jit-compiled :func:`rollout`: one compiled call per episode (``config`` is static)."""
    return rollout(config, system, params, scenario, key)


def compensating_mask(config: PlannerConfig) -> Array:
    """(n,) True at the limbs the layer may change."""
    n = len(moving(config)) + 1 + len(config.fixed)
    return jnp.zeros(n, bool).at[jnp.asarray(config.compensating)].set(True)


def start_deviation(config: PlannerConfig, scenario: Scenario) -> tuple[Array, Array]:
    """(c,) deviation and rate of the compensating limbs from their nominal at the start."""
    dev, rate = scenario.theta_start - scenario.theta0, scenario.omega_start - scenario.omega0
    if not config.passive:
        return dev, rate
    sel = jnp.asarray(compensating_in_moving(config))
    return dev[sel], rate[sel]


def deviation_of(alpha_extra: Array, dev0: Array, v0: Array, dt: Array) -> tuple[Array, Array]:
    """Deviation and its rate at t_k, k = 0..T, from the extra accelerations (T, c)."""
    v = v0 + dt * jnp.concatenate([jnp.zeros_like(alpha_extra[:1]), jnp.cumsum(alpha_extra, 0)])
    step = v[:-1] * dt + 0.5 * alpha_extra * dt**2
    dev = dev0 + jnp.concatenate([jnp.zeros_like(step[:1]), jnp.cumsum(step, 0)])
    return dev, v


def plan_states(
    config: PlannerConfig, params: PlannerParams, scenario: Scenario, nominal: Nominal, alpha_c
) -> tuple[Array, Array, Array]:
    """Every limb's (theta, omega, alpha) (T, n) at the control steps under a plan (T, c).

    ``nominal``: the paper's nominal at the T steps (:func:`paper_nominal`); the
    compensating limbs start at the scenario's deviation and integrate the plan.
    """
    comp = jnp.asarray(config.compensating)
    dev, v = deviation_of(
        alpha_c - nominal.alpha[:, comp], *start_deviation(config, scenario), params.dt
    )
    theta = nominal.theta.at[:, comp].add(dev[:-1])
    omega = nominal.omega.at[:, comp].add(v[:-1])
    return theta, omega, nominal.alpha.at[:, comp].set(alpha_c)


def evaluate_plan(
    config: PlannerConfig,
    system: System,
    params: PlannerParams,
    scenario: Scenario,
    alpha_c: Array | None = None,
) -> Result:
    """The :class:`Result` of an acceleration plan (T, c) of the compensating limbs.

    ``alpha_c=None`` is the nominal acceleration: the episode with the layer off.
    """
    comp = jnp.asarray(config.compensating)
    dtype = scenario.theta0.dtype
    t = jnp.arange(config.n_steps, dtype=dtype) * params.dt
    nominal = paper_nominal(config, params, scenario, t)
    planned = alpha_c is not None

    def series(alpha_c):
        theta, omega, alpha = plan_states(config, params, scenario, nominal, alpha_c)
        return theta, omega, alpha, system_moment(system, theta, omega, alpha, nominal.load)

    off = series(nominal.alpha[:, comp])
    theta, omega, alpha, m = series(alpha_c) if planned else off
    norm, norm_off = jnp.linalg.norm(m, axis=-1), jnp.linalg.norm(off[3], axis=-1)
    n = config.n_steps
    result = Result(
        t=t,
        theta=theta,
        omega=omega,
        alpha=alpha,
        theta_nominal=nominal.theta,
        moment=m,
        moment_norm=norm,
        moment_norm_off=norm_off,
        cost=norm if planned else jnp.full(n, jnp.inf, dtype),
        n_feasible=jnp.zeros(n, jnp.int32),
        active=jnp.full(n, planned),
        fallback=jnp.zeros(n, bool),
        compensating=compensating_mask(config),
        trunk=None
        if nominal.load is None or nominal.load.trunk is None
        else nominal.load.trunk.angle,
    )
    return with_balance(system, params, result)


def uncompensated(
    config: PlannerConfig, system: System, params: PlannerParams, scenario: Scenario
) -> Result:
    """The episode with the layer off, in closed form (no sampling).

    The compensating limbs keep the nominal acceleration, so their deviation from the
    nominal stays dev_0 + v_0 t: what :func:`rollout` gives with ``compensate=False``.
    """
    return evaluate_plan(config, system, params, scenario)


class Summary(NamedTuple):
    """SPEC section 7's figures of one episode against its uncompensated twin.

    Attributes:
        max_moment: () max over k of |M(t_k)| (N m).
        mean_moment: () mean over k of |M(t_k)| (N m).
        max_moment_off: () the uncompensated twin's max |M| (N m).
        mean_moment_off: () the uncompensated twin's mean |M| (N m).
        max_deviation: (c,) largest |theta - theta_nom| of each compensating limb (rad).
        steps_outside_band: () steps with a compensating limb more than delta_max +
            :data:`BAND_TOLERANCE` off its nominal.
        fallback_steps: () steps where no candidate was feasible and the limbs braked.
    """

    max_moment: Array
    mean_moment: Array
    max_moment_off: Array
    mean_moment_off: Array
    max_deviation: Array
    steps_outside_band: Array
    fallback_steps: Array


def summarize(
    result: Result, reference: Result, compensating: tuple[int, ...], delta_max: Array
) -> Summary:
    """The :class:`Summary` of an episode ``result`` against its uncompensated ``reference``.

    Pure JAX (jit and vmap it): ``srl-jax paper`` and sweeps report the same figures from it.
    """
    comp = jnp.asarray(compensating)
    dev = jnp.abs(result.theta - result.theta_nominal)[..., comp]
    return Summary(
        max_moment=jnp.max(result.moment_norm, axis=-1),
        mean_moment=jnp.mean(result.moment_norm, axis=-1),
        max_moment_off=jnp.max(reference.moment_norm, axis=-1),
        mean_moment_off=jnp.mean(reference.moment_norm, axis=-1),
        max_deviation=jnp.max(dev, axis=-2),
        steps_outside_band=jnp.sum(jnp.any(dev > delta_max + BAND_TOLERANCE, axis=-1), axis=-1),
        fallback_steps=jnp.sum(result.fallback, axis=-1),
    )

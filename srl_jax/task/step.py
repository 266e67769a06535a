r"""One control step's problem over a held acceleration (SPEC section 6): cost and feasibility.

At step k, for the accelerations alpha (c,) of the compensating limbs held over the horizon
tau_j = j dt, j = 1..H,

    minimise   (1/H) sum_j |M(x_j(alpha))|
    subject to alpha in [-alpha_max, alpha_max]^c,
               |theta_j - theta_nom_j| <= delta_max                       (band)
               |dev_H + v |v| / (2 alpha_max)| <= delta_max                (braking)

The constraints are monotone in each limb's acceleration, so the feasible set is a box
[lo, hi] solved once per step (:func:`srl_jax.physics.feasibility.feasible_interval`);
:func:`step_problem` returns it with the cost and a feasibility-aware score. On an MJX model
the joint ranges narrow the box and the actuator limits make candidates infeasible.

The moment is a sum over limbs, so the limbs the layer does not change (the disturbance and
any other) are evaluated once per step (:func:`fixed_moment`), not once per candidate.
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.core.types import Nominal, PlannerConfig, PlannerParams, System
from srl_jax.physics.backend import backend_of
from srl_jax.physics.dynamics import (
    force_at_t10,
    moment_about_t10,
    moment_basis,
    moment_components,
    wrench_basis,
)
from srl_jax.physics.feasibility import feasible_interval, predict
from srl_jax.physics.mjx_backend import mjx_wrench
from srl_jax.physics.mjx_scoring import (
    actuator_limits,
    has_ranges,
    outputs_model,
    range_interval,
    torque_excess,
)
from srl_jax.task.objective import jerk_term, term_bases, term_maps, term_vectors

__all__ = [
    "StepProblem",
    "fixed_moment",
    "norm_model",
    "score_candidates",
    "select_limbs",
    "step_problem",
    "term_models",
]


def select_limbs(system: System, index: tuple[int, ...]) -> System:
    """The sub-system of the limbs at ``index`` (gravity kept)."""
    idx = jnp.asarray(index)
    return system._replace(
        pivot=system.pivot[idx],
        axis=system.axis[idx],
        zero_direction=system.zero_direction[idx],
        com_distance=system.com_distance[idx],
        mass=system.mass[idx],
    )


def _others(config: PlannerConfig, n: int) -> tuple[int, ...]:
    return tuple(i for i in range(n) if i not in config.compensating)


def fixed_moment(config: PlannerConfig, system: System, nominal: Nominal) -> Array:
    """(H + 1, 3) moment of the limbs the layer does not change, at t_k + j dt."""
    others = _others(config, system.n_limbs)
    if not others:
        return jnp.zeros(nominal.theta.shape[:1] + (3,), nominal.theta.dtype)
    sub = select_limbs(system, others)
    idx = jnp.asarray(others)
    return moment_about_t10(
        sub, nominal.theta[:, idx], nominal.omega[:, idx], nominal.alpha[:, idx]
    )


def _fixed_wrench(config: PlannerConfig, system: System, nominal: Nominal) -> Array:
    """(H + 1, 6) wrench (M, F) of the limbs the layer does not change, at t_k + j dt."""
    others = _others(config, system.n_limbs)
    if not others:
        return jnp.zeros(nominal.theta.shape[:1] + (6,), nominal.theta.dtype)
    sub, idx = select_limbs(system, others), jnp.asarray(others)
    state = (nominal.theta[:, idx], nominal.omega[:, idx], nominal.alpha[:, idx])
    return jnp.concatenate([moment_about_t10(sub, *state), force_at_t10(sub, *state)], -1)


def term_models(config: PlannerConfig, system: System, params: PlannerParams, nominal: Nominal):
    """Each wrench term of the objective as (fixed (H + 1, 3), :class:`MomentBasis`).

    Analytic backend only: the term's value at a state is |fixed[row] + basis(state)| with
    the compensating limbs' features in the basis. Without an objective: the moment about
    T10 (:func:`fixed_moment`, :func:`moment_basis`).
    """
    if not config.objective:
        return [
            (
                fixed_moment(config, system, nominal),
                moment_basis(select_limbs(system, config.compensating)),
            )
        ]

    maps = term_maps(config.objective, params.objective, system)
    fixed = _fixed_wrench(config, system, nominal)
    bases = term_bases(maps, wrench_basis(select_limbs(system, config.compensating)))
    return [(fixed @ k.T, basis) for k, basis in zip(maps, bases, strict=True)]


class StepProblem(NamedTuple):
    """One control step's optimisation problem over a held acceleration alpha (c,).

    Attributes:
        cost: alpha -> () horizon-mean |M| (N m), or of the config's objective (plus its
            jerk term), ignoring feasibility (differentiable).
        score: alpha -> () the cost where feasible and finite, +inf elsewhere.
        lo: (c,) lower ends of the exact feasible box.
        hi: (c,) upper ends (lo > hi where a limb has no feasible acceleration).
        tau: (H,) prediction times.
        norm_at: the step's moment model, |M| at given states (see :func:`norm_model`).
        torque_excess: alpha -> () the largest joint force over its actuator limit, minus 1
            (<= 0: within the limits); None where the model has no limits (analytic).
        range_box: (lo, hi) (c,) the accelerations that keep the compensating joints in
            their ranges alone (None without ranges): where the box is empty the range
            wins, so the brake keeps to it.
    """

    cost: Callable[[Array], Array]
    score: Callable[[Array], Array]
    lo: Array
    hi: Array
    tau: Array
    norm_at: Callable
    torque_excess: Callable | None = None
    range_box: tuple[Array, Array] | None = None


def step_problem(
    config: PlannerConfig,
    system,
    params: PlannerParams,
    theta: Array,
    omega: Array,
    nominal: Nominal,
    previous: Array | None = None,
) -> StepProblem:
    """The cost, the feasibility-aware score and the feasible box of one control step.

    Args:
        config: static sizes and modes.
        system: the limbs (either backend).
        params: limits and period.
        theta: (c,) measured angles of the compensating limbs (rad).
        omega: (c,) their measured rates (rad/s).
        nominal: planned motion of every limb over the horizon.
        previous: (c,) the previous step's acceleration, for an objective's jerk term
            (default: 0).
    """
    comp_idx = jnp.asarray(config.compensating)
    tau = params.dt * jnp.arange(1, config.horizon + 1, dtype=theta.dtype)
    theta_nom = nominal.theta[1:, comp_idx]
    omega_nom_end = nominal.omega[-1, comp_idx]
    norm_at = norm_model(config, system, nominal, params)
    rows = jnp.arange(1, config.horizon + 1)
    theta_free, omega_free = predict(theta, omega, jnp.zeros_like(theta), tau)
    lo, hi = feasible_interval(
        theta_free - theta_nom,
        omega_free[-1] - omega_nom_end,
        tau,
        params.alpha_max,
        params.delta_max,
        braking=config.feasibility == "braking",
    )

    def jerk(alpha: Array) -> Array:
        if "jerk" not in config.objective:
            return 0.0

        last = jnp.zeros_like(alpha) if previous is None else previous
        return jerk_term(params.objective, alpha, last, params.dt)

    if not backend_of(system).closed_form:
        free = (theta_free, omega_free)
        return _mjx_step_problem(
            config, system, params, theta, omega, nominal, tau, free, lo, hi, norm_at, jerk
        )

    def cost(alpha: Array) -> Array:
        theta_j, omega_j = predict(theta, omega, alpha, tau)
        value = jnp.mean(norm_at(rows, theta_j, omega_j, jnp.broadcast_to(alpha, theta_j.shape)))
        return value + jerk(alpha)

    def score(alpha: Array) -> Array:
        # The feasible set is the box [lo, hi] (srl_jax.physics.feasibility): testing a candidate
        # against it is the band and braking conditions at every predicted state, solved.
        ok = jnp.all((lo <= alpha) & (alpha <= hi))
        value = cost(alpha)
        return jnp.where(ok & jnp.isfinite(value), value, jnp.inf)

    return StepProblem(cost, score, lo, hi, tau, norm_at)


def _mjx_step_problem(
    config, system, params, theta, omega, nominal, tau, free, lo, hi, norm_at, jerk
):
    """The step problem on an MJX model: its joint ranges and actuator limits too.

    The candidates' wrench and joint forces come from
    :func:`srl_jax.physics.mjx_scoring.outputs_model`
    (``quadratic`` or ``exact``). A compensating joint's range narrows the box
    (:func:`srl_jax.physics.mjx_scoring.range_interval`); a candidate whose inverse-dynamics force
    exceeds a joint's actuator limit at the step's start or a predicted state is infeasible.
    """
    comp_idx = jnp.asarray(config.compensating)
    range_box = None
    if has_ranges(system, config):
        theta_free, omega_free = free  # the step's prediction at zero acceleration
        braking = config.feasibility == "braking"
        range_box = range_interval(
            system, config, theta_free, omega_free[-1], tau, params.alpha_max, braking
        )
        lo, hi = jnp.maximum(lo, range_box[0]), jnp.minimum(hi, range_box[1])
    alpha_nom = nominal.alpha[0, comp_idx]
    outputs = outputs_model(config, system, nominal, theta, omega, tau, alpha_nom, params.alpha_max)
    limit = actuator_limits(system, theta.dtype)
    limited = limit.size > 0

    def evaluate(alpha: Array) -> tuple[Array, Array]:
        wrench, forces = outputs(alpha)
        value = jnp.mean(_wrench_value(config, params, system, wrench)) + jerk(alpha)
        excess = torque_excess(forces, limit) if limited else jnp.asarray(-1.0, value.dtype)
        return value, excess

    def cost(alpha: Array) -> Array:
        return evaluate(alpha)[0]

    def score(alpha: Array) -> Array:
        value, excess = evaluate(alpha)
        ok = jnp.all((lo <= alpha) & (alpha <= hi)) & (excess <= 0.0)
        return jnp.where(ok & jnp.isfinite(value), value, jnp.inf)

    def excess(alpha: Array) -> Array:
        return evaluate(alpha)[1]

    return StepProblem(cost, score, lo, hi, tau, norm_at, excess if limited else None, range_box)


def _wrench_value(config: PlannerConfig, params, system, wrench: Array) -> Array:
    """(...) |M| of wrenches (..., 6), or the sum of the objective's wrench terms."""
    if not config.objective:
        return jnp.linalg.norm(wrench[..., :3], axis=-1)

    vectors = term_vectors(config.objective, params.objective, system, wrench)
    return jnp.sum(jnp.linalg.norm(vectors, axis=-1), -1)


def score_candidates(
    config: PlannerConfig,
    system,
    params: PlannerParams,
    theta: Array,
    omega: Array,
    nominal: Nominal,
    candidates: Array,
    previous: Array | None = None,
) -> Array:
    """Scores (m,) of candidate accelerations (m, c) for one step, in one vmapped call.

    +inf marks an infeasible or non-finite candidate. A candidate's score does not depend
    on the others or on its place in the batch. ``previous``: the previous step's
    acceleration (c,), for an objective's jerk term (default: 0).
    """
    problem = step_problem(config, system, params, theta, omega, nominal, previous)
    return jax.vmap(problem.score)(candidates)


def norm_model(config: PlannerConfig, system, nominal: Nominal, params=None):
    """The step's moment model, ``norm_at(rows, theta_c, omega_c, alpha_c) -> (K,)``.

    |M| at the nominal rows (K,) with the compensating limbs at the given states (K, c) and
    the other limbs on their nominal; with an objective, the sum of its wrench terms
    (:mod:`srl_jax.task.objective`; ``params`` holds their numbers).

    Analytic backend: the other limbs' moment once per step plus the compensating limbs'
    :class:`~srl_jax.physics.dynamics.MomentBasis`, component by component (one basis per term).
    MJX backend: inverse dynamics of the whole model per evaluation.
    """
    comp_idx = jnp.asarray(config.compensating)
    if backend_of(system).closed_form:
        terms = term_models(config, system, params, nominal)

        def analytic(rows, theta_c, omega_c, alpha_c):
            values = []
            for fixed_all, basis in terms:
                parts = moment_components(basis, theta_c, omega_c, alpha_c)
                fixed = fixed_all[rows]
                values.append(
                    jnp.sqrt(sum((fixed[:, k] + part) ** 2 for k, part in enumerate(parts)))
                )
            return functools.reduce(operator.add, values)

        return analytic

    def mjx(rows, theta_c, omega_c, alpha_c):
        theta = nominal.theta[rows].at[:, comp_idx].set(theta_c)
        omega = nominal.omega[rows].at[:, comp_idx].set(omega_c)
        alpha = nominal.alpha[rows].at[:, comp_idx].set(alpha_c)
        return _wrench_value(config, params, system, mjx_wrench(system, theta, omega, alpha))

    return mjx

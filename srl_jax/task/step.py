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

The held acceleration is this planner's decision; what it costs and which are allowed is
the step's :class:`~srl_jax.task.task.Task` (built along the horizon's H + 1 nominal rows):
its stage cost at the H predicted states, its box, band, braking condition, joint ranges and
actuator limits. The limbs the layer does not change (the disturbance and any other) are
evaluated once per step by the task, not once per candidate.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.core.types import Nominal, PlannerConfig, PlannerParams
from srl_jax.physics.feasibility import feasible_interval, predict
from srl_jax.physics.mjx_scoring import outputs_model, range_interval
from srl_jax.task.task import Task, make_task

__all__ = ["StepProblem", "score_candidates", "step_problem"]


class StepProblem(NamedTuple):
    """One control step's optimisation problem over a held acceleration alpha (c,).

    Attributes:
        cost: alpha -> () horizon-mean |M| (N m), or of the config's objective (plus its
            jerk term), ignoring feasibility (differentiable).
        score: alpha -> () the cost where feasible and finite, +inf elsewhere.
        lo: (c,) lower ends of the exact feasible box.
        hi: (c,) upper ends (lo > hi where a limb has no feasible acceleration).
        tau: (H,) prediction times.
        norm_at: the stage cost at given states (:meth:`srl_jax.task.task.Task.norm_at`).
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
    task = make_task(config, system, params, nominal)
    norm_at = task.norm_at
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
        if not task.has_jerk:
            return 0.0

        return task.jerk(alpha, jnp.zeros_like(alpha) if previous is None else previous)

    if task.terms is None:
        free = (theta_free, omega_free)
        return _mjx_step_problem(task, theta, omega, tau, free, lo, hi, jerk)

    def cost(alpha: Array) -> Array:
        theta_j, omega_j = predict(theta, omega, alpha, tau)
        value = jnp.mean(norm_at(rows, theta_j, omega_j, jnp.broadcast_to(alpha, theta_j.shape)))
        if task.has_balance:
            value = value + jnp.mean(task.balance_at(rows, theta_j, omega_j))
        return value + jerk(alpha)

    def score(alpha: Array) -> Array:
        # The feasible set is the box [lo, hi] (srl_jax.physics.feasibility): testing a candidate
        # against it is the band and braking conditions at every predicted state, solved.
        ok = jnp.all((lo <= alpha) & (alpha <= hi))
        value = cost(alpha)
        return jnp.where(ok & jnp.isfinite(value), value, jnp.inf)

    return StepProblem(cost, score, lo, hi, tau, norm_at)


def _mjx_step_problem(task: Task, theta, omega, tau, free, lo, hi, jerk):
    """The step problem on an MJX model: its joint ranges and actuator limits too.

    The candidates' wrench and joint forces come from
    :func:`srl_jax.physics.mjx_scoring.outputs_model`
    (``quadratic`` or ``exact``). A compensating joint's range narrows the box
    (:func:`srl_jax.physics.mjx_scoring.range_interval`); a candidate whose inverse-dynamics force
    exceeds a joint's actuator limit at the step's start or a predicted state is infeasible.
    """
    config, system, params, nominal = task.config, task.system, task.params, task.nominal
    comp_idx = jnp.asarray(config.compensating)
    range_box = None
    if task.ranged:
        theta_free, omega_free = free  # the step's prediction at zero acceleration
        braking = config.feasibility == "braking"
        range_box = range_interval(
            system, config, theta_free, omega_free[-1], tau, params.alpha_max, braking
        )
        lo, hi = jnp.maximum(lo, range_box[0]), jnp.minimum(hi, range_box[1])
    alpha_nom = nominal.alpha[0, comp_idx]
    outputs = outputs_model(config, system, nominal, theta, omega, tau, alpha_nom, params.alpha_max)
    limited = task.limited

    def evaluate(alpha: Array) -> tuple[Array, Array]:
        wrench, forces = outputs(alpha)
        # The wrench's rows are the nominal's 1..H (the predicted states).
        rows = jnp.arange(1, wrench.shape[-2] + 1)
        value = jnp.mean(task.wrench_norm(wrench, rows)) + jerk(alpha)
        if task.has_balance:
            theta_j, omega_j = predict(theta, omega, alpha, tau)
            value = value + jnp.mean(task.balance_at(rows, theta_j, omega_j))
        excess = task.excess(forces) if limited else jnp.asarray(-1.0, value.dtype)
        return value, excess

    def cost(alpha: Array) -> Array:
        return evaluate(alpha)[0]

    def score(alpha: Array) -> Array:
        value, excess = evaluate(alpha)
        ok = jnp.all((lo <= alpha) & (alpha <= hi)) & (excess <= 0.0)
        return jnp.where(ok & jnp.isfinite(value), value, jnp.inf)

    def excess(alpha: Array) -> Array:
        return evaluate(alpha)[1]

    norm_at = task.norm_at
    return StepProblem(cost, score, lo, hi, tau, norm_at, excess if limited else None, range_box)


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

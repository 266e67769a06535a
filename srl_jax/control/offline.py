r"""The offline optimum: the whole episode's accelerations optimised at once.

With the compensating limbs' accelerations alpha (T, c) as the unknowns (T control steps),
the deviation from the nominal is linear in them,

    dev_k = dev_0 + v_0 k dt + dt^2 sum_{i<k} (k - i - 1/2) (alpha_i - alpha_nom_i),

so the problem

    minimise   J(alpha) = (1/T) sum_k |M(t_k)|      (or a smooth max, below)
    subject to |alpha_k| <= alpha_max,  |dev_k| <= delta_max,  k = 1..T

is a smooth objective over a polytope. It is solved by an augmented Lagrangian method
(Hestenes-Powell-Rockafellar): the band's 2 T c linear inequalities g(alpha) <= 0 enter

    L_rho(alpha, lambda) = J(alpha) + (rho/2) sum max(0, g + lambda/rho)^2,

(the box, and by default the braking condition at the episode's end, are constraints too)
which is minimised by L-BFGS (``optax.lbfgs``); then lambda <- max(0, lambda + rho g) and
rho grows geometrically. The series is the stage cost of the episode's
:class:`~srl_jax.task.task.Task` (:meth:`~srl_jax.task.task.Task.series`), evaluated
exactly as an online episode's (state at t_k, accelerations applied from t_k).
``objective="max"`` minimises the smooth maximum tau log mean exp(|M|/tau) instead.
With a config's objective (:mod:`srl_jax.task.objective`) |M(t_k)| is replaced by the step's
objective, the same the online layer minimises: the optimum is its reference.

On an MJX model the task's other constraints are kept too, as the online planners keep
them: each compensating joint's range (|theta_k - mid| <= half at every step and, with
``terminal_braking``, able to stop inside it at the end) and each joint's actuator limit
(|tau_k| / limit <= 1 at every step, from inverse dynamics). Before issue 26 the optimum
dropped both; on a model without ranges or limits nothing changes.

It is a reference, not a certificate: the problem is not convex (|M| is trigonometric in the
angles), so it is solved from several starts (no compensation, and the online layer's
plan) and the best feasible result is kept. Unlike the online layer it needs the braking
condition only at the episode's end (``terminal_braking``, on by default: without it the
optimum may end the episode leaving the band at speed, which no online plan may).
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax import Array

from srl_jax.control.rollout import (
    deviation_of,
    evaluate_plan,
    paper_nominal,
    plan_states,
    start_deviation,
)
from srl_jax.core.types import PlannerConfig, PlannerParams, Result, Scenario, System
from srl_jax.physics.feasibility import stopping_point
from srl_jax.planners.refine import lbfgs
from srl_jax.task.task import make_task

__all__ = [
    "VIOLATION_TOLERANCE",
    "EpisodeProblem",
    "OptimumSettings",
    "SharedPlans",
    "augmented_lagrangian",
    "deviation_of",
    "episode_problem",
    "evaluate_plan",
    "optimise_episode",
    "progress_bar",
    "shared_prefix_problem",
    "solve_optimum",
    "solve_shared_prefix",
]


class OptimumSettings(NamedTuple):
    """Settings of the augmented Lagrangian (static).

    Attributes:
        objective: ``mean`` (mean |M|) or ``max`` (its smooth surrogate).
        terminal_braking: also require the braking condition at the episode's end, as the
            online layer always does (the fair comparison; default).
        outer: multiplier updates.
        inner: L-BFGS iterations per update.
        rho0: initial penalty weight.
        rho_growth: penalty growth when the violation has not shrunk enough.
        shrink: the factor by which each update must shrink the violation.
        smooth_max_nm: temperature of the smooth max (N m).
        progress: report each multiplier update (objective, violation) to the bar of
            :func:`progress_bar` (a host callback; off: the same compiled solver as ever).
    """

    objective: str = "mean"
    terminal_braking: bool = True
    outer: int = 40
    inner: int = 150
    rho0: float = 100.0
    rho_growth: float = 2.0
    shrink: float = 0.5
    smooth_max_nm: float = 0.5
    progress: bool = False


_BARS: list = []


def _report(value, violation) -> None:
    if _BARS:
        bar = _BARS[-1]
        bar.set_postfix_str(f"objective {float(value):.4f} N m, violation {float(violation):.2e}")
        bar.update(1)


@contextlib.contextmanager
def progress_bar(total: int, desc: str = "offline optimum"):
    """A tqdm bar that solvers with ``OptimumSettings(progress=True)`` advance."""
    from tqdm.auto import tqdm

    with tqdm(total=total, desc=desc, unit="update") as bar:
        _BARS.append(bar)
        try:
            yield bar
        finally:
            _BARS.remove(bar)


def _objective(settings: OptimumSettings, norm: Array) -> Array:
    if settings.objective == "max":
        tau = settings.smooth_max_nm
        return tau * jax.nn.logsumexp(norm / tau, b=1.0 / norm.shape[0])
    return jnp.mean(norm)


class EpisodeProblem(NamedTuple):
    """The offline problem of one episode over the plan alpha (T, c).

    Attributes:
        objective: alpha -> () the episode's objective (the task's stage cost, its mean or
            smooth max).
        constraints: alpha -> (G,) every constraint g(alpha) <= 0: the band, the box, the
            terminal braking condition, and on an MJX model the ranges (rad) and the
            actuator limits (the force's fraction of its limit, minus 1).
    """

    objective: Callable[[Array], Array]
    constraints: Callable[[Array], Array]


def episode_problem(
    config: PlannerConfig,
    settings: OptimumSettings,
    system,
    params: PlannerParams,
    scenario: Scenario,
) -> EpisodeProblem:
    """The objective and the constraints the optimum solves, from the episode's Task."""
    dtype = scenario.theta0.dtype
    a_max, delta = params.alpha_max, params.delta_max
    comp = jnp.asarray(config.compensating)
    t = jnp.arange(config.n_steps, dtype=dtype) * params.dt
    nominal = paper_nominal(config, params, scenario, t)
    alpha_nom = nominal.alpha[:, comp]
    dev0, v0 = start_deviation(config, scenario)
    # The task along the episode's T steps and its end (the ranges' last row).
    t_end = jnp.arange(config.n_steps + 1, dtype=dtype) * params.dt
    task = make_task(config, system, params, paper_nominal(config, params, scenario, t_end))

    def objective(alpha):
        states = plan_states(config, params, scenario, nominal, alpha)
        return _objective(settings, task.series(*states))

    def constraints(alpha):
        dev, v = deviation_of(alpha - alpha_nom, dev0, v0, params.dt)
        parts = [dev[1:] - delta, -dev[1:] - delta, alpha - a_max, -alpha - a_max]
        if settings.terminal_braking:
            stop = dev[-1] + v[-1] * jnp.abs(v[-1]) / (2.0 * a_max)
            parts += [stop - delta, -stop - delta]
        if task.ranged:  # each compensating joint's range, a band about its middle
            mid, half = task.range_band(dev.dtype)
            at = task.nominal.theta[:, comp] + dev - mid
            parts += [at[1:] - half, -at[1:] - half]
            if settings.terminal_braking:
                rate = task.nominal.omega[-1, comp] + v[-1]
                stop = stopping_point(at[-1], rate, a_max)
                parts += [stop - half, -stop - half]
        if task.limited:  # every joint force within its actuator limit, at every step
            forces = task.joint_forces(*plan_states(config, params, scenario, nominal, alpha))
            parts += [jnp.abs(forces) / task.limits(forces.dtype) - 1.0]
        return jnp.concatenate([p.ravel() for p in parts])

    return EpisodeProblem(objective, constraints)


@functools.partial(jax.jit, static_argnums=(0, 1))
def solve_optimum(
    config: PlannerConfig,
    settings: OptimumSettings,
    system: System,
    params: PlannerParams,
    scenario: Scenario,
    alpha_init: Array,
) -> tuple[Array, Array, Array]:
    """Augmented-Lagrangian solution from ``alpha_init`` (T, c).

    Every constraint of :func:`episode_problem` (box, band, terminal braking; an MJX model's
    ranges and actuator limits) is an inequality g(alpha) <= 0 in the augmented Lagrangian;
    each subproblem is minimised by ``optax.lbfgs`` (zoom line search, its loop bounded:
    :func:`srl_jax.planners.refine.lbfgs`), which copes with the poor scaling of
    accelerations that act through double integration.

    Returns:
        The plan (T, c), its objective, and its largest constraint violation (>= 0; rad for
        the band and the ranges, rad/s^2 for the box, a fraction for an actuator limit).
    """
    objective, constraints = episode_problem(config, settings, system, params, scenario)
    return augmented_lagrangian(objective, constraints, alpha_init, settings)


def augmented_lagrangian(
    objective: Callable, constraints: Callable, x_init, settings: OptimumSettings
) -> tuple:
    """Minimise ``objective(x)`` subject to ``constraints(x) <= 0`` from ``x_init`` (a pytree).

    The multiplier loop of :func:`solve_optimum` (``settings.outer`` updates of
    ``settings.inner`` L-BFGS iterations each), for any smooth problem over the plan.

    Returns:
        x, its objective, and its largest constraint violation (>= 0).
    """

    def lagrangian(x, lam, rho):
        g = constraints(x)
        shifted = jnp.maximum(0.0, g + lam / rho)
        return objective(x) + 0.5 * rho * jnp.sum(shifted**2) - 0.5 * jnp.sum(lam**2) / rho

    optimizer = lbfgs()

    def minimise(x, lam, rho):
        f = lambda y: lagrangian(y, lam, rho)  # noqa: E731
        value_and_grad = optax.value_and_grad_from_state(f)

        def body(carry, _):
            y, state = carry
            value, grad = value_and_grad(y, state=state)
            updates, state = optimizer.update(grad, state, y, value=value, grad=grad, value_fn=f)
            return (optax.apply_updates(y, updates), state), None

        (x, _), _ = jax.lax.scan(body, (x, optimizer.init(x)), None, length=settings.inner)
        return x

    def outer(carry, _):
        x, lam, rho, last = carry
        x = minimise(x, lam, rho)
        g = constraints(x)
        lam = jnp.maximum(0.0, lam + rho * g)
        violation = jnp.max(jnp.maximum(g, 0.0))
        # Raise the penalty only while the violation does not shrink fast enough.
        rho = jnp.where(violation > settings.shrink * last, rho * settings.rho_growth, rho)
        if settings.progress:
            jax.debug.callback(_report, objective(x), violation)
        return (x, lam, rho, jnp.minimum(violation, last)), None

    g0 = constraints(x_init)
    carry = (
        x_init,
        jnp.zeros_like(g0),
        jnp.asarray(settings.rho0, g0.dtype),
        jnp.asarray(jnp.inf, g0.dtype),
    )
    (x, _, _, _), _ = jax.lax.scan(outer, carry, None, length=settings.outer)
    violation = jnp.max(jnp.maximum(constraints(x), 0.0))
    return x, objective(x), violation


class SharedPlans(NamedTuple):
    """The unknowns of :func:`shared_prefix_problem`.

    Attributes:
        prefix: (k, c) the accelerations of the first k steps, the same in every future.
        suffix: (F, T - k, c) each future's accelerations after them.
    """

    prefix: Array
    suffix: Array

    def plans(self) -> Array:
        """(F, T, c): each future's whole plan."""
        n = self.suffix.shape[0]
        prefix = jnp.broadcast_to(self.prefix, (n, *self.prefix.shape))
        return jnp.concatenate([prefix, self.suffix], axis=1)


def shared_prefix_problem(
    config: PlannerConfig,
    settings: OptimumSettings,
    system,
    futures: PlannerParams,
    scenario: Scenario,
    references: Array,
    worst: bool = False,
) -> EpisodeProblem:
    r"""The best plans that cannot tell F futures apart for their first k steps.

    ``futures`` holds F planner parameters stacked on a leading axis (the same system and
    start, other trunk motions, say); a :class:`SharedPlans` x gives each future f its plan
    alpha_f, the same in every future until step k (a non-anticipativity constraint). The
    problem

        minimise  (1/F) sum_f J_f(alpha_f) / references_f
        subject to every future's constraints of :func:`episode_problem`

    bounds any planner that sees nothing of which future it is in before step k: for every
    such plan the largest ratio is at least the mean ratio, so at least this problem's
    minimum. ``worst``: minimise the largest ratio instead, in epigraph form over
    (:class:`SharedPlans`, s),

        minimise  s   subject to   J_f(alpha_f) / references_f <= s  for every f

    and every future's constraints: its minimum is the least largest ratio any such plan
    reaches, at least the mean's bound, and reached by the plans it returns. Like the
    optimum both are solved locally (the problem is not convex): a bound holds as far as
    the local minimum is the global one. The objective is kept in the references' units
    (times their mean), as the optimum's is.
    """
    scale = jnp.mean(references)

    def ratios(plans: SharedPlans) -> Array:
        values = _per_future(
            "objective", config, settings, system, futures, scenario, plans.plans()
        )
        return values / references

    def constraints_of(plans: SharedPlans) -> Array:
        g = _per_future("constraints", config, settings, system, futures, scenario, plans.plans())
        return g.ravel()

    if not worst:
        return EpisodeProblem(lambda x: jnp.mean(ratios(x)) * scale, constraints_of)

    def constraints(x: tuple[SharedPlans, Array]) -> Array:
        plans, s = x
        return jnp.concatenate([constraints_of(plans), ratios(plans) - s])

    return EpisodeProblem(lambda x: x[1] * scale, constraints)


def _per_future(name: str, config, settings, system, futures, scenario, plans: Array) -> Array:
    """Each future's :func:`episode_problem` ``name`` (objective, constraints) at its plan."""

    def one(params, alpha):
        return getattr(episode_problem(config, settings, system, params, scenario), name)(alpha)

    return jax.vmap(one)(futures, plans)


@functools.partial(jax.jit, static_argnums=(0, 1), static_argnames=("worst",))
def solve_shared_prefix(
    config: PlannerConfig,
    settings: OptimumSettings,
    system: System,
    futures: PlannerParams,
    scenario: Scenario,
    references: Array,
    prefix: Array,
    suffix: Array,
    worst: bool = False,
) -> tuple[Array, Array, Array]:
    """Solve :func:`shared_prefix_problem` by the augmented Lagrangian.

    It starts from ``prefix`` (k, c) and ``suffix`` (F, T - k, c) (with ``worst``, and
    the start's largest ratio as s).

    Returns:
        The plans (F, T, c), each future's objective over its reference (F,; their mean is
        the bound, or with ``worst`` their max), and the largest constraint violation
        (>= 0, as :func:`solve_optimum`'s).
    """
    problem = shared_prefix_problem(
        config, settings, system, futures, scenario, references, worst=worst
    )
    x = SharedPlans(prefix, suffix)
    if worst:
        values = _per_future("objective", config, settings, system, futures, scenario, x.plans())
        x = (x, jnp.max(values / references))
    x, _, violation = augmented_lagrangian(problem.objective, problem.constraints, x, settings)
    plans = (x[0] if worst else x).plans()
    values = _per_future("objective", config, settings, system, futures, scenario, plans)
    return plans, values / references, violation


VIOLATION_TOLERANCE = 1e-7
"""Largest constraint violation (rad, rad/s^2; a joint force's fraction of its actuator
limit) at which a solution counts as feasible."""


def optimise_episode(
    config: PlannerConfig,
    system: System,
    params: PlannerParams,
    scenario: Scenario,
    starts: Array,
    settings: OptimumSettings | None = None,
) -> tuple[Result, Array, Array]:
    """The best feasible solution over several starts (S, T, c).

    Returns:
        Its :class:`~srl_jax.core.types.Result`, its objective and its violation.
    """
    settings = OptimumSettings() if settings is None else settings
    solve = jax.vmap(solve_optimum, in_axes=(None, None, None, None, None, 0))
    plans, values, violations = solve(config, settings, system, params, scenario, starts)
    ranked = jnp.where(violations <= VIOLATION_TOLERANCE, values, jnp.inf)
    best = jnp.argmin(jnp.where(jnp.isfinite(ranked).any(), ranked, violations))
    result = evaluate_plan(config, system, params, scenario, plans[best])
    return result, values[best], violations[best]

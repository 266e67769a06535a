r"""A receding plan's window: a plan of the compensating limbs, filtered and scored by the task.

Kept apart from the planners (as hydrax keeps ``Task`` apart from its controllers), and
scored by the step's :class:`~srl_jax.task.task.Task` (the same stage cost and constraints
as the held step's and the offline optimum's): a planner proposes relative accelerations
r (P, c) for the P control periods of the window, one per period (the limbs' accelerations
minus the nominal's); the window makes them feasible
(:func:`srl_jax.physics.feasibility.filter_plan`: the box, the band at every instant, the
braking condition at every period's end) and scores the feasible plan by

    J(r) = sum_j w_j |M(x_j, alpha_j)| / sum_j w_j,    j = 0..P-1,

the moment at each period's start with the acceleration applied from it, exactly as an
episode reports it (SPEC section 7). w_j = 1 for the periods inside the episode and 0
beyond its end, so a window that reaches the end scores the rest of the episode exactly.
The other limbs (the disturbance among them) follow their nominal motion over the window.

With an objective (:mod:`srl_jax.task.objective`) |M| is the sum of its wrench terms, and its
jerk term adds w |alpha_j - alpha_{j-1}| / dt to period j, alpha_{-1} being the previous
step's acceleration.

On an MJX model with joint ranges and actuator limits the task keeps them too: a
compensating joint's range is a second band of the filter (about the range's fixed middle),
and a plan whose inverse-dynamics force exceeds a joint's actuator limit at a period's
start inside the episode is infeasible (cost +inf), as a held planner's candidate is.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from srl_jax.physics.feasibility import filter_plan, period_interval, predict, stopping_point
from srl_jax.physics.loads import take_rows
from srl_jax.physics.mjx_backend import mjx_outputs
from srl_jax.physics.mjx_scoring import select_outputs, window_outputs, wrench_size
from srl_jax.physics.trunk import hedged_futures
from srl_jax.task.task import RowBlocks, Task

__all__ = ["SMOOTHING_NM", "PlanEvaluation", "WindowTask", "hedged_window", "window_task"]

SMOOTHING_NM = 0.01
"""The smooth cost's |M| is sqrt(|M|^2 + s^2) with this s (N m), so that its gradient is
defined where the load vanishes. Kept small: where the offline optimum's mean |M| is below
1 N m, a larger s (0.5 N m) moves the smoothed optimum away from the exact one (measured:
the worst ratio to the optimum over 40 random states rose from 1.19 to 1.21). Plans are
compared by the exact cost."""


class PlanEvaluation(NamedTuple):
    """A plan made feasible and scored.

    Attributes:
        cost: () J (N m), +inf where the plan could not be made feasible or is not finite.
        r: (P, c) the feasible relative accelerations.
        ok: () whether every period had a feasible acceleration (and, on a model with
            actuator limits, the plan keeps within them).
        excess: () the largest joint force over its actuator limit, minus 1, over the
            window's periods inside the episode (<= 0: within the limits; -1 without);
            with a peak bound, the larger of that and |M|'s excess over the bound.
        top: () with a peak bound, the plan's largest |M| (N m) at a period's start inside
            the episode (the bound a ratchet keeps); None without one.
    """

    cost: Array
    r: Array
    ok: Array
    excess: Array
    top: Any = None


class WindowTask(NamedTuple):
    """One step's task over a window of P periods.

    Attributes:
        evaluate: r (P, c) -> :class:`PlanEvaluation` (filtered, then scored).
        smooth_cost: r (P, c) -> () J of r as it is, unfiltered, with |M| smoothed by
            :data:`SMOOTHING_NM` (for gradients).
        project: r (P, c) -> the filtered r (P, c).
        alpha_nom: (P, c) the compensating limbs' nominal accelerations.
        lo, hi: (c,) the first period's feasible relative accelerations.
        weight: (P,) the weight of each period (0 past the episode's end).
        norm_at: the task's stage cost at given states (:meth:`~srl_jax.task.task.Task.norm_at`).
        v0: (c,) the compensating limbs' relative rate now (their rate minus the nominal's).
        limited: (static) whether plans must keep a bound that may leave none feasible: a
            model's actuator limits, or the peak guard's bound on |M|.
        evaluate_exact: where ``evaluate`` is a model's (a
            :class:`~srl_jax.physics.mjx_scoring.WindowModel`), the same by inverse dynamics;
            None where ``evaluate`` is exact.
        smooth_excess: r (P, c) -> () the squared excess over every bound ``evaluate``
            checks, of r as it is (for gradient steps towards the bounds): the joint
            forces over their actuator limits on the rows it checks (the period starts
            inside the episode, the first period's end, braking after a window that ends
            inside it), and with a peak, |M| over it at the period starts inside the
            episode; None without actuator limits.
    """

    evaluate: Callable[[Array], PlanEvaluation]
    smooth_cost: Callable[[Array], Array]
    project: Callable[[Array], Array]
    alpha_nom: Array
    lo: Array
    hi: Array
    weight: Array
    norm_at: Callable
    v0: Array
    limited: bool = False
    evaluate_exact: Callable[[Array], PlanEvaluation] | None = None
    smooth_excess: Callable[[Array], Array] | None = None


def _mjx_window(task: Task, model=None) -> Callable[..., tuple]:
    """Each wrench term's square (P,) and the limited joints' forces (P (+ 2), m), MJX model.

    From the compensating joints' deviation, relative rate and relative acceleration
    (P, c) each at the window's period starts, and optionally ``extra`` = (rows (E,),
    deviation, rate, acceleration (E, c) each): more states, the other limbs at those
    nominal rows (0..P), for the forces only. By inverse dynamics, one call per row, or
    from a :class:`~srl_jax.physics.mjx_scoring.WindowModel` of the window's P + 1 rows.
    """
    config, system, nominal = task.config, task.system, task.nominal
    periods = config.horizon
    comp = jnp.asarray(config.compensating)
    n_wrench = wrench_size(config)

    def outputs(dev, v, r, extra=None):
        rows = jnp.arange(periods)
        if extra is not None:
            rows = jnp.concatenate([rows, extra[0]])
            dev, v, r = (
                jnp.concatenate([x, y]) for x, y in zip((dev, v, r), extra[1:], strict=True)
            )
        if model is None:
            state = [
                x[rows].at[:, comp].add(y) for x, y in zip(nominal[:3], (dev, v, r), strict=True)
            ]
            load = take_rows(nominal.load, rows)
            out = select_outputs(config, system, mjx_outputs(system, *state, load))
        else:
            out = window_outputs(jax.tree.map(lambda x: x[rows], model), dev, v, r)
        wrench, forces = out[:periods, :n_wrench], out[:, n_wrench:]
        return task.wrench_squares(wrench, rows[:periods]), forces

    return outputs


def _braking_tail(dev, v, alpha_max) -> tuple[Array, Array, Array]:
    """Relative states (2, c) of braking at alpha_max to relative rest: half-way, stopped.

    Half-way the limb is at half its stopping time, braking; stopped, it holds relative
    rest (the acceleration of the tail's second row is the nominal's).
    """
    brake = -alpha_max * jnp.sign(v)
    half_t = 0.5 * jnp.abs(v) / alpha_max
    mid = dev + v * half_t + 0.5 * brake * half_t**2
    theta = jnp.stack([mid, stopping_point(dev, v, alpha_max)])
    omega = jnp.stack([0.5 * v, jnp.zeros_like(v)])
    return theta, omega, jnp.stack([brake, jnp.zeros_like(v)])


def _window_ranges(task: Task, dtype) -> tuple[Array, ...] | None:
    """The compensating joints' ranges, as ``feasibility.filter_plan`` takes them.

    None where no compensating joint has a range.
    """
    if not task.ranged:
        return None
    comp = jnp.asarray(task.config.compensating)
    mid, half = task.range_band(dtype)
    rows = task.config.horizon + 1
    nominal = task.nominal
    return (
        nominal.theta[:rows, comp] - mid,
        nominal.omega[:rows, comp],
        nominal.alpha[: rows - 1, comp],
        half,
    )


def window_task(
    task: Task,
    theta,
    omega,
    remaining,
    previous=None,
    model=None,
    peak=None,
    futures: int = 1,
    stride: int = 1,
) -> WindowTask:
    """The window's task of one step: a plan r (P, c) filtered and scored by ``task``.

    Args:
        task: the step's :class:`~srl_jax.task.task.Task` along the window's P + 1 nominal
            rows (t_k + j dt, j = 0..P; P = ``task.config.horizon``).
        theta: (c,) measured angles of the compensating limbs (rad).
        omega: (c,) their measured rates (rad/s).
        remaining: () periods left in the episode, this one included.
        previous: (c,) the previous step's acceleration, for an objective's jerk term
            (default: 0).
        model: MJX only, a :class:`~srl_jax.physics.mjx_scoring.WindowModel` of the window's
            P + 1 rows: ``evaluate`` and ``smooth_cost`` use it, ``evaluate_exact`` runs
            inverse dynamics (default None: ``evaluate`` does).
        peak: () a bound on |M| (N m): a plan whose |M| exceeds it at a period's start
            inside the episode is infeasible (``excess`` then includes its excess over it,
            relative), the uncompensated episode's peak with ``peak_guard``; None: no bound.
            For a config without an objective (|M| is the cost's only term).
        futures: (static) analytic backend: ``task``'s rows are this many blocks of the
            same nominal, each with its own trunk (:func:`hedged_window`): the window's P +
            1 rows, then each hedge's every ``stride``-th of them. A plan is filtered once
            and scored on every block (a hedge at every ``stride``-th period start), its
            cost the mean of the blocks' costs, its ``top`` and ``excess`` the largest.
        stride: (static) with ``futures`` > 1, the hedges' rows: every this many periods.
    """
    config, params, nominal = task.config, task.params, task.nominal
    comp = jnp.asarray(config.compensating)
    periods = config.horizon
    theta_nom = nominal.theta[:periods, comp]
    omega_nom = nominal.omega[:periods, comp]
    alpha_nom = nominal.alpha[:periods, comp]
    a_max, delta, dt = params.alpha_max, params.delta_max, params.dt
    dev0, v0 = theta - theta_nom[0], omega - omega_nom[0]
    box_lo, box_hi = -a_max - alpha_nom, a_max - alpha_nom
    rows = jnp.arange(periods)
    weight = (rows < remaining).astype(theta.dtype)
    ranges = _window_ranges(task, theta.dtype)
    exact = fast = limit = None
    # The task's rows a plan is scored at: the window's P, then each hedge's every
    # stride-th period start in its block of rows (:func:`hedged_window`).
    n_hedges = futures - 1
    coarse = np.arange(0, periods, stride)
    scored = rows
    if n_hedges:  # the expected trunk's P + 1 rows, then the hedges' blocks, alike
        block = (nominal.theta.shape[0] - periods - 1) // n_hedges
        starts = periods + 1 + block * np.arange(n_hedges)[:, None]
        scored = jnp.concatenate([rows, jnp.asarray((starts + np.arange(len(coarse))).ravel())])

    # (..., P) at the window's rows -> the scored rows (K,)
    spread = RowBlocks(periods, n_hedges, stride) if n_hedges else (lambda x, axis=-1: x)

    def split(x: Array) -> list[tuple[Array, Array]]:
        """A value at the scored rows (K,): per future (values, weights) of its rows."""
        if not n_hedges:
            return [(x, weight)]
        expected, hedges = spread.blocks(x)
        return [(expected, weight), (hedges, weight[coarse])]

    def block_costs(blocks) -> list[Array]:  # each future's weighted mean, () or (F - 1,)
        return [jnp.sum(w * n, -1) / jnp.maximum(jnp.sum(w), 1.0) for n, w in blocks]

    def mean_cost(costs: list[Array]) -> Array:  # the futures' mean of their costs
        if len(costs) == 1:
            return costs[0]
        return jnp.mean(jnp.concatenate([jnp.atleast_1d(c) for c in costs]))

    def largest(blocks, value) -> Array:  # the largest of value(n, w) over the futures
        return functools.reduce(jnp.maximum, [jnp.max(value(n, w)) for n, w in blocks])

    if task.terms is not None:

        def squares(theta_c, omega_c, alpha_c):  # limb-major (c, P) each
            return task.squares(
                scored, theta_c, omega_c, alpha_c, limb_axis=0, spread=spread if n_hedges else None
            )

    elif n_hedges:
        raise ValueError("window_task: futures > 1 is for the analytic backend only")

    else:
        exact = _mjx_window(task)
        fast = exact if model is None else _mjx_window(task, model)
        limit = task.limits(theta.dtype) if task.limited else None
    jerk = task.has_jerk
    balance = task.has_balance
    last = jnp.zeros_like(theta) if previous is None else previous
    # Round-off between the plan's |M| and the uncompensated twin's: the nominal
    # continuation at the first step is the twin, computed another way.
    peak_tolerance = 1000 * jnp.finfo(theta.dtype).eps

    def jerk_cost(r: Array) -> Array:  # (P,) from the plan's accelerations (P, c)
        alpha = alpha_nom + r
        before = jnp.concatenate([last[None], alpha[:-1]])
        return task.jerk(alpha, before)

    nom_t = (theta_nom.T, omega_nom.T, alpha_nom.T)
    lo, hi = period_interval(dev0, v0, dt, box_lo[0], box_hi[0], a_max, delta)
    if ranges is not None:  # and the range's, about its middle (filter_plan's first period)
        (offset, rate, accel), half = (x[0] for x in ranges[:3]), ranges[3]
        r_lo, r_hi = period_interval(
            dev0 + offset, v0 + rate, dt, box_lo[0] + accel, box_hi[0] + accel, a_max, half
        )
        lo, hi = jnp.maximum(lo, r_lo - accel), jnp.minimum(hi, r_hi - accel)

    def checked_rows(dev, v, r):
        """The states besides the period starts whose forces are checked (``outputs``' extra).

        The first period's end (at its acceleration), and braking to relative rest after
        the window (checked only where it ends inside the episode: ``inside``).
        """
        first_end = predict(dev[0], v[0], r[0], dt)
        tail = _braking_tail(*predict(dev[-1], v[-1], r[-1], dt), a_max)
        return (
            jnp.asarray([1, periods, periods]),
            *(jnp.concatenate([x[None], y]) for x, y in zip((*first_end, r[0]), tail, strict=True)),
        )

    # Which of the forces' rows (the period starts, then checked_rows') are checked.
    later = jnp.full(2, remaining > periods, weight.dtype)
    inside = jnp.concatenate([weight, jnp.ones(1, weight.dtype), later])

    def evaluator(outputs) -> Callable[[Array], PlanEvaluation]:
        def evaluate(r: Array) -> PlanEvaluation:
            r, dev, v, ok = filter_plan(
                dev0, v0, r, dt, box_lo, box_hi, a_max, delta, ranges=ranges
            )
            excess = jnp.asarray(-1.0, theta.dtype)
            if outputs is None:
                parts = squares(nom_t[0] + dev.T, nom_t[1] + v.T, nom_t[2] + r.T)
            elif limit is None:
                parts = outputs(dev, v, r)[0]
            else:
                # The forces at every period's start inside the episode, at the first
                # period's end (at its acceleration: the period the step applies), and,
                # where the window ends inside the episode, on braking to relative rest
                # after it (so the plan does not end where gravity alone asks more than a
                # limit).
                parts, forces = outputs(dev, v, r, checked_rows(dev, v, r))
                excess = task.excess(jnp.where(inside[:, None] > 0, forces, 0.0))
                ok &= excess <= 0.0
            norm = functools.reduce(operator.add, [jnp.sqrt(x) for x in parts])
            top = None
            if peak is not None:  # |M| (no objective: the only part) within the peak
                blocks = split(norm)
                top = largest(blocks, lambda n, w: jnp.where(w > 0, n, 0.0))
                # The bound is on the expected future (the window's own rows): a hedge's
                # uncompensated twin may itself be above it.
                over = largest(blocks[:1], lambda n, w: jnp.where(w > 0, n / peak - 1.0, -1.0))
                over = over - peak_tolerance
                excess = over if limit is None else jnp.maximum(excess, over)
                ok &= over <= 0.0
            if jerk:
                norm = norm + spread(jerk_cost(r))
            if balance:
                states = (spread(x, 0) for x in (theta_nom + dev, omega_nom + v))
                norm = norm + task.balance_at(scored, *states)
            costs = block_costs(split(norm))
            cost = mean_cost([jnp.where(ok & jnp.isfinite(c), c, jnp.inf) for c in costs])
            return PlanEvaluation(cost, r, ok, excess, top)

        return evaluate

    def closed_form(r: Array) -> tuple[Array, Array, Array]:
        # States in closed form: v_j = v0 + dt sum_{i<j} r_i, dev_{j+1} = dev_j + v_j dt +
        # r_j dt^2 / 2 (exclusive cumulative sums; no sequential filter to differentiate).
        # Limb-major (c, P) each: the deviation, the relative rate and r.
        r = r.T
        v = v0[:, None] + dt * (jnp.cumsum(r, 1) - r)
        step = v * dt + 0.5 * r * dt**2
        return dev0[:, None] + (jnp.cumsum(step, 1) - step), v, r

    def smooth_norm(parts) -> Array:
        # |M| (or the objective's terms' norms summed), smoothed by SMOOTHING_NM.
        return functools.reduce(operator.add, [jnp.sqrt(x + SMOOTHING_NM**2) for x in parts])

    def smooth_cost(r: Array) -> Array:
        dev, v, r = closed_form(r)
        if fast is None:
            parts = squares(nom_t[0] + dev, nom_t[1] + v, nom_t[2] + r)
        else:
            parts = fast(dev.T, v.T, r.T)[0]
        norm = smooth_norm(parts)
        if jerk:
            norm = norm + spread(jerk_cost(r.T))
        if balance:
            states = (spread(x, 0) for x in (theta_nom + dev.T, omega_nom + v.T))
            norm = norm + task.balance_at(scored, *states)
        return mean_cost(block_costs(split(norm)))

    def project(r: Array) -> Array:
        return filter_plan(dev0, v0, r, dt, box_lo, box_hi, a_max, delta, ranges=ranges)[0]

    smooth_excess = None
    if limit is not None:

        def smooth_excess(r: Array) -> Array:
            # sum_j sum_i max(|F_ij| / limit_i - 1, 0)^2 over the rows the exact check
            # checks (the period starts inside the episode and checked_rows'), and with a
            # peak, sum_j w_j max(|M_j| / peak - 1, 0)^2: every bound the exact check
            # keeps. The states in closed form as smooth_cost's (for gradients towards
            # the bounds).
            dev, v, r = (x.T for x in closed_form(r))
            parts, forces = fast(dev, v, r, checked_rows(dev, v, r))
            over = jnp.maximum(jnp.abs(forces) / limit - 1.0, 0.0)
            total = jnp.sum(inside[:, None] * over**2)
            if peak is not None:
                over_peak = jnp.maximum(smooth_norm(parts) / peak - 1.0, 0.0)
                total = total + jnp.sum(weight * over_peak**2)
            return total

    return WindowTask(
        evaluator(fast),
        smooth_cost,
        project,
        alpha_nom,
        lo,
        hi,
        weight,
        task.norm_at,
        v0,
        limit is not None or peak is not None,
        evaluator(exact) if model is not None else None,
        smooth_excess,
    )


def hedged_window(
    make: Callable[[Any], Task], window: Callable[..., WindowTask], nominal: Any, params: Any
) -> WindowTask:
    """The window of ``nominal``, its plans scored on the trunk's hedged futures if any.

    ``make(nominal)`` is the step's :class:`~srl_jax.task.task.Task` along ``nominal`` (its
    loads carry the trunk the planner expects), ``window(task, futures=1)`` its
    :class:`WindowTask`. Where the trunk's future is not known and ``params.trunk.hedge`` >
    0 (``wearer.sensing.hedge``), a plan is scored on the expected trunk and six hedges of
    it (:func:`~srl_jax.physics.trunk.hedged_futures`): its cost is the mean of its costs on
    the seven (+inf where it is on any), its ``excess`` and ``top`` the largest. A plan's
    filter and feasibility are the limbs' own (joint coordinates, whatever the trunk does)
    and are computed once, not per future; everything else (the first period's interval,
    the weights, ``norm_at``) is the expected future's. Otherwise ``window(make(nominal))``.

    In closed form the seven futures are one Task over seven blocks of rows, each the same
    nominal with its own trunk: the expected trunk's at the window's every row, each
    hedge's at every ``hedge_stride``-th (``wearer.sensing.hedge_stride``; ``window_task``'s
    ``futures`` and ``stride``), so a hedge's cost is its mean over every
    ``hedge_stride``-th period start. A plan is scored, and differentiated, in one pass
    over the blocks' rows, as one future's rows are, and what the trunk does not change
    (the limbs' cos, sin and rates) is computed once. On an MJX model the seven Tasks
    share what the trunk does not change (:meth:`~srl_jax.task.task.Task.trunk_parts`)
    and are mapped over (``vmap``), each at every period start.

    ``window`` takes ``guarded`` too, a traced bool: False holds no plan of that future to
    the step's peak bound, if any (``plan.sensed_guard``: on either backend the bound is on
    the expected future's rows alone).
    """
    trunk = params.trunk
    if trunk is None or trunk.future == "known" or not trunk.hedges:
        return window(make(nominal))
    rows = jnp.arange(nominal.theta.shape[0], dtype=nominal.theta.dtype)
    lead = rows * params.dt + trunk.estimate_lag  # since the estimate the planner extrapolates
    futures = hedged_futures(trunk, nominal.load.trunk, lead)
    n_futures = futures.angle.shape[0]

    # Closed form: one Task over the futures' blocks of rows, the expected trunk's at every
    # row, each hedge's at every hedge_stride-th.
    stride = trunk.hedge_stride
    coarse = np.arange(0, nominal.theta.shape[0], stride)

    def blocks(x: Array) -> Array:  # (R, ...) -> the futures' rows, every future's alike
        return jnp.concatenate([x] + [x[coarse]] * (n_futures - 1))

    def each_trunk(x: Array) -> Array:  # (F, R, ...) -> the futures' rows
        return jnp.concatenate([x[0]] + [x[i, coarse] for i in range(1, n_futures)])

    stacked_load = dataclasses.replace(
        jax.tree.map(blocks, dataclasses.replace(nominal.load, trunk=None)),
        trunk=jax.tree.map(each_trunk, futures),
    )
    stacked = make(
        nominal._replace(
            theta=blocks(nominal.theta),
            omega=blocks(nominal.omega),
            alpha=blocks(nominal.alpha),
            load=stacked_load,
        )
    )
    if stacked.terms is not None:
        return window(stacked, futures=n_futures, stride=stride)

    def task_on(moving) -> Task:
        return make(nominal._replace(load=dataclasses.replace(nominal.load, trunk=moving)))

    # An MJX model: the seven Tasks made once, batched only in what the trunk changes.
    expected = task_on(jax.tree.map(lambda x: x[0], futures))
    parts = jax.vmap(lambda moving: task_on(moving).trunk_parts())(futures)

    # A peak bound (plan.sensed_guard) holds the expected future's rows only, as in closed form.
    guarded = jnp.arange(n_futures) == 0

    def over(method: str) -> Callable[[Array], Any]:
        def each(part, on):
            return getattr(window(expected.with_trunk_parts(part), guarded=on), method)

        return lambda r: jax.vmap(lambda part, on: each(part, on)(r))(parts, guarded)

    def mean_evaluation(method: str) -> Callable[[Array], PlanEvaluation]:
        def evaluate(r: Array) -> PlanEvaluation:
            each = over(method)(r)
            top = None if each.top is None else jnp.max(each.top)
            return PlanEvaluation(
                jnp.mean(each.cost), each.r[0], jnp.all(each.ok), jnp.max(each.excess), top
            )

        return evaluate

    def smooth_cost(r: Array) -> Array:
        return jnp.mean(over("smooth_cost")(r))

    first = window(expected)
    smooth_excess = None
    if first.smooth_excess is not None:

        def smooth_excess(r: Array) -> Array:
            return jnp.mean(over("smooth_excess")(r))

    exact = None if first.evaluate_exact is None else mean_evaluation("evaluate_exact")
    return first._replace(
        evaluate=mean_evaluation("evaluate"),
        smooth_cost=smooth_cost,
        evaluate_exact=exact,
        smooth_excess=smooth_excess,
    )

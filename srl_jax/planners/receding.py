r"""Receding-horizon planners with time-varying plans over knots.

At step k each planner solves, over a window of P control periods (up to the rest of the
episode), for the compensating limbs' relative accelerations r_j (their accelerations minus
the nominal's), parameterised by knots z (K, c) (:mod:`srl_jax.planners.plans`, r = B z),

    minimise   J(z) = sum_{j<P} w_j |M(x_j, alpha_j)| / sum_j w_j          (the task)
    subject to |alpha_j| <= alpha_max,  |theta(t) - theta_nom(t)| <= delta_max for all t,
               the braking condition at the end of every period,

where every evaluated plan is made feasible by construction: the task's safety filter
(:func:`srl_jax.physics.feasibility.filter_plan`) clips each period's acceleration to that period's
exact feasible interval (:mod:`srl_jax.task.window`). Only the first period is applied; the plan
is shifted by one period (:func:`srl_jax.planners.plans.shift`: the same trajectory, one period
spent) and warm-starts the next step.

With ``plan.peak_guard`` a plan is feasible only if its |M| stays at or below the
uncompensated episode's peak at every period's start inside the episode (the rollout
computes that peak before the first step: the nominal is known to the end). The nominal
continuation is the uncompensated episode at step 0, and the shifted previous plan keeps
the bound after it, so with the window at the episode's end every applied period keeps it:
max |M| is never above the uncompensated episode's (up to round-off, 1000 machine epsilons
relative). With a shorter window only the periods inside it are guarded, and a step with no
plan within the bound applies the one that exceeds it least.

On a future the planner does not know (``wearer.sensing``) the guard is off, or with
``plan.sensed_guard`` its bound is the uncompensated twin's peak as sensed at each step
(:func:`srl_jax.control.rollout.sensed_peak`), on the expected future's rows: the shifted
previous plan kept the previous step's bound under the previous prediction, not
necessarily this one's, so a step may find no plan within it and apply the one that
exceeds it least (docs/trunk.md, "A guard on the sensed peak").

``plan.peak_ratchet`` tightens the bound as the plans improve: after each step the bound is
also the applied plan's own predicted peak (:attr:`RecedingState.cap`), which its shift
keeps, so the predicted peak never rises and the episode's max stays at or below every
applied plan's prediction (up to the same round-off). The receding search takes other
branches under round-off (``benchmarks/precision_trials.py``); the ratchet bounds the max
on each of them by what the first plans predicted, which makes it far less sensitive.

On an MJX model with joint ranges and actuator limits the task keeps them
(:mod:`srl_jax.task.window`); where no plan keeps within the actuators' limits, the one that
asks least of them (the lowest largest force over limit) is the start of
:data:`EXCESS_STEPS` Adam steps on the window's squared excess over every bound the step
keeps (the limits at the period starts and at the first period's end, and the peak guard's
bound on |M|: :attr:`~srl_jax.task.window.WindowTask.smooth_excess`), and the plan they
reach is applied if it keeps within them or exceeds them less (scored exactly).
With the window at the episode's end the shifted previous plan keeps the limits at every
period's start once a plan has, and at step 0 the nominal continuation is the uncompensated
episode: where that keeps them, every step does (docs/planners.md, "Actuator limits"). A
shorter window is warned about (:func:`srl_jax.control.layer.check_limits_kept`).

Given a window's model (:class:`srl_jax.physics.mjx_scoring.WindowModel`, fitted once per
episode by the rollout), the search, the MPPI/CEM means and the gradient steps run on it,
and the plans the step may apply (the model's best, the shifted previous plan, the nominal
continuation, the stop plan) are scored by inverse dynamics: only those exact costs choose,
so the guarantees below hold with exact costs.

Never worse than its incumbents: every step scores the shifted previous plan and the
nominal continuation (z = 0) with the rest, and keeps the lowest exact cost. When the
window reaches the episode's end (``horizon_s`` >= the episode), J is the exact cost of the
rest of the episode, so the cost-to-go of the chosen plans can only fall from step to step,
and the closed loop's mean |M| is at most the first plan's, which is at most the
uncompensated episode's (the nominal continuation is a candidate at step 0).

The search (one per registry entry, :data:`srl_jax.planners.PLANNERS`):

* ``predictive`` (hydrax's predictive sampling): Gaussian knots around the incumbent,
  the best wins;
* ``mppi``: the exponentially weighted mean of the samples, w_i ∝ exp(-(J_i - J_min) /
  lambda), kept where it scores no worse than the best sample;
* ``cem``: the elite fraction refits the mean and a per-knot standard deviation that the
  plan carries to the next step;
* ``none``: only the incumbents (for the gradient planner).

With ``plan.probe_fraction`` > 0 the candidates also include 2^c probe plans (every limb
holding +-that fraction of alpha_max over the window, for c <= 4 compensating limbs).

Then, optionally, K projected optax steps (``refine_steps``): the gradient of the smooth
cost of the plan as it is, then the knots of its filtered image (least squares). The
result is kept only where it scores better, exactly.

With ``plan.first_steps`` = N > 0 the planner has a ``start``: before the first step (the
nominal is known to the end), N Adam steps on the smooth cost of the *filtered* plan (the
gradient through the filter's clipping) from every start the first step scores, the best
of them (scored exactly) the first step's shifted previous plan. Those steps descend on the
feasible plans; the per-step ones above do not, and from a good plan they can wander off
(benchmarks/first_plan.py; docs/planners.md, "The first plan"). With ``plan.first_solver:
lbfgs`` the first plan's descents are N L-BFGS iterations instead (optax's, with its zoom
line search), on the same cost from the same starts. With ``plan.first_polish`` = M > 0,
M L-BFGS iterations then start from the :data:`POLISH_STARTS` best of those ends (scored
exactly), and the best of every end is kept: in about half the time of the L-BFGS
descents, which it matches in the median but not on the worst states (docs/planners.md,
"Adam, then L-BFGS from the best ends"). ``plan.first_linesearch: backtracking`` gives
those L-BFGS iterations optax's backtracking line search (sufficient decrease only)
instead of the zoom one (docs/planners.md, "A backtracking line search").
"""

from __future__ import annotations

import itertools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax import Array

from srl_jax.core.checks import InputError
from srl_jax.planners.base import Choice, Planner, StepInputs
from srl_jax.planners.plans import interpolation_tables, n_knots, shift
from srl_jax.planners.refine import backtracking_linesearch, lbfgs, make_optimizer
from srl_jax.planners.samplers import elite_fit, mppi_mean, standard_normal
from srl_jax.task.task import make_task
from srl_jax.task.window import hedged_window, window_task

__all__ = ["RecedingState", "SEARCHES", "receding_planner"]

SEARCHES = ("predictive", "mppi", "cem", "none")
MAX_PROBED_LIMBS = 4
"""Probe plans are scored for at most this many compensating limbs (2^c of them)."""
EXCESS_STEPS = 30
"""Where no plan keeps the actuator limits: gradient steps on the bounds' squared excess."""
EXCESS_STEP_FRACTION = 0.1
"""Their Adam step size, as a fraction of alpha_max."""
POLISH_STARTS = 3
"""With ``plan.first_polish``: the first plan's best descents that L-BFGS then polishes."""
CHECKED_LIMITED = 4
"""On a window's model with actuator limits, the plans it ranks best that are scored by
inverse dynamics (without limits: the best one)."""
BACKTRACKING_STEPS = 15
"""With ``plan.first_linesearch: backtracking``: the most trial points of one line search."""


def _lbfgs(linesearch: str) -> optax.GradientTransformationExtraArgs:
    """L-BFGS (optax's) with the first plan's line search (``zoom``: optax's default).

    The zoom search's loop is bounded (:func:`srl_jax.planners.refine.bounded_zoom_linesearch`).

    The backtracking search stores the gradient of the point it accepts, so that
    :func:`optax.value_and_grad_from_state` reuses it, as it does the zoom search's.
    """
    if linesearch == "backtracking":
        return lbfgs(backtracking_linesearch(BACKTRACKING_STEPS))
    return lbfgs()


def _probes(z: Array, a_max: Array, fraction: float) -> Array:
    """The 2^c probe plans: every limb holds +-fraction x alpha_max over the whole window.

    They make each step consider every combination of directions in which the limbs may
    deviate, which a local search from the incumbent does not reach (where the load can
    nearly vanish, the offline optimum often deviates the other way).
    """
    c = z.shape[-1]
    signs = jnp.asarray(list(itertools.product((-1.0, 1.0), repeat=c)), z.dtype)
    return jnp.broadcast_to((fraction * signs * a_max)[:, None, :], (2**c,) + z.shape)


class RecedingState(NamedTuple):
    """A receding-horizon planner's own state.

    Attributes:
        knots: (K, c) the plan's knots (relative accelerations, rad/s^2).
        phase: () int32, periods since the plan's first knot (see :mod:`srl_jax.planners.plans`).
        std: (K, c) CEM's per-knot standard deviation (rad/s^2; unused by the others).
        opt_state: the gradient optimiser's state, shifted with the knots.
        cap: () with ``peak_ratchet``, the applied plan's predicted peak |M| (N m), the
            bound the next step's plans keep (inf before the first step); None without.
    """

    knots: Array
    phase: Array
    std: Array
    opt_state: Any
    cap: Any = None


def _shift_like(tree, knots_shape, phase, knot_periods):
    def move(x):
        if jnp.shape(x) != knots_shape:
            return x
        return shift(x, phase, knot_periods)[0]

    return jax.tree.map(move, tree)


def _safe(costs: Array) -> Array:
    return jnp.where(jnp.isfinite(costs), costs, jnp.inf)


def receding_planner(config, search: str, gradient: bool) -> Planner:
    """A receding-horizon planner: a search over knots, then optional gradient steps.

    Args:
        config: the static :class:`~srl_jax.core.types.PlannerConfig` (window ``horizon``,
            ``knot_periods``, ``interpolation``, ``n_candidates`` plans per step,
            ``refine_steps``, ``refine_optimizer``, ``cem_elite_fraction``).
        search: ``predictive``, ``mppi``, ``cem`` or ``none``.
        gradient: take ``refine_steps`` projected optimiser steps after the search.
    """
    if search not in SEARCHES:
        raise InputError(f"search: value {search!r} is not allowed; allowed: {SEARCHES}")
    periods, spacing = config.horizon, config.knot_periods
    k = n_knots(periods, spacing)
    n_draws = config.n_candidates - 2 if search != "none" else 0
    n_elite = max(2, int(round(config.cem_elite_fraction * config.n_candidates)))
    if search != "none" and n_draws < 1:
        raise InputError(f"n_candidates: value {config.n_candidates} is not allowed; allowed: >= 3")
    steps = config.refine_steps if gradient else 0
    b_table, pinv_table = interpolation_tables(periods, spacing, k, config.interpolation)

    def init(params, n_compensating, dtype=None):
        if params is None:
            raise InputError("init: params is required for a receding-horizon planner")
        dtype = dtype or jnp.result_type(float)
        knots = jnp.zeros((k, n_compensating), dtype)
        std = jnp.broadcast_to(params.sampler_std * params.alpha_max, knots.shape).astype(dtype)
        opt_state = _optimizer(params).init(knots) if steps else ()
        cap = jnp.asarray(jnp.inf, dtype) if config.peak_ratchet else None
        return RecedingState(knots, jnp.zeros((), jnp.int32), std, opt_state, cap)

    def _optimizer(params):
        return make_optimizer(config.refine_optimizer, params.refine_learning_rate)

    def _window(inputs: StepInputs):
        peak = inputs.peak if config.peak_guard else None
        if config.peak_ratchet:  # and the applied plan's own predicted peak
            peak = jnp.minimum(peak, inputs.plan.cap)

        def window(task, futures=1, stride=1, guarded=True):
            # guarded (traced, an MJX hedge's): False holds no plan to the peak bound.
            bound = peak if peak is None or guarded is True else jnp.where(guarded, peak, jnp.inf)
            return window_task(
                task,
                inputs.theta,
                inputs.omega,
                inputs.remaining,
                inputs.previous,
                inputs.window_model,
                bound,
                futures,
                stride,
            )

        def make(nominal):
            return make_task(inputs.config, inputs.system, inputs.params, nominal)

        # sensing.hedge: the plans scored on the expected trunk and six hedges of it.
        return hedged_window(make, window, inputs.nominal, inputs.params)

    def _starts(task, z, a_max, dt):
        """The plans every step scores besides its draws, and how many are anchors."""
        incumbents = jnp.stack([z, jnp.zeros_like(z)])
        if task.limited:
            # With actuator limits, also the plan that stops the relative motion within
            # the window (a limb may have to, to keep within them).
            v0 = task.v0
            stop = -jnp.sign(v0) * jnp.minimum(a_max, jnp.abs(v0) / (periods * dt))
            incumbents = jnp.concatenate([incumbents, jnp.broadcast_to(stop, z.shape)[None]])
        if config.probe_fraction > 0 and z.shape[-1] <= MAX_PROBED_LIMBS:
            incumbents = jnp.concatenate([incumbents, _probes(z, a_max, config.probe_fraction)])
        return incumbents

    def start(inputs: StepInputs) -> RecedingState:
        """The first plan, before the first step: ``first_steps`` descents, the best kept.

        From the nominal continuation, the probes and (with actuator limits) the stop
        plan, each runs ``first_steps`` Adam steps (cosine-decayed from the refinement's
        learning rate; L-BFGS iterations with ``first_solver: lbfgs``) on the filtered
        plan's smooth cost (:func:`_descend_filtered`); the
        plan that scores best (exactly, as a step scores; with ``first_polish``, after
        that many L-BFGS iterations from the :data:`POLISH_STARTS` best ends, every end
        scored) is the first step's shifted
        previous plan (phase -1: the first step spends none of it). If none is feasible,
        or the state is not finite, the nominal continuation (zero knots), as without.
        """
        params, state = inputs.params, inputs.plan
        task = _window(inputs)
        dtype = inputs.theta.dtype
        b = jnp.asarray(b_table, dtype)[0]
        z0 = jnp.zeros_like(state.knots)
        a_max = jnp.broadcast_to(params.alpha_max, z0.shape[-1:])
        starts = _starts(task, z0, a_max, params.dt)[1:]
        lbfgs = _lbfgs(config.first_linesearch)
        line_search = config.first_solver == "lbfgs"
        if line_search:
            optimizer = lbfgs
        else:
            schedule = optax.cosine_decay_schedule(
                params.refine_learning_rate, config.first_steps, alpha=0.05
            )
            optimizer = optax.adam(schedule)
        ends = jax.vmap(
            lambda z: _descend_filtered(
                task, optimizer, b, z, a_max, config.first_steps, line_search
            )
        )(starts)
        exact = task.evaluate if task.evaluate_exact is None else task.evaluate_exact
        score = jax.vmap(lambda z: _safe(exact(b @ z).cost))
        costs = score(ends)
        if config.first_polish:
            top = jnp.argsort(costs)[: min(POLISH_STARTS, costs.shape[0])]
            polished = jax.vmap(
                lambda z: _descend_filtered(task, lbfgs, b, z, a_max, config.first_polish, True)
            )(ends[top])
            ends = jnp.concatenate([ends, polished])
            costs = jnp.concatenate([costs, score(polished)])
        i = jnp.argmin(costs)
        ok = jnp.isfinite(costs[i]) & jnp.all(jnp.isfinite(ends[i]))
        knots = jnp.where(ok, ends[i], z0)
        opt_state = _optimizer(params).init(knots) if steps else ()
        return state._replace(knots=knots, phase=jnp.asarray(-1, jnp.int32), opt_state=opt_state)

    def step(inputs: StepInputs) -> tuple[Choice, RecedingState]:
        params, state = inputs.params, inputs.plan

        task = _window(inputs)
        dtype = inputs.theta.dtype
        z, phase = shift(state.knots, state.phase, spacing)
        b = jnp.asarray(b_table, dtype)[phase]
        pinv = jnp.asarray(pinv_table, dtype)[phase]
        std = shift(state.std, state.phase, spacing)[0]
        opt_state = _shift_like(state.opt_state, z.shape, state.phase, spacing)
        a_max = jnp.broadcast_to(params.alpha_max, z.shape[-1:])
        evaluate = lambda zz: task.evaluate(b @ zz)  # noqa: E731
        pick = lambda flag, x, y: jax.tree.map(lambda u, w: jnp.where(flag, u, w), x, y)  # noqa: E731

        incumbents = _starts(task, z, a_max, params.dt)
        n_anchors = 3 if task.limited else 2
        # Plans the model ranks best that are then scored exactly: more where a limit's
        # modelled force may be off by enough to make the best infeasible.
        n_checked = CHECKED_LIMITED if task.limited else 1
        if search == "none":
            samples = incumbents
        else:
            scale = std if search == "cem" else params.sampler_std * a_max
            eps = standard_normal(inputs.key, (n_draws,) + z.shape).astype(dtype)
            draws = jnp.clip(z + scale * eps, -2.0 * a_max, 2.0 * a_max)
            samples = jnp.concatenate([incumbents, draws])
        evaluations = jax.vmap(evaluate)(samples)
        costs = _safe(evaluations.cost)
        n_feasible = jnp.sum(jnp.isfinite(costs))
        best = jnp.argmin(costs)
        z_best, e_best = samples[best], jax.tree.map(lambda x: x[best], evaluations)
        pool = samples, evaluations  # where a step with no feasible plan picks from
        if task.evaluate_exact is not None:
            # The search ran on the window's model: the plan it found and the anchors (the
            # shifted previous plan, the nominal continuation, the stop plan) are scored
            # exactly, and only exact scores decide from here on.
            evaluate = lambda zz: task.evaluate_exact(b @ zz)  # noqa: E731
            top = jnp.argsort(costs)[: min(n_checked, costs.shape[0])]
            checked = jnp.concatenate([incumbents[:n_anchors], samples[top]])
            exact = jax.vmap(evaluate)(checked)
            i = jnp.argmin(_safe(exact.cost))
            z_best, e_best = checked[i], jax.tree.map(lambda x: x[i], exact)
            pool = checked, exact

        if search == "mppi":
            mean = mppi_mean(samples, costs, params.sampler_temperature)
        elif search == "cem":
            mean, spread, n_ok = elite_fit(samples, costs, n_elite)
            std = jnp.where(n_ok >= 2, spread + 0.01 * params.sampler_std * a_max, std)
        if search in ("mppi", "cem"):
            e_mean = evaluate(mean)
            better = _safe(e_mean.cost) <= e_best.cost
            z_best, e_best = pick(better, mean, z_best), pick(better, e_mean, e_best)

        if steps:
            z_desc, opt_state = _descend(
                task.smooth_cost, _optimizer(params), task, b, pinv, z_best, opt_state, a_max,
                steps,
            )  # fmt: skip
            e_desc = evaluate(z_desc)
            better = _safe(e_desc.cost) <= e_best.cost
            z_best, e_best = pick(better, z_desc, z_best), pick(better, e_desc, e_best)

        if task.limited:
            # No plan keeps within the actuators' limits: the one that asks least of them.
            plans, scored = pool
            excess = jnp.where(jnp.isnan(scored.excess), jnp.inf, scored.excess)
            least = jnp.argmin(excess)
            stuck = ~jnp.isfinite(e_best.cost)
            e_least = jax.tree.map(lambda x: x[least], scored)
            z_best, e_best = pick(stuck, plans[least], z_best), pick(stuck, e_least, e_best)
            if task.smooth_excess is not None:
                # Then gradient steps from it towards the limits, on the squared excess
                # over every bound the check keeps (the peak guard's too): kept if they
                # reach a plan within them, or exceed them less (scored exactly, as the
                # rest).

                def towards_limits(best):
                    z0, e0 = best
                    adam = make_optimizer("adam", EXCESS_STEP_FRACTION * jnp.max(a_max))
                    z1 = _descend(
                        task.smooth_excess, adam, task, b, pinv, z0, adam.init(z0), a_max,
                        EXCESS_STEPS,
                    )[0]  # fmt: skip
                    e1 = evaluate(z1)
                    over1 = jnp.where(jnp.isnan(e1.excess), jnp.inf, e1.excess)
                    better = jnp.isfinite(e1.cost) | (over1 < e0.excess)
                    return pick(better, z1, z0), pick(better, e1, e0)

                z_best, e_best = jax.lax.cond(
                    stuck, towards_limits, lambda best: best, (z_best, e_best)
                )

        alpha = task.alpha_nom[0] + e_best.r[0]
        choice = Choice(
            alpha=alpha,
            cost=e_best.cost,
            n_feasible=n_feasible,
            fallback=~e_best.ok,
            lo=task.alpha_nom[0] + task.lo,
            hi=task.alpha_nom[0] + task.hi,
            norm_at=task.norm_at,
            tau=params.dt * jnp.arange(1, 2, dtype=dtype),
        )
        cap = state.cap
        if config.peak_ratchet:
            # The applied plan's predicted peak bounds the next step's plans; its shift
            # keeps the bound (the same trajectory, one period on), so one always exists.
            kept = e_best.ok & jnp.isfinite(e_best.top)
            cap = jnp.where(kept, jnp.minimum(cap, e_best.top), cap)
        return choice, RecedingState(z_best, phase, std, opt_state, cap)

    def _descend_filtered(task, optimizer, b, z, a_max, length, line_search=False):
        """Optimiser steps on the smooth cost of the filtered plan filter(b z): the best.

        Unlike :func:`_descend`'s steps on the plan as it is, then filtered, these follow
        the cost of the plan the filter makes feasible (the gradient through its clipping),
        so they descend on the feasible set and do not wander off a good plan. The knots
        with the lowest smooth cost met are returned.

        ``line_search``: ``optimizer`` is optax's L-BFGS, whose line search scores trial
        points itself; the cost is then of the knots clipped to +-2 alpha_max, so that its
        trial points are scored as the iterates are, and the value and gradient at each
        iterate come from the line search's state.
        """
        box = lambda zz: jnp.clip(zz, -2.0 * a_max, 2.0 * a_max)  # noqa: E731
        if line_search:
            cost = lambda zz: task.smooth_cost(task.project(b @ box(zz)))  # noqa: E731
            value_and_grad = optax.value_and_grad_from_state(cost)
            extra = lambda value, grad: dict(value=value, grad=grad, value_fn=cost)  # noqa: E731
        else:
            plain = jax.value_and_grad(lambda zz: task.smooth_cost(task.project(b @ zz)))
            value_and_grad = lambda zz, state: plain(zz)  # noqa: E731
            extra = lambda value, grad: {}  # noqa: E731

        def body(carry, _):
            zz, opt_state, best, best_value = carry
            value, grad = value_and_grad(zz, state=opt_state)
            grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
            better = value < best_value
            best = jnp.where(better, zz, best)
            best_value = jnp.where(better, value, best_value)
            updates, opt_state = optimizer.update(grad, opt_state, zz, **extra(value, grad))
            return (box(zz + updates), opt_state, best, best_value), None

        inf = jnp.asarray(jnp.inf, z.dtype)
        carry = (z, optimizer.init(z), z, inf)
        (_, _, best, _), _ = jax.lax.scan(body, carry, None, length=length)
        return best

    def _descend(objective, optimizer, task, b, pinv, z, opt_state, a_max, length):
        """Projected optimiser steps from z: the knots they end at, and the optimiser state.

        Each is a gradient step on ``objective`` (the smooth cost, or the squared excess
        over the actuator limits) of the plan b z, then the knots of the filtered plan
        (least squares). The caller keeps the result only if it scores better.
        """
        grad_fn = jax.grad(lambda zz: objective(b @ zz))

        def body(carry, _):
            zz, opt_state = carry
            grad = grad_fn(zz)
            grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
            updates, opt_state = optimizer.update(grad, opt_state, zz)
            zz = jnp.clip(zz + updates, -2.0 * a_max, 2.0 * a_max)
            return (pinv @ task.project(b @ zz), opt_state), None

        (zz, opt_state), _ = jax.lax.scan(body, (z, opt_state), None, length=length)
        return zz, opt_state

    return Planner(init, step, start if config.first_steps else None)

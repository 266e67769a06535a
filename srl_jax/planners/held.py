r"""The paper's planner: one acceleration held over a short horizon (SPEC section 6).

Each step scores N candidate accelerations alpha (c,), each held over H periods, against
the step's cost (horizon-mean |M|) inside the step's exact feasible box
(:func:`srl_jax.task.step.step_problem`), with the configured sampler (``uniform``: the
paper's random search; ``mppi``; ``cem``; :mod:`srl_jax.planners.samplers`) and optional projected
optax refinement (:mod:`srl_jax.planners.refine`). Candidate 0 is the nominal acceleration,
candidate 1 the previous choice. If no candidate is feasible the limbs brake. It carries no
state of its own (the previous choice is the layer's).

It looks one period ahead, so it cannot keep a model's actuator limits over an episode (it
can leave a limb where gravity alone asks more than a limit): the layer refuses it on a
model with actuator limits (:func:`srl_jax.control.layer.check_limits_kept`). Its step
problem still scores candidates against the limits (:func:`srl_jax.score_candidates`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from srl_jax.planners.base import Choice, Planner, StepInputs
from srl_jax.planners.refine import make_optimizer, refine
from srl_jax.planners.samplers import make_sampler
from srl_jax.task.step import step_problem

__all__ = ["held_planner"]


def held_planner(config) -> Planner:
    """The held-acceleration planner of a config (its sampler and refinement)."""
    sampler = make_sampler(
        config.sampler, config.n_candidates, config.cem_iterations, config.cem_elite_fraction
    )

    def init(params, n_compensating, dtype=None):
        return ()

    def step(inputs: StepInputs) -> tuple[Choice, tuple]:

        config, params, nominal = inputs.config, inputs.params, inputs.nominal
        comp_idx = jnp.asarray(config.compensating)
        problem = step_problem(
            config, inputs.system, params, inputs.theta, inputs.omega, nominal, inputs.previous
        )
        lo, hi = problem.lo, problem.hi
        alpha_nom = nominal.alpha[0, comp_idx]
        incumbents = jnp.stack([alpha_nom, inputs.previous])
        sampled, sampled_cost, n_feasible = sampler(
            inputs.key, jax.vmap(problem.score), incumbents, params
        )
        nonempty = jnp.all(lo <= hi)
        v0 = inputs.omega - nominal.omega[0, comp_idx]
        fallback = n_feasible == 0
        raw_brake = alpha_nom - params.alpha_max * jnp.sign(v0)
        brake = jnp.where(lo <= hi, jnp.clip(raw_brake, lo, hi), raw_brake)
        keeps_range = True
        if problem.range_box is not None:
            # Where the band and a joint's range leave no acceleration, the range wins.
            r_lo, r_hi = problem.range_box
            brake = jnp.where(lo <= hi, brake, jnp.clip(raw_brake, r_lo, r_hi))
            keeps_range = jnp.all((r_lo <= alpha_nom) & (alpha_nom <= r_hi))
        if problem.torque_excess is not None:
            # The brake within the actuators' limits, else the nominal acceleration if that
            # asks less of them and keeps to the ranges.
            over, over_nom = problem.torque_excess(brake), problem.torque_excess(alpha_nom)
            nominal_better = (over > 0.0) & (over_nom < over) & keeps_range
            brake = jnp.where(nominal_better, alpha_nom, brake)
        optimised = jnp.where(fallback, brake, sampled)
        optimised_cost = jnp.where(fallback, jnp.inf, sampled_cost)
        if config.refine_steps > 0:
            optimizer = make_optimizer(config.refine_optimizer, params.refine_learning_rate)
            refined, refined_cost = refine(
                problem.cost, optimised, lo, hi, optimizer, config.refine_steps
            )
            keep = nonempty & (refined_cost <= optimised_cost)
            optimised = jnp.where(keep, refined, optimised)
            optimised_cost = jnp.where(keep, refined_cost, optimised_cost)
        choice = Choice(
            optimised, optimised_cost, n_feasible, fallback, lo, hi, problem.norm_at, problem.tau
        )
        return choice, ()

    return Planner(init, step)

"""The planner protocol: a pair of pure functions with their own state.

As optax's ``GradientTransformation`` or evosax's strategies, a planner chooses the
compensating limbs' accelerations for one control step. It is built from the static
:class:`~srl_jax.core.types.PlannerConfig` by a factory in the registry
(:data:`srl_jax.planners.PLANNERS`) and is a :class:`Planner`:

* ``init(params, n_compensating, dtype) -> plan``: its own state before the first
  step (a pytree, carried in :attr:`srl_jax.LayerState.plan`);
* ``step(inputs: StepInputs) -> (Choice, plan)``: one step.

Activation (``always``/``rate``), the compensate switch and the returned ``LayerState``
are the layer's (:func:`srl_jax.layer_step`), the same for every planner. What the planner
minimises is the task's (:mod:`srl_jax.task.window`), not the planner's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from jax import Array

__all__ = ["Choice", "Planner", "StepInputs"]


class StepInputs(NamedTuple):
    """Everything a planner's step is given.

    Attributes:
        config: the static sizes and modes.
        system: the limbs (either backend).
        params: the numeric limits and planner parameters.
        key: a fresh PRNG key for this step (never reused).
        previous: (c,) the previous step's applied acceleration.
        plan: the planner's own state (from ``init`` or its last step).
        theta, omega: (c,) measured state of the compensating limbs (rad, rad/s).
        nominal: the nominal motion of every limb over the window (H + 1 rows).
        remaining: () control periods left in the episode, this one included.
        window_model: MJX and receding planners only, a
            :class:`~srl_jax.physics.mjx_scoring.WindowModel` of the window's rows (the episode's
            rollout fits one per episode); None: plans are scored by inverse dynamics.
        peak: () the uncompensated episode's max |M| (N m), which a receding planner's plans
            keep below with ``peak_guard``; None: no such guard.
    """

    config: Any
    system: Any
    params: Any
    key: Array
    previous: Array
    plan: Any
    theta: Array
    omega: Array
    nominal: Any
    remaining: Array
    window_model: Any = None
    peak: Any = None


class Choice(NamedTuple):
    """A planner's decision for one step and what the layer needs around it.

    Attributes:
        alpha: (c,) accelerations to apply over the period.
        cost: () the task's cost of the choice (+inf for a fallback).
        n_feasible: () feasible candidates the planner evaluated.
        fallback: () whether no candidate was feasible and the limbs braked.
        lo, hi: (c,) this period's feasible accelerations (for the layer's steer-back).
        norm_at: the step's moment model (see :func:`srl_jax.task.step.step_problem`).
        tau: (H',) prediction times over which ``rate`` activation measures the rise.
    """

    alpha: Array
    cost: Array
    n_feasible: Array
    fallback: Array
    lo: Array
    hi: Array
    norm_at: Callable
    tau: Array


class Planner(NamedTuple):
    """``init`` and ``step``, pure functions (jit is the caller's).

    ``start(inputs) -> plan``, optional: the planner's state before the first step, given
    the first step's inputs (a receding planner's first plan, solved before the episode
    starts; :func:`srl_jax.control.rollout.layer_scan` calls it); None: ``init``'s.
    """

    init: Callable[..., Any]
    step: Callable[[StepInputs], tuple[Choice, Any]]
    start: Callable[[StepInputs], Any] | None = None

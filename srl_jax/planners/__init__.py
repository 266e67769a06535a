"""The planners, in one registry that the config schema, the layer and the tests read.

Each entry is a factory ``PlannerConfig -> Planner`` (:class:`~srl_jax.planners.base.Planner`:
``init`` and ``step``). A new planner is one module and one entry here.

* ``held``: the paper's layer, one acceleration held over ``horizon`` periods, scored by
  the configured sampler (uniform random search, MPPI or CEM), optional refinement;
* ``rh_sampling``: receding horizon, a time-varying plan over knots, predictive sampling;
* ``rh_mppi``: receding horizon, MPPI over knots;
* ``rh_cem``: receding horizon, CEM over knots (a per-knot spread carried between steps);
* ``rh_gradient``: receding horizon, projected optax steps on the plan, warm-started;
* ``rh_hybrid``: receding horizon, predictive sampling, then projected optax steps.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from srl_jax.core.checks import InputError
from srl_jax.planners.base import Choice, Planner, StepInputs
from srl_jax.planners.held import held_planner
from srl_jax.planners.receding import RecedingState, receding_planner

__all__ = [
    "PLANNERS",
    "RECEDING",
    "Choice",
    "Planner",
    "RecedingState",
    "StepInputs",
    "make_planner",
]

PLANNERS: dict[str, Callable[..., Planner]] = {
    "held": held_planner,
    "rh_sampling": functools.partial(receding_planner, search="predictive", gradient=False),
    "rh_mppi": functools.partial(receding_planner, search="mppi", gradient=False),
    "rh_cem": functools.partial(receding_planner, search="cem", gradient=False),
    "rh_gradient": functools.partial(receding_planner, search="none", gradient=True),
    "rh_hybrid": functools.partial(receding_planner, search="predictive", gradient=True),
}
"""Planner name -> factory of its :class:`Planner` from the static config."""

RECEDING = tuple(name for name in PLANNERS if name.startswith("rh_"))
"""The receding-horizon planners (their window is ``plan.horizon_s``, not ``horizon``)."""


@functools.lru_cache(maxsize=64)
def make_planner(config) -> Planner:
    """The :class:`Planner` a static config names (``config.kind``); one per config."""
    if config.kind not in PLANNERS:
        raise InputError(
            f"planner.kind: value {config.kind!r} is not allowed; allowed: {', '.join(PLANNERS)}"
        )
    return PLANNERS[config.kind](config)

r"""Gradient refinement of a step's choice: projected optax steps on the same cost.

Starting from the incumbent (the sampled best, or the brake), take K steps of any
``optax.GradientTransformation`` on the step's horizon-mean |M|, and after each one project
onto the step's exact feasible set, the box

    alpha in [lo, hi] = [-alpha_max, alpha_max] ∩ band(j = 1..H) ∩ braking

(one interval per limb, :func:`srl_jax.physics.feasibility.feasible_interval`), with
``optax.projections.projection_box``. The best iterate wins, the incumbent included, so
refinement never returns a worse cost than it was given and never leaves the band.

For H > 1 the set is still a box: every predicted deviation dev_j = c_j + alpha tau_j^2/2 is
affine in the (held) acceleration, so each band condition is an interval, and the braking
condition at the horizon's end is monotone in alpha, hence another interval.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import optax
from jax import Array

from srl_jax.core.checks import InputError

__all__ = ["OPTIMIZERS", "make_optimizer", "refine"]

OPTIMIZERS = {
    "sgd": optax.sgd,
    "adam": optax.adam,
    "rmsprop": optax.rmsprop,
}


def make_optimizer(name: str, learning_rate) -> optax.GradientTransformation:
    """The optax optimiser a config names (``sgd``, ``adam`` or ``rmsprop``)."""
    if name not in OPTIMIZERS:
        raise InputError(
            f"refine.optimizer: value {name!r} is not allowed; allowed: {', '.join(OPTIMIZERS)}"
        )
    return OPTIMIZERS[name](learning_rate)


def refine(
    cost: Callable[[Array], Array],
    alpha: Array,
    lo: Array,
    hi: Array,
    optimizer: optax.GradientTransformation,
    steps: int,
) -> tuple[Array, Array]:
    """K projected optimiser steps from ``alpha``; the best iterate and its cost.

    Args:
        cost: the step's cost of one candidate, (c,) -> ().
        alpha: (c,) the incumbent, inside [lo, hi].
        lo: (c,) lower ends of the feasible box.
        hi: (c,) upper ends of the feasible box.
        optimizer: any optax gradient transformation.
        steps: K.
    """
    value_and_grad = jax.value_and_grad(cost)

    def body(carry, _):
        x, opt_state, best, best_cost = carry
        value, grad = value_and_grad(x)
        better = value < best_cost
        best = jnp.where(better, x, best)
        best_cost = jnp.where(better, value, best_cost)
        grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
        updates, opt_state = optimizer.update(grad, opt_state, x)
        x = optax.projections.projection_box(optax.apply_updates(x, updates), lo, hi)
        return (x, opt_state, best, best_cost), None

    start = optax.projections.projection_box(alpha, lo, hi)
    carry = (start, optimizer.init(start), alpha, jnp.asarray(jnp.inf, alpha.dtype))
    (x, _, best, best_cost), _ = jax.lax.scan(body, carry, None, length=steps)
    last = cost(x)
    better = last < best_cost
    return jnp.where(better, x, best), jnp.where(better, last, best_cost)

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

The module also builds the L-BFGS of the offline optimum and of the first plan
(:func:`lbfgs`): optax's, with its zoom line search's loop bounded by its step count
(:func:`bounded_zoom_linesearch`), and the first plan's backtracking option
(:func:`backtracking_linesearch`). Both run in the iterate's precision with
``jax_enable_x64`` on (optax's own searches do not: a float32 first plan failed there).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import optax
from jax import Array

# optax's zoom line search as its three loop functions (init, step, condition): private, so
# pyproject.toml bounds optax's version, and tests/test_planners.py checks that the search
# built from them is optax's own (the same steps, the iterates to rounding).
from optax._src.linesearch import zoom_linesearch as _zoom_loop

from srl_jax.core.checks import InputError

__all__ = [
    "OPTIMIZERS",
    "ZOOM_STEPS",
    "backtracking_linesearch",
    "bounded_zoom_linesearch",
    "lbfgs",
    "make_optimizer",
    "refine",
]

ZOOM_STEPS = 20
"""The most trial points of one zoom line search (``optax.lbfgs``'s own default)."""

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


def bounded_zoom_linesearch(
    max_steps: int = ZOOM_STEPS, *, _own_cap: int | None = None
) -> optax.GradientTransformationExtraArgs:
    """``optax.scale_by_zoom_linesearch`` as ``optax.lbfgs`` builds it, its loop bounded.

    optax's loop runs while the search's state is neither ``done`` nor ``failed``, and a
    step sets ``failed`` once it is the ``max_steps``-th, unless it is ``done``. In float32,
    vmapped, at a trial point whose sufficient-decrease error is within a rounding of zero,
    the compiled search set ``failed`` false with ``done`` false at that step, and the loop
    never ended (docs/planners.md, "By L-BFGS": likely the error computed in two fused
    kernels that round it otherwise). Here the loop also stops after ``max_steps`` steps,
    which an integer count decides exactly. A search stopped so takes optax's step for a
    failed search: the best trial point with sufficient decrease if there is one, else the
    last.

    Where optax's loop ends by itself (every search it finishes), it takes optax's steps:
    the same computation, compiled as another program, so equal to rounding (to the bit on
    this project's AVX2 machine; not under SSE4.2 in float32). ``_own_cap`` (tests) gives
    optax's loop a later cap of its own than ``max_steps``, as if it did not set ``failed``
    at ``max_steps``.
    """
    public = optax.scale_by_zoom_linesearch(
        max_linesearch_steps=max_steps, initial_guess_strategy="one"
    )
    own_cap = max_steps if _own_cap is None else _own_cap
    init_loop, step_loop, condition = _zoom_loop(max_linesearch_steps=own_cap)

    def update(updates, state, params, *, value, grad, value_fn, **extra):
        if extra:
            raise TypeError(f"bounded_zoom_linesearch: unexpected arguments {sorted(extra)}")
        start = init_loop(
            updates, params, value=value, grad=grad, prev_stepsize=state.learning_rate,
            initial_guess_strategy="one",
        )  # fmt: skip
        # In the iterate's precision: with jax_enable_x64 on, optax's state holds float64
        # scalars (its initial step size), so a float32 iterate's trial points would be
        # float64 (a float32 window's filter then refuses them; a plain function silently
        # computes in float64). Casting changes nothing where the dtypes already agree.
        dtype = jnp.result_type(*jax.tree.leaves(params))
        start = jax.tree.map(
            lambda x: x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x, start
        )
        search = jax.lax.while_loop(
            lambda s: condition(s) & (s.count < max_steps),
            functools.partial(
                step_loop, value_and_grad_fn=jax.value_and_grad(value_fn), fn_kwargs={}
            ),
            start,
        )
        # Stopped by the count alone: optax's step for a failed search.
        unfinished = ~(search.done | search.failed)
        safe = unfinished & ((search.safe_stepsize > 0.0) | jnp.isinf(search.decrease_error))
        stepsize, value, grad = optax.tree.where(
            safe,
            [search.safe_stepsize, search.safe_value, search.safe_grad],
            [search.stepsize, search.value, search.grad],
        )
        new_state = optax.ScaleByZoomLinesearchState(
            learning_rate=stepsize,
            value=value,
            grad=grad,
            info=optax.ZoomLinesearchInfo(
                num_linesearch_steps=search.count,
                decrease_error=search.decrease_error,
                curvature_error=search.curvature_error,
            ),
        )
        return optax.tree.scale(stepsize, updates), optax.tree.cast_like(new_state, state)

    return optax.GradientTransformationExtraArgs(public.init, update)


def backtracking_linesearch(max_steps: int) -> optax.GradientTransformationExtraArgs:
    """``optax.scale_by_backtracking_linesearch`` storing the accepted point's gradient.

    optax takes that gradient by transposing the value's linearisation with the cotangent
    ``1.0``, a float of JAX's default precision: with ``jax_enable_x64`` on, a float32
    cost's transpose refuses it. So the cost is handed to the search in the default float
    (exactly: float32 to float64 loses nothing; where the two agree it is the same cost).
    """
    search = optax.scale_by_backtracking_linesearch(
        max_backtracking_steps=max_steps, store_grad=True
    )

    def update(updates, state, params, *, value_fn, **extra):
        default = jnp.asarray(1.0).dtype
        in_default = lambda x: value_fn(x).astype(default)  # noqa: E731
        return search.update(updates, state, params, value_fn=in_default, **extra)

    return optax.GradientTransformationExtraArgs(search.init, update)


def lbfgs(linesearch: optax.GradientTransformationExtraArgs | None = None):
    """``optax.lbfgs`` with :func:`bounded_zoom_linesearch` unless given another search.

    The L-BFGS of the offline optimum and of the first plan (``plan.first_solver: lbfgs``,
    ``plan.first_polish``).
    """
    return optax.lbfgs(linesearch=bounded_zoom_linesearch() if linesearch is None else linesearch)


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

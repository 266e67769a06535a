"""An identity whose cotangent XLA:CPU computes once (a gradient's speed, not its value).

XLA:CPU fuses an elementwise producer into each of its consumers, and does not combine
sibling outputs into one loop. In a gradient whose cotangent fans out into several
outputs, each of them then recomputes the whole elementwise chain before it, the forward
pass included: in the receding window's smooth cost (each term's three components, then
every limb's angle, rate and acceleration, then the states' cumulative sums) that was seven
copies of the stage cost, and the gradient cost five times its forward pass. A
conditional's operands are buffers that XLA does not fuse through, so
:func:`kept_cotangent` passes the cotangent through one, on a predicate XLA cannot fold.
Both branches return it unchanged, whatever the predicate, so the values are the same;
whether the gradient is the same to the bit depends on XLA's fusions around it. On the
terms' components (:func:`srl_jax.task.task._limb_major_square`) it is: every array of
``benchmarks/results_fingerprint.py`` is bit-identical. Around the window's states (where
the jerk and balance terms add their parts of the same cotangents) an objective's results
moved at round-off, so it is not there.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["kept_cotangent"]


@jax.custom_vjp
def kept_cotangent(x):
    """``x`` itself; in reverse mode its cotangent is computed once, into a buffer.

    For a pytree of arrays. Not for forward-mode differentiation (a ``custom_vjp``).
    """
    return x


def _forward(x):
    return x, None


def _backward(_, cotangent):
    first = jnp.ravel(jax.tree.leaves(cotangent)[0])[0]
    same = jax.lax.cond(
        jnp.isfinite(first),
        lambda c: c,
        lambda c: jax.tree.map(lambda y: y * 1, c),  # the same values, another branch
        cotangent,
    )
    return (same,)


kept_cotangent.defvjp(_forward, _backward)

"""The known motions (SPEC section 5): the disturbance and the nominal trajectories.

All functions take times t of any shape and return (theta, omega, alpha) of the same shape
(or with a trailing limb axis), in rad, rad/s, rad/s^2.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

__all__ = ["constant_velocity", "disturbance_motion"]


def disturbance_motion(target: Array, duration: Array, t: Array) -> tuple[Array, Array, Array]:
    """From rest at 0, constant acceleration to ``target`` in ``duration``, then hold.

    alpha_d = 2 target / duration^2 on [0, duration), 0 afterwards:
    theta = alpha_d t^2 / 2, omega = alpha_d t while moving; theta = target, omega = 0 after.
    """
    alpha_d = 2.0 * target / duration**2
    moving = t < duration
    tc = jnp.clip(t, 0.0, duration)
    theta = jnp.where(moving, 0.5 * alpha_d * tc**2, target)
    omega = jnp.where(moving, alpha_d * tc, 0.0)
    alpha = jnp.where(moving, alpha_d, 0.0)
    return theta, omega, alpha


def constant_velocity(theta0: Array, omega0: Array, t: Array) -> tuple[Array, Array, Array]:
    """theta_nom(t) = theta0 + omega0 t. ``theta0``, ``omega0``: (c,); ``t``: (...,) -> (..., c)."""
    t = jnp.asarray(t)[..., None]
    theta = theta0 + omega0 * t
    omega = jnp.broadcast_to(omega0, theta.shape)
    return theta, omega, jnp.zeros_like(theta)

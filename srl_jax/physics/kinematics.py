"""Kinematics of hinged point-mass limbs (SPEC section 2).

For limb i with pivot p_i, unit axis u_i, unit zero direction d_i (d_i . u_i = 0),
e_i = u_i x d_i and COM distance l_i, at angle theta, rate omega and acceleration alpha:

    r_i = p_i + l_i (cos theta d_i + sin theta e_i)
    v_i = l_i omega (-sin theta d_i + cos theta e_i)
    a_i = l_i alpha (-sin theta d_i + cos theta e_i) - l_i omega^2 (cos theta d_i + sin theta e_i)

Every function broadcasts over leading batch dimensions: angles of shape (..., n) give
vectors of shape (..., n, 3).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from srl_jax.core.types import System

__all__ = ["com_acceleration", "com_position", "com_velocity", "safe_norm", "swing_frame"]


def safe_norm(x: Array, axis: int = -1) -> Array:
    """|x| with a zero gradient where x = 0 (a subgradient; ``jnp.linalg.norm`` gives NaN)."""
    square = jnp.sum(x**2, axis=axis)
    positive = square > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, square, 1.0)), 0.0)


def swing_frame(system: System) -> tuple[Array, Array]:
    """The limbs' swing plane: (d, e), each (n, 3), with e = u x d."""
    d = system.zero_direction
    return d, jnp.cross(system.axis, d)


def _radial_tangent(system: System, theta: Array) -> tuple[Array, Array]:
    d, e = swing_frame(system)
    c, s = jnp.cos(theta)[..., None], jnp.sin(theta)[..., None]
    return c * d + s * e, -s * d + c * e


def com_position(system: System, theta: Array) -> Array:
    """COM positions r_i (..., n, 3) in H (m) for angles theta (..., n) in rad."""
    radial, _ = _radial_tangent(system, theta)
    return system.pivot + system.com_distance[..., None] * radial


def com_velocity(system: System, theta: Array, omega: Array) -> Array:
    """COM velocities v_i (..., n, 3) in H (m/s)."""
    _, tangent = _radial_tangent(system, theta)
    return (system.com_distance * omega)[..., None] * tangent


def com_acceleration(system: System, theta: Array, omega: Array, alpha: Array) -> Array:
    """COM accelerations a_i (..., n, 3) in H (m/s^2): tangential plus centripetal."""
    radial, tangent = _radial_tangent(system, theta)
    l = system.com_distance
    return (l * alpha)[..., None] * tangent - (l * omega**2)[..., None] * radial

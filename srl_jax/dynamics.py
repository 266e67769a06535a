"""The load the limbs put on the wearer at T10 (SPEC section 3, the paper's eq. 1).

    M = sum_i r_i x m_i (g - a_i)        F = sum_i m_i (g - a_i)

M is the moment and F the force that the limbs apply to the human about T10: what a
force/torque sensor between the trunk and a massless harness carrying the limbs measures
(a MuJoCo ``torque`` sensor at T10 reads -M). The paper's a_h,i is the d'Alembert
acceleration -a_i.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.kinematics import com_acceleration, com_position
from srl_jax.system import System

__all__ = ["force", "force_at_t10", "moment", "moment_about_t10", "moment_norm"]


def _loads(system: System, theta: Array, omega: Array, alpha: Array) -> tuple[Array, Array]:
    r = com_position(system, theta)
    f = system.mass[..., None] * (system.gravity - com_acceleration(system, theta, omega, alpha))
    return r, f


def moment_about_t10(system: System, theta: Array, omega: Array, alpha: Array) -> Array:
    """The moment M (..., 3) the limbs apply to the human about T10, in N m.

    Args:
        system: the limbs (see :func:`srl_jax.build_system`).
        theta: (..., n) joint angles (rad).
        omega: (..., n) joint rates (rad/s).
        alpha: (..., n) joint accelerations (rad/s^2).

    Leading dimensions broadcast; the result has the inputs' floating dtype.
    """
    r, f = _loads(system, theta, omega, alpha)
    return jnp.sum(jnp.cross(r, f), axis=-2)


def force_at_t10(system: System, theta: Array, omega: Array, alpha: Array) -> Array:
    """The force F (..., 3) the limbs apply to the human at T10, in N."""
    _, f = _loads(system, theta, omega, alpha)
    return jnp.sum(f, axis=-2)


def moment_norm(system: System, theta: Array, omega: Array, alpha: Array) -> Array:
    """|M| (...), the Euclidean norm of :func:`moment_about_t10` (N m)."""
    return jnp.linalg.norm(moment_about_t10(system, theta, omega, alpha), axis=-1)


moment = jax.jit(moment_about_t10)
"""jit-compiled :func:`moment_about_t10`: ``srl_jax.moment(system, theta, omega, alpha)``."""
force = jax.jit(force_at_t10)
"""jit-compiled :func:`force_at_t10`: ``srl_jax.force(system, theta, omega, alpha)``."""

"""The load the limbs put on the wearer at T10 (SPEC section 3, the paper's eq. 1).

    M = sum_i r_i x m_i (g - a_i)        F = sum_i m_i (g - a_i)

M is the moment and F the force that the limbs apply to the human about T10: what a
force/torque sensor between the trunk and a massless harness carrying the limbs measures
(a MuJoCo ``torque`` sensor at T10 reads -M). The paper's a_h,i is the d'Alembert
acceleration -a_i.

This is the analytic backend, in closed form; :mod:`srl_jax.physics.backend` puts it and
MuJoCo XLA's behind one interface (``srl_jax.moment`` takes either system).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from srl_jax.core.types import System
from srl_jax.physics.kinematics import com_acceleration, com_position, com_velocity, swing_frame
from srl_jax.physics.loads import no_loads, point_wrench
from srl_jax.physics.trunk import frame_gravity

__all__ = [
    "MomentBasis",
    "force_at_t10",
    "moment_about_t10",
    "moment_basis",
    "moment_components",
    "moment_from_basis",
    "wrench_at_t10",
    "wrench_basis",
]


def _loads(system: System, theta: Array, omega: Array, alpha: Array, load=None):
    """The COMs r_i and what each limb pushes on the trunk, m_i (g - a_i) (..., n, 3).

    With a moving trunk (``load.trunk``) g is the frame's g_eff(r_i, v_i)
    (:func:`srl_jax.physics.trunk.frame_gravity`).
    """
    r = com_position(system, theta)
    g = system.gravity
    if load is not None and load.trunk is not None:
        g = frame_gravity(load.trunk, g, r, com_velocity(system, theta, omega))
    f = system.mass[..., None] * (g - com_acceleration(system, theta, omega, alpha))
    return r, f


def moment_about_t10(system: System, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """The moment M (..., 3) the limbs apply to the human about T10, in N m.

    Args:
        system: the limbs (see :func:`srl_jax.build_system`).
        theta: (..., n) joint angles (rad).
        omega: (..., n) joint rates (rad/s).
        alpha: (..., n) joint accelerations (rad/s^2).
        load: :class:`~srl_jax.core.types.PointLoads` in the limbs' hands (values
            broadcasting against the batch), or None (:mod:`srl_jax.physics.loads`).

    Leading dimensions broadcast; the result has the inputs' floating dtype. With
    ``load.trunk`` (the wearer's trunk moving, :mod:`srl_jax.physics.trunk`) M and F are in
    H's axes, which turn with the trunk.
    """
    r, f = _loads(system, theta, omega, alpha, load)
    m = jnp.sum(jnp.cross(r, f), axis=-2)
    if no_loads(load):
        return m
    return m + point_wrench(system, load, theta, omega, alpha)[..., :3]


def wrench_at_t10(system: System, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """(M, F) (..., 6) at T10: :func:`moment_about_t10`, then :func:`force_at_t10`."""
    r, f = _loads(system, theta, omega, alpha, load)
    w = jnp.concatenate([jnp.sum(jnp.cross(r, f), axis=-2), jnp.sum(f, axis=-2)], -1)
    if no_loads(load):
        return w
    return w + point_wrench(system, load, theta, omega, alpha)


def force_at_t10(system: System, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """The force F (..., 3) the limbs apply to the human at T10, in N."""
    _, f = _loads(system, theta, omega, alpha, load)
    out = jnp.sum(f, axis=-2)
    if no_loads(load):
        return out
    return out + point_wrench(system, load, theta, omega, alpha)[..., 3:]


class MomentBasis(NamedTuple):
    """M (or any linear function of the wrench) as a linear map of per-limb features.

    See :func:`moment_basis` (K = 3 columns: M) and :func:`wrench_basis` (K = 6: M, F).

    Attributes:
        constant: (K,) the part without features (for M: sum_i m_i p_i x g, N m).
        basis: (n, 5, K) the vectors multiplying the features [cos theta, sin theta, A, B,
            alpha] of each limb.
    """

    constant: Array
    basis: Array


def moment_basis(system: System) -> MomentBasis:
    """The moment written as a linear function of five features per limb.

    With c = cos theta, s = sin theta, A = -alpha s - omega^2 c and B = alpha c - omega^2 s
    (so that a_i = l (A d + B e)), and d x e = u,

        r_i x m_i (g - a_i) = m_i [p x g + c l (d x g) + s l (e x g)
                                   - A l (p x d) - B l (p x e) - alpha l^2 u].

    Scoring thousands of candidates then costs one sincos and a small matrix product per
    limb, instead of building each COM vector.
    """
    d, e = swing_frame(system)
    p, g, l, m = system.pivot, system.gravity, system.com_distance[:, None], system.mass[:, None]
    rows = [
        l * jnp.cross(d, g),
        l * jnp.cross(e, g),
        -l * jnp.cross(p, d),
        -l * jnp.cross(p, e),
        -(l**2) * system.axis,
    ]
    constant = jnp.sum(m * jnp.cross(p, jnp.broadcast_to(g, p.shape)), axis=0)
    return MomentBasis(constant=constant, basis=m[:, None, :] * jnp.stack(rows, axis=1))


def wrench_basis(system: System) -> MomentBasis:
    """The wrench (M, F) on the wearer at T10 as a linear function of the same features.

    F = sum_i m_i (g - a_i) = sum_i m_i g - A m_i l d - B m_i l e, so the force columns
    (3..5) hold zeros for cos theta, sin theta and alpha. Columns 0..2 are
    :func:`moment_basis`'s.
    """
    moment = moment_basis(system)
    d, e = swing_frame(system)
    ml = (system.mass * system.com_distance)[:, None]
    zero = jnp.zeros_like(d)
    rows = jnp.stack([zero, zero, -ml * d, -ml * e, zero], axis=1)
    weight = jnp.sum(system.mass) * system.gravity
    return MomentBasis(
        constant=jnp.concatenate([moment.constant, weight]),
        basis=jnp.concatenate([moment.basis, rows], axis=-1),
    )


def moment_components(
    basis: MomentBasis, theta: Array, omega: Array, alpha: Array
) -> tuple[Array, ...]:
    """The K components of a :class:`MomentBasis`, each (...): (Mx, My, Mz) for M's.

    The sum over limbs and features is written out as products of batch-shaped arrays with
    scalars, so the whole evaluation is one elementwise loop over the batch. An einsum over
    the small limb and feature axes instead becomes a batched dot that XLA's CPU backend
    does not vectorise: scoring a control step's candidates this way is about 3x faster
    on the CPU, and no slower on a GPU (``benchmarks/moment_formulation.py``).
    """
    c, s = jnp.cos(theta), jnp.sin(theta)
    w2 = omega**2
    features = (c, s, -alpha * s - w2 * c, alpha * c - w2 * s, alpha)
    n = basis.basis.shape[0]
    return tuple(
        basis.constant[k]
        + sum(x[..., i] * basis.basis[i, f, k] for f, x in enumerate(features) for i in range(n))
        for k in range(basis.constant.shape[-1])
    )


def moment_from_basis(basis: MomentBasis, theta: Array, omega: Array, alpha: Array) -> Array:
    """M (..., 3) from a :class:`MomentBasis`; equal to :func:`moment_about_t10`."""
    return jnp.stack(moment_components(basis, theta, omega, alpha), axis=-1)

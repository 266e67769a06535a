r"""Loads in the limbs' hands: payloads held and forces from the surroundings.

A load sits at a point of a limb (:class:`~srl_jax.core.types.PointLoads`): a payload of
mass m held rigidly there, and a force f that the surroundings push on the limb there (a
wall the tool presses against). Whatever holds the limbs passes both on to the trunk, so
they add to the wrench at T10 what a body welded at the point and a force applied there
(MuJoCo's ``xfrc_applied``) add to MuJoCo's sensors:

    F_j = m_j (g - a_j) + f_j,        M_j = r_j x F_j,

with r_j and a_j the point's position (about T10) and acceleration. In the closed form the
point is at distance s along limb i's COM line, so (SPEC section 2 with l = s)

    r_j = p_i + s (cos theta d_i + sin theta e_i),
    a_j = s alpha (-sin theta d_i + cos theta e_i) - s omega^2 (cos theta d_i + sin theta e_i).

A force in the limb's frame turns with the limb: f = f_x radial + f_y tangent + f_z u_i.
MuJoCo XLA's loads are in :mod:`srl_jax.physics.mjx_backend`.

When the wearer's trunk moves (``PointLoads.trunk``, :mod:`srl_jax.physics.trunk`), g is the
moving frame's field g_eff(r, v) at each point, for the payloads and for the limbs' own
masses alike, and a force given in the world turns into H: :func:`load_wrench` adds what
that changes against the still trunk, so that the closed form's fast model of the limbs
(its :class:`~srl_jax.physics.dynamics.MomentBasis`, built with the still g) plus this is
the whole wrench.

When a load acts is a :class:`~srl_jax.core.types.LoadSchedule`: :func:`loads_at` gives the
loads at given times, as they are or as a planner that sees a load only when it happens
expects them.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.core.types import LoadSchedule, PointLoads, System
from srl_jax.physics.kinematics import com_position, com_velocity, swing_frame
from srl_jax.physics.trunk import TrunkState, frame_gravity, world_to_h

__all__ = [
    "load_levels",
    "load_wrench",
    "loads_at",
    "no_loads",
    "point_wrench",
    "select_loads",
    "take_rows",
    "TrunkBasis",
    "stacked_basis",
    "trunk_extra",
    "trunk_features",
    "with_trunk",
]


TIME_SLACK = 1e-6
"""Seconds within which a time counts as an event's (round-off of k dt)."""


def _smoothstep(x: Array) -> Array:
    """0 below 0, 1 above 1, and the minimum-jerk rise 10 x^3 - 15 x^4 + 6 x^5 between."""
    x = jnp.clip(x, 0.0, 1.0)
    return x**3 * (10.0 + x * (-15.0 + 6.0 * x))


def load_levels(schedule: LoadSchedule, t: Array) -> Array:
    """(..., L) how much of each load acts at times t (...,): 0 to 1.

    1 over [start, end) (to :data:`TIME_SLACK`), 0 outside; with a ramp, a minimum-jerk
    rise over ``ramp`` after ``start`` and the same fall over ``ramp`` before ``end``. A
    step without one.
    """
    t = jnp.asarray(t)[..., None]
    # Times on the control grid are k dt in floating point: an event at a step's time acts
    # from that step (1 us of slack, far below any control period).
    on = (t >= schedule.start - TIME_SLACK) & (t < schedule.end - TIME_SLACK)
    ramp = jnp.where(schedule.ramp > 0, schedule.ramp, 1.0)
    rise = _smoothstep((t - schedule.start) / ramp)
    fall = _smoothstep((schedule.end - t) / ramp)
    smooth = jnp.where(schedule.ramp > 0, jnp.minimum(rise, fall), 1.0)
    return jnp.where(on, smooth, 0.0).astype(jnp.result_type(t, schedule.mass))


def loads_at(schedule: LoadSchedule | None, t: Array, seen_at: Array | None = None):
    """The :class:`PointLoads` at times t (...,): values (..., L) and (..., L, 3).

    ``seen_at`` (a time, or None): a load that is not ``known`` in advance is taken at that
    time at every t (it stays as it was last seen): what a planner at ``seen_at`` expects.
    None: every load as it is.
    """
    if schedule is None:
        return None
    level = load_levels(schedule, t)
    if seen_at is not None and not all(schedule.known):
        now = load_levels(schedule, jnp.broadcast_to(seen_at, jnp.shape(t)))
        known = jnp.asarray(schedule.known)
        level = jnp.where(known, level, now)
    return PointLoads(
        mass=level * schedule.mass,
        force=level[..., None] * schedule.force,
        distance=jnp.broadcast_to(schedule.distance, level.shape).astype(level.dtype),
        trunk=None,
        limb=schedule.limb,
        site=schedule.site,
        body=schedule.body,
        frame=schedule.frame,
    )


def with_trunk(load: PointLoads | None, trunk: TrunkState | None) -> PointLoads | None:
    """The loads with the trunk's motion at the same instants (L = 0 loads if none)."""
    if trunk is None:
        return load
    if load is None:
        shape = trunk.angle.shape[:-1]
        zero = jnp.zeros(shape + (0,), trunk.angle.dtype)
        return PointLoads(
            mass=zero, force=zero[..., None] * jnp.zeros(3), distance=zero, trunk=trunk
        )
    return dataclasses.replace(load, trunk=trunk)


def no_loads(load: PointLoads | None) -> bool:
    """Whether there is nothing to add (no loads at all and a still trunk; static)."""
    return load is None or (load.n_loads == 0 and load.trunk is None)


def take_rows(load: PointLoads | None, rows) -> PointLoads | None:
    """The loads at some rows of their leading axis (an index, a slice, an array); None if none."""
    if load is None:
        return None
    return jax.tree.map(lambda x: x[rows], load)


def select_loads(load: PointLoads | None, limbs: tuple[int, ...]) -> PointLoads | None:
    """The loads on ``limbs``, their limb renumbered to its place in ``limbs``; None if none.

    The trunk's motion, if any, is kept (it loads every limb).
    """
    if no_loads(load):
        return None
    keep = [j for j, i in enumerate(load.limb) if i in limbs]
    if not keep:
        return with_trunk(None, load.trunk)
    idx = jnp.asarray(keep)
    return PointLoads(
        mass=load.mass[..., idx],
        force=load.force[..., idx, :],
        distance=load.distance[..., idx],
        trunk=load.trunk,
        limb=tuple(limbs.index(load.limb[j]) for j in keep),
        site=tuple(load.site[j] for j in keep),
        body=tuple(load.body[j] for j in keep),
        frame=tuple(load.frame[j] for j in keep),
    )


def point_wrench(system: System, load: PointLoads, theta: Array, omega: Array, alpha: Array):
    """(M, F) (..., 6) the point loads put on the trunk at T10, in closed form (N m, N).

    ``theta``, ``omega``, ``alpha``: (..., n) the limbs' states; ``load``'s values (..., L)
    broadcast against their batch. With ``load.trunk`` the payloads weigh g_eff and a force
    in the world turns into H.
    """
    if load.n_loads == 0:
        shape = jnp.broadcast_shapes(theta.shape[:-1], load.mass.shape[:-1])
        return jnp.zeros(shape + (6,), jnp.result_type(theta, load.mass))
    idx = jnp.asarray(load.limb)
    d, e = swing_frame(system)
    d, e, u, p = d[idx], e[idx], system.axis[idx], system.pivot[idx]
    th, om, al = theta[..., idx], omega[..., idx], alpha[..., idx]
    c, s = jnp.cos(th)[..., None], jnp.sin(th)[..., None]
    radial, tangent = c * d + s * e, -s * d + c * e
    dist = load.distance[..., None]
    r = p + dist * radial
    a = dist * (al[..., None] * tangent - (om**2)[..., None] * radial)
    f = load.force
    in_limb = jnp.asarray([frame == "limb" for frame in load.frame])[:, None]
    turned = f[..., 0:1] * radial + f[..., 1:2] * tangent + f[..., 2:3] * u
    if load.trunk is None:
        g = system.gravity
        f = jnp.where(in_limb, turned, f)
    else:
        v = dist * om[..., None] * tangent
        g = frame_gravity(load.trunk, system.gravity, r, v)
        f = jnp.where(in_limb, turned, world_to_h(load.trunk, f))
    total = load.mass[..., None] * (g - a) + f
    return jnp.concatenate([jnp.sum(jnp.cross(r, total), -2), jnp.sum(total, -2)], -1)


def load_wrench(system: System, load: PointLoads, theta: Array, omega: Array, alpha: Array):
    """(M, F) (..., 6) the loads add at T10 to the still trunk's limbs (N m, N).

    The point loads (:func:`point_wrench`) and, with ``load.trunk``, what the moving frame
    adds to the limbs' own masses: sum r_i x m_i (g_eff(r_i, v_i) - g) and its force.
    ``theta``, ``omega``, ``alpha``: (..., n) the limbs' states; ``load``'s values (..., L)
    broadcast against their batch.
    """
    out = point_wrench(system, load, theta, omega, alpha)
    if load.trunk is None:
        return out
    r, v = com_position(system, theta), com_velocity(system, theta, omega)
    extra = system.mass[..., None] * (
        frame_gravity(load.trunk, system.gravity, r, v) - system.gravity
    )
    limbs = jnp.concatenate([jnp.sum(jnp.cross(r, extra), -2), jnp.sum(extra, -2)], -1)
    return out + limbs


class TrunkBasis(NamedTuple):
    """What a moving frame adds to the limbs' wrench, as per-row linear maps of features.

    With c = cos theta, s = sin theta and w the joint's rate, limb i's part of
    sum r x m (g_eff - g) and sum m (g_eff - g) (:func:`load_wrench` without point loads) is

        sum_f x_f(c, s, w) coefficient[row, i, f]

    over the features x = (1, c, s, c^2, c s, s^2, w s, w c, w c s, w c^2, w s^2): exact
    (``stacked_basis(trunk_features(system, frame))`` derives it), and far cheaper to score
    thousands of plans with than the cross products themselves.

    Attributes:
        coefficient: (R, n, 11, 6) the moment's (0..2) and force's (3..5) coefficients.
    """

    coefficient: Array


def trunk_features(system: System, frame) -> tuple[tuple[Array, Array | None], ...]:
    """The 11 features' coefficients of a :class:`TrunkBasis`, feature by feature.

    For each feature x_f (``TrunkBasis``'s order) the pair (moment, force), each
    (R, n, 3) at the frame's R rows (a ``FrameMotion``), the limb's mass included; the
    force is None where it is zero (c^2, c s, s^2 and the rate's products with them).

    F_extra / m = a0 + c a1 + s a2 + w s a3 + w c a4 with A = -[alpha]x - [w]x[w]x (the
    frame's linear part), q = p - pivot, a0 = (R^T g - g) + A q, a1 = l A d, a2 = l A e,
    a3 = 2 l [w]x d, a4 = -2 l [w]x e; the moment is (p + l c d + l s e) x m F_extra.
    Unstacked, so that a consumer that maps them (the receding window's lanes,
    :func:`srl_jax.task.task.make_task`) computes them in one elementwise pass.
    """
    d, e = swing_frame(system)
    p, l, m = system.pivot, system.com_distance[:, None], system.mass[:, None]
    w = frame.angular_velocity[:, None, :]  # (R, 1, 3)
    alpha = frame.angular_acceleration[:, None, :]

    def apply(x):  # A x, x (R or 1, n, 3)
        return -jnp.cross(alpha, x) - jnp.cross(w, jnp.cross(w, x))

    q = p - frame.pivot[:, None, :]
    a0 = (frame.gravity - system.gravity)[:, None, :] + apply(q)
    a1, a2 = l * apply(d[None]), l * apply(e[None])
    a3, a4 = 2 * l * jnp.cross(w, d[None]), -2 * l * jnp.cross(w, e[None])
    ld, le = l * d, l * e
    cross = jnp.cross
    moment = [
        cross(p, a0),  # 1
        cross(p, a1) + cross(ld, a0),  # c
        cross(p, a2) + cross(le, a0),  # s
        cross(ld, a1),  # c^2
        cross(ld, a2) + cross(le, a1),  # c s
        cross(le, a2),  # s^2
        cross(p, a3),  # w s
        cross(p, a4),  # w c
        cross(ld, a3) + cross(le, a4),  # w c s
        cross(ld, a4),  # w c^2
        cross(le, a3),  # w s^2
    ]
    force = [a0, a1, a2, None, None, None, a3, a4, None, None, None]
    return tuple(
        (m * jnp.broadcast_to(x, a0.shape), None if y is None else m * y)
        for x, y in zip(moment, force, strict=True)
    )


def stacked_basis(features) -> TrunkBasis:
    """:func:`trunk_features`' pairs stacked into a :class:`TrunkBasis`."""
    zero = jnp.zeros_like(features[0][0])
    moment = jnp.stack([x for x, _ in features], -2)
    force = jnp.stack([zero if y is None else y for _, y in features], -2)
    return TrunkBasis(jnp.concatenate([moment, force], -1))


def trunk_extra(
    basis: TrunkBasis, rows, theta: Array, omega: Array, outputs: int = 6, constant: bool = True
) -> Array:
    """(K, outputs) the moving frame's part of the limbs' wrench at rows (K,), states (K, n).

    ``outputs``: 3 for the moment alone, 6 for the moment and the force. ``constant``: with
    the part that does not depend on the state (False: its caller has it already, e.g. in
    a task's fixed part). Written out limb by limb and feature by feature with
    scalar-shaped arrays (as :func:`srl_jax.physics.dynamics.moment_components`): one
    elementwise loop over the plans.
    """
    coefficient = basis.coefficient[rows]  # (K, n, 11, 6)
    out = [jnp.sum(coefficient[..., 0, k], -1) if constant else 0.0 for k in range(outputs)]
    for i in range(theta.shape[-1]):
        c, s, w = jnp.cos(theta[..., i]), jnp.sin(theta[..., i]), omega[..., i]
        cs = c * s
        features = (None, c, s, c * c, cs, s * s, w * s, w * c, w * cs, w * c * c, w * s * s)
        for k in range(outputs):
            column = coefficient[..., i, :, k]
            total = features[1] * column[..., 1]
            for f in range(2, 11):
                total = total + features[f] * column[..., f]
            out[k] = out[k] + total
    return jnp.stack(out, -1)

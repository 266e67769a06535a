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

When a load acts is a :class:`~srl_jax.core.types.LoadSchedule`: :func:`loads_at` gives the
loads at given times, as they are or as a planner that sees a load only when it happens
expects them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.core.types import LoadSchedule, PointLoads, System
from srl_jax.physics.kinematics import swing_frame

__all__ = ["load_levels", "load_wrench", "loads_at", "no_loads", "select_loads", "take_rows"]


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
        limb=schedule.limb,
        site=schedule.site,
        body=schedule.body,
        frame=schedule.frame,
    )


def no_loads(load: PointLoads | None) -> bool:
    """Whether there is nothing to add (no loads at all; static)."""
    return load is None or load.n_loads == 0


def take_rows(load: PointLoads | None, rows) -> PointLoads | None:
    """The loads at some rows of their leading axis (an index, a slice, an array); None if none."""
    if load is None:
        return None
    return jax.tree.map(lambda x: x[rows], load)


def select_loads(load: PointLoads | None, limbs: tuple[int, ...]) -> PointLoads | None:
    """The loads on ``limbs``, their limb renumbered to its place in ``limbs``; None if none."""
    if no_loads(load):
        return None
    keep = [j for j, i in enumerate(load.limb) if i in limbs]
    if not keep:
        return None
    idx = jnp.asarray(keep)
    return PointLoads(
        mass=load.mass[..., idx],
        force=load.force[..., idx, :],
        distance=load.distance[..., idx],
        limb=tuple(limbs.index(load.limb[j]) for j in keep),
        site=tuple(load.site[j] for j in keep),
        body=tuple(load.body[j] for j in keep),
        frame=tuple(load.frame[j] for j in keep),
    )


def load_wrench(system: System, load: PointLoads, theta: Array, omega: Array, alpha: Array):
    """(M, F) (..., 6) the loads add at T10, in closed form (N m, N).

    ``theta``, ``omega``, ``alpha``: (..., n) the limbs' states; ``load``'s values (..., L)
    broadcast against their batch.
    """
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
    f = jnp.where(in_limb, turned, f)
    total = load.mass[..., None] * (system.gravity - a) + f
    return jnp.concatenate([jnp.sum(jnp.cross(r, total), -2), jnp.sum(total, -2)], -1)

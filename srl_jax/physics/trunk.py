r"""The wearer's trunk in motion: the body frame H turning about a pivot (issue 28).

H (T10, the mounts, the limbs' pivots) is fixed to the trunk. The trunk turns about a pivot
c (in H; L5/S1 by default) that is fixed in the world, by three angles q = (flexion,
lateral, axial), applied in that order (a Cardan sequence, as ISB's for the trunk):

    R(q) = R_y(flexion) R_x(lateral) R_z(axial)        (world from H; q = 0: upright)

so flexion turns the trunk forward (+x, about +y), lateral bending turns it to the right
(-y, about +x), and axial rotation turns its front to the left (about +z). The world's axes
are H's when upright, and gravity there is the system's ``gravity``.

A point at r in H (about T10), moving at v and accelerating at a relative to H, then has,
in H's axes, the acceleration a + alpha x rho + w x (w x rho) + 2 w x v (rho = r - c;
w, alpha the trunk's angular velocity and acceleration in H). What the limbs push on the
trunk at T10 is still sum r x m (g - a) and sum m (g - a) (SPEC section 3), now with

    g_eff(r, v) = R^T g - alpha x rho - w x (w x rho) - 2 w x v

in place of g: gravity turning in H, and the Euler, centripetal and Coriolis terms.
:func:`frame_gravity` is that field; :mod:`srl_jax.physics.dynamics` and
:mod:`srl_jax.physics.loads` use it. A trunk held still at an angle q is the still trunk
with gravity R(q)^T g, exactly (every other term is 0).

How the trunk moves over time is a :class:`TrunkSchedule` (in
:class:`~srl_jax.core.types.PlannerParams`): a minimum-jerk bend and back, a sway, or a
recorded motion. :func:`trunk_at` gives its state at given times, as it is or as a planner
that senses it expects it (:mod:`srl_jax.physics.sensing`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

__all__ = [
    "MOTIONS",
    "FrameMotion",
    "TrunkSchedule",
    "TrunkState",
    "angular_motion",
    "extrapolate",
    "frame_motion",
    "frame_gravity",
    "hedged_futures",
    "rotation",
    "trunk_at",
    "trunk_motion",
]

MOTIONS = ("bend", "sway", "recorded")
"""The kinds of trunk motion a :class:`TrunkSchedule` describes."""


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["angle", "rate", "acceleration", "pivot"],
    meta_fields=[],
)
@dataclasses.dataclass(frozen=True)
class TrunkState:
    """The trunk's motion at some instants (SI units).

    Attributes:
        angle: (..., 3) flexion (forward +), lateral bending (right +), axial rotation
            (left +), in rad, applied in that order (:func:`rotation`).
        rate: (..., 3) their rates (rad/s).
        acceleration: (..., 3) their second derivatives (rad/s^2).
        pivot: (..., 3) the point of H the trunk turns about (m, about T10).
    """

    angle: Array
    rate: Array
    acceleration: Array
    pivot: Array


def rotation(angle: Array) -> Array:
    """R (..., 3, 3), world from H, of trunk angles (..., 3): R_y(q0) R_x(q1) R_z(q2).

    Multiplied out entry by entry (one elementwise expression: no batched 3x3 products
    for thousands of rows).
    """
    ca, cb, cg = (jnp.cos(angle[..., i]) for i in range(3))
    sa, sb, sg = (jnp.sin(angle[..., i]) for i in range(3))
    rows = [
        [ca * cg + sa * sb * sg, sa * sb * cg - ca * sg, sa * cb],
        [cb * sg, cb * cg, -sb],
        [ca * sb * sg - sa * cg, ca * sb * cg + sa * sg, ca * cb],
    ]
    return jnp.stack([jnp.stack(r, -1) for r in rows], -2)


def _angular_velocity(angle: Array, rate: Array) -> Array:
    """W (..., 3) in H of the Cardan angles' rates: Rz^T Rx^T q0' y + Rz^T q1' x + q2' z."""
    cb, sb = jnp.cos(angle[..., 1]), jnp.sin(angle[..., 1])
    cg, sg = jnp.cos(angle[..., 2]), jnp.sin(angle[..., 2])
    q0, q1, q2 = rate[..., 0], rate[..., 1], rate[..., 2]
    pitch = cb * q0  # Rx^T q0' y = (0, cb q0', -sb q0'), then turned by Rz^T
    return jnp.stack([sg * pitch + cg * q1, cg * pitch - sg * q1, q2 - sb * q0], -1)


def angular_motion(trunk: TrunkState) -> tuple[Array, Array]:
    """(w, alpha) (..., 3) each: the trunk's angular velocity and acceleration in H.

    alpha is the time derivative of w's H components (equal to the world derivative's, in
    H's axes, since w x w = 0), by forward-mode differentiation along (rate, acceleration).
    """
    w, alpha = jax.jvp(
        _angular_velocity, (trunk.angle, trunk.rate), (trunk.rate, trunk.acceleration)
    )
    return w, alpha


class FrameMotion(NamedTuple):
    """A moving trunk's frame at some instants, ready to use (:func:`frame_motion`).

    Attributes:
        rotation: (..., 3, 3) R, world from H.
        gravity: (..., 3) R^T g, gravity in H.
        angular_velocity: (..., 3) w in H.
        angular_acceleration: (..., 3) alpha in H.
        pivot: (..., 3) the pivot in H (m).
    """

    rotation: Array
    gravity: Array
    angular_velocity: Array
    angular_acceleration: Array
    pivot: Array


def frame_motion(trunk, gravity: Array) -> FrameMotion:
    """The :class:`FrameMotion` of a :class:`TrunkState` (a FrameMotion as it is).

    The planners' task computes it once for its rows, so that scoring thousands of plans
    does not turn the same matrices again (:func:`srl_jax.task.task.make_task`).
    """
    if isinstance(trunk, FrameMotion):
        return trunk
    rot = rotation(trunk.angle)
    w, alpha = angular_motion(trunk)
    g = sum(rot[..., j, :] * gravity[j] for j in range(3))  # R^T g
    return FrameMotion(rot, g, w, alpha, trunk.pivot)


def frame_gravity(trunk, gravity: Array, r: Array, v: Array) -> Array:
    """g_eff (..., P, 3) at points r (..., P, 3) moving at v (..., P, 3) relative to H.

    R^T g - alpha x rho - w x (w x rho) - 2 w x v with rho = r - pivot: what a point mass
    m at rest relative to H weighs on the trunk per kg (``gravity``: g in the world, H's
    axes when upright). ``trunk``: a :class:`TrunkState` or its :class:`FrameMotion`,
    values (..., 3) broadcasting over the points.
    """
    f = frame_motion(trunk, gravity)
    rho = r - f.pivot[..., None, :]
    w, alpha = f.angular_velocity[..., None, :], f.angular_acceleration[..., None, :]
    g = f.gravity[..., None, :]
    return g - jnp.cross(alpha, rho) - jnp.cross(w, jnp.cross(w, rho)) - 2.0 * jnp.cross(w, v)


def world_to_h(trunk, vector: Array) -> Array:
    """World vectors (..., P, 3) in H's axes at the trunk's angles (..., 3): R^T f."""
    rot = trunk.rotation if isinstance(trunk, FrameMotion) else rotation(trunk.angle)
    return jnp.einsum("...ji,...pj->...pi", rot, vector)


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=[
        "target",
        "start",
        "duration",
        "hold",
        "amplitude",
        "period",
        "table",
        "table_dt",
        "pivot",
        "estimate",
        "estimate_lag",
        "rate_time",
        "rate_std",
        "noise",
        "latency",
        "key",
        "postures",
    ],
    meta_fields=["kind", "future", "hedge", "hedge_stride"],
)
@dataclasses.dataclass(frozen=True)
class TrunkSchedule:
    """How the trunk moves over an episode, and what the planner knows of it (traced).

    ``kind`` (static) picks the numbers that apply:

    * ``bend``: a minimum-jerk move from upright to ``target`` from ``start`` over
      ``duration``, ``hold`` there, and the same move back;
    * ``sway``: ``amplitude sin(2 pi t / period)`` per axis (an amplitude of 0: still);
    * ``recorded``: ``table`` (K, 3, 3), the angles, rates and accelerations sampled every
      ``table_dt`` from t = 0 (a file resampled to the control period), held after the last.

    ``future`` (static): ``known`` (the planner sees the motion to the end, the oracle),
    ``predicted`` or ``still`` (:mod:`srl_jax.physics.sensing`: the planner at step k sees
    the filter's ``estimate[k]`` (3, 2) of the angles and rates at ``t_k - estimate_lag``
    and extrapolates it, or holds its angles). ``hedge`` (static): with a future not
    known, a receding planner's plans are also scored on :func:`hedged_futures` (0: not),
    each hedge at every ``hedge_stride``-th period start of the window (static), and on a
    move to each of ``postures`` (P >= 1).

    Attributes:
        target: (3,) the bend's angles (rad).
        start, duration, hold: () the bend's times (s).
        amplitude, period: (3,) the sway's (rad, s).
        table: (K, 3, 3) the recorded motion (rad, rad/s, rad/s^2), or (0, 3, 3).
        table_dt: () its sample period (s).
        pivot: (3,) the point of H the trunk turns about (m).
        estimate: (T, 3, 2) the sensed angles and rates at each step, or (0, 3, 2) (known).
        estimate_lag: () how long before t_k the estimate is of (s; the IMU's latency).
        rate_time: () the filter's model: the rates' correlation time (s,
            :func:`extrapolate`) ...
        rate_std: () ... and their stationary standard deviation (rad/s).
        noise: (2,) the IMU's white noise: angles (rad) and rates (rad/s), standard deviations.
        latency: () int, control periods between a motion and its reading.
        key: the PRNG key of the IMU's noise.
        postures: (P, 4) postures the wearer may move to (``wearer.sensing.hedge_postures``):
            flexion, lateral, axial (rad) and the move's duration (s); (0, 4): none.
    """

    target: Array
    start: Array
    duration: Array
    hold: Array
    amplitude: Array
    period: Array
    table: Array
    table_dt: Array
    pivot: Array
    estimate: Array
    estimate_lag: Array
    rate_time: Array
    rate_std: Array
    noise: Array
    latency: Array
    key: Array
    postures: Array
    kind: str = "bend"
    future: str = "known"
    hedge: float = 0.0
    hedge_stride: int = 1

    @property
    def hedges(self) -> int:
        """How many hedged futures a plan is also scored on (static).

        Six with ``hedge``, and one per posture.
        """
        return 6 * (self.hedge > 0) + self.postures.shape[0]


def _minimum_jerk(x: Array) -> tuple[Array, Array, Array]:
    """s, ds/dx, d2s/dx2 of 10 x^3 - 15 x^4 + 6 x^5, x clipped to [0, 1]."""
    x = jnp.clip(x, 0.0, 1.0)
    s = x**3 * (10.0 + x * (-15.0 + 6.0 * x))
    ds = 30.0 * x**2 * (1.0 - x) ** 2
    d2s = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return s, ds, d2s


def _bend(schedule: TrunkSchedule, t: Array) -> tuple[Array, Array, Array]:
    d = schedule.duration
    up = _minimum_jerk((t - schedule.start) / d)
    down = _minimum_jerk((t - schedule.start - d - schedule.hold) / d)
    scale = (1.0, 1.0 / d, 1.0 / d**2)
    return tuple(
        schedule.target * ((u - w) * k)[..., None] for u, w, k in zip(up, down, scale, strict=True)
    )


def _sway(schedule: TrunkSchedule, t: Array) -> tuple[Array, Array, Array]:
    k = 2.0 * math.pi / schedule.period
    phase = k * t[..., None]
    a = schedule.amplitude
    return a * jnp.sin(phase), a * k * jnp.cos(phase), -a * k**2 * jnp.sin(phase)


def _recorded(schedule: TrunkSchedule, t: Array) -> tuple[Array, Array, Array]:
    n = schedule.table.shape[0]
    x = jnp.clip(t / schedule.table_dt, 0.0, n - 1.0)
    i = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, n - 2)
    w = (x - i)[..., None, None]
    row = (1.0 - w) * schedule.table[i] + w * schedule.table[i + 1]
    past = (t / schedule.table_dt > n - 1.0)[..., None]
    return row[..., 0], jnp.where(past, 0.0, row[..., 1]), jnp.where(past, 0.0, row[..., 2])


_KINDS = {"bend": _bend, "sway": _sway, "recorded": _recorded}


def trunk_motion(schedule: TrunkSchedule, t: Array) -> TrunkState:
    """The trunk's true state at times t (...,): values (..., 3)."""
    t = jnp.asarray(t)
    angle, rate, acc = _KINDS[schedule.kind](schedule, t)
    dtype = jnp.result_type(t, schedule.pivot)
    return TrunkState(
        angle=angle.astype(dtype),
        rate=rate.astype(dtype),
        acceleration=acc.astype(dtype),
        pivot=jnp.broadcast_to(schedule.pivot, angle.shape).astype(dtype),
    )


def trunk_at(
    schedule: TrunkSchedule | None, t: Array, seen_at: Array | None = None, dt=None
) -> TrunkState | None:
    """The :class:`TrunkState` at times t (...,), as it is or as a planner at ``seen_at`` expects.

    ``seen_at`` None, or a ``known`` future: the true motion. Otherwise the planner at
    ``seen_at`` (step k = round(seen_at / dt)) knows the sensed estimate of the angles
    and rates at s = seen_at - ``estimate_lag``; ``predicted`` extrapolates it to t by the
    filter's model (:func:`extrapolate`), ``still`` holds its
    angles with zero rates.
    """
    if schedule is None:
        return None
    if seen_at is None or schedule.future == "known":
        return trunk_motion(schedule, t)
    t = jnp.asarray(t)
    n = schedule.estimate.shape[0]
    k = jnp.clip(jnp.round(seen_at / dt).astype(jnp.int32), 0, n - 1)
    angle, rate = schedule.estimate[k, :, 0], schedule.estimate[k, :, 1]
    if schedule.future == "still":
        shape = t.shape + (3,)
        zero = jnp.zeros(shape, angle.dtype)
        return TrunkState(
            jnp.broadcast_to(angle, shape), zero, zero, jnp.broadcast_to(schedule.pivot, shape)
        )
    tau = t - (seen_at - schedule.estimate_lag)
    angle, rate, acc = extrapolate(angle, rate, tau[..., None], schedule.rate_time)
    return TrunkState(angle, rate, acc, jnp.broadcast_to(schedule.pivot, angle.shape))


def hedged_futures(schedule: TrunkSchedule, expected: TrunkState, lead: Array) -> TrunkState:
    """The expected trunk and its hedges: values (1 + H, ..., 3), the expected one first.

    With ``hedge`` > 0, hedge i adds to the expected motion the filter's model's mean motion
    (:func:`extrapolate`) from rest at a rate of +-``hedge`` x ``rate_std`` on one axis,
    started when the estimate was (``lead`` (...,) s before each time: the window's row
    times minus the estimate's): the wearer who starts to flex, bend sideways or turn now,
    either way (six futures). Then, for each of ``postures`` (angles X, duration d), the
    wearer who moves from the expected motion to X in a minimum-jerk move started then:

        angle = e + (X - e) s(lead / d)

    (e the expected angle at each time, s the minimum-jerk profile; the rates and
    accelerations its derivatives in time).

    Args:
        schedule: the trunk's :class:`TrunkSchedule` (``hedges`` > 0).
        expected: the :class:`TrunkState` the planner expects (values (..., 3)).
        lead: (...) time since the estimate of each of ``expected``'s instants (s).
    """
    e = (expected.angle, expected.rate, expected.acceleration)
    if schedule.hedge > 0:  # the expected trunk (a zero offset) and the six
        step = schedule.hedge * schedule.rate_std
        eye = jnp.eye(3, dtype=expected.angle.dtype)
        rates = jnp.concatenate([jnp.zeros((1, 3), eye.dtype), step * eye, -step * eye])
        rates = rates.reshape((7,) + (1,) * jnp.ndim(lead) + (3,))
        zero = jnp.zeros_like(rates)
        moved = extrapolate(zero, rates, jnp.asarray(lead)[..., None], schedule.rate_time)
        futures = [tuple(x + y for x, y in zip(e, moved, strict=True))]
    else:
        futures = [tuple(x[None] for x in e)]
    if schedule.postures.shape[0]:
        postures = schedule.postures.astype(expected.angle.dtype)
        shape = (postures.shape[0],) + (1,) * jnp.ndim(lead)
        target = postures[:, :3].reshape(shape + (3,))
        d = postures[:, 3].reshape(shape + (1,))
        s, ds, d2s = _minimum_jerk(jnp.asarray(lead)[..., None] / d)
        angle, rate, acc = (x[None] for x in e)
        gap = target - angle
        futures.append(
            (
                angle + gap * s,
                rate * (1.0 - s) + gap * ds / d,
                acc * (1.0 - s) - 2.0 * rate * ds / d + gap * d2s / d**2,
            )
        )
    angle, rate, acc = (jnp.concatenate(x) for x in zip(*futures, strict=True))
    return TrunkState(angle, rate, acc, jnp.broadcast_to(expected.pivot, angle.shape))


def extrapolate(angle: Array, rate: Array, tau: Array, rate_time: Array):
    """The filter's mean prediction tau (s) ahead of (angle, rate): (angle, rate, acc).

    The model of :mod:`srl_jax.physics.sensing`: each rate decays to 0 with correlation
    time T (an Ornstein-Uhlenbeck rate), so

        angle(tau) = angle + rate T (1 - exp(-tau / T)),   rate(tau) = rate exp(-tau / T).

    A wearer's bend does not go on forever at its current rate; T bounds how far it is
    carried.
    """
    tau = jnp.maximum(tau, 0.0)
    decay = jnp.exp(-tau / rate_time)
    return (
        angle + rate * rate_time * (1.0 - decay),
        rate * decay,
        -rate / rate_time * decay,
    )

r"""The wearer's own body and balance, with the robot on it (issue 28).

The wearer is point masses at the segments' centres of mass (a de Leva 1996 table scaled
to the body, built by :mod:`srl_jax.setup.balance`): the part above the pivot (head, upper
and middle trunk, arms) turns with the trunk, the part below (pelvis, legs, feet) stays.
Positions are in the world, whose axes are H's when the trunk is upright and whose origin
is T10 then. A point of H at r is at c + R (r - c) in the world (c the pivot, R the trunk's
rotation; :mod:`srl_jax.physics.trunk`) and moves at R (v + w x (r - c)).

Per instant (:func:`balance_series`):

* ``com``: the whole body's centre of mass (wearer, limbs, payloads), and its velocity;
* ``com_support``: its horizontal distance from the centre of the base of support;
* ``margin``: the margin of stability (Hof, Gazendam and Sinke 2005): the extrapolated
  centre of mass X = x + v / w0, w0 = sqrt(|g| / l) with l the centre of mass's height
  above the floor, against the foot polygon (a rectangle of the feet's length by the
  stance width, centred on the support's centre); positive inside (the distance to the
  nearest edge), negative outside (the distance to the polygon);
* ``lumbar_total``: the moment at the pivot (L5/S1) of everything above it, in H: the
  wearer's upper body, sum (r - c) x m g_eff(r, 0), plus the robot's wrench at T10 moved
  there, M - c x F. A robot leaning back can lower it while its wearer bends forward.

External contact forces on the limbs reach ``lumbar_total`` through the robot's wrench;
the centre of mass and the margin count only masses.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.physics.backend import backend_of, system_wrench
from srl_jax.physics.kinematics import com_position, com_velocity, safe_norm, swing_frame
from srl_jax.physics.mjx_backend import _import_mjx
from srl_jax.physics.trunk import TrunkState, angular_motion, frame_gravity, rotation

__all__ = [
    "BalanceSeries",
    "BodyModel",
    "balance_series",
    "com_motion",
    "support_figures",
    "to_world",
]


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=[
        "upper_point",
        "upper_mass",
        "lower_point",
        "lower_mass",
        "support_center",
        "support_half",
        "floor",
        "pivot",
        "margin_threshold",
    ],
    meta_fields=[],
)
@dataclasses.dataclass(frozen=True)
class BodyModel:
    """The wearer's segments and base of support (SI units; traced).

    Attributes:
        upper_point: (U, 3) the upper body's segment centres of mass in H (m, about T10).
        upper_mass: (U,) their masses (kg).
        lower_point: (B, 3) the lower body's, in the world (m).
        lower_mass: (B,) their masses (kg).
        support_center: (2,) the base of support's centre (x, y) in the world (m).
        support_half: (2,) the foot polygon's half length (x) and half width (y) (m).
        floor: () the floor's height in the world (m; -T10's height).
        pivot: (3,) L5/S1 (or the trunk's pivot) in H (m): where ``lumbar_total`` is taken.
        margin_threshold: () a margin of stability below this counts as time near the
            edge (m).
    """

    upper_point: Array
    upper_mass: Array
    lower_point: Array
    lower_mass: Array
    support_center: Array
    support_half: Array
    floor: Array
    pivot: Array
    margin_threshold: Array


class BalanceSeries(NamedTuple):
    """What :func:`balance_series` returns, each over the instants (...,).

    Attributes:
        com: (..., 3) the whole body's centre of mass in the world (m).
        com_velocity: (..., 3) its velocity (m/s).
        com_support: (...) its horizontal distance from the support's centre (m).
        margin: (...) the margin of stability (m).
        lumbar_total: (..., 3) the moment at the pivot of everything above it, in H (N m).
    """

    com: Array
    com_velocity: Array
    com_support: Array
    margin: Array
    lumbar_total: Array


def to_world(trunk: TrunkState | None, r: Array, v: Array) -> tuple[Array, Array]:
    """Points r (..., P, 3) of H moving at v relative to H: their world position, velocity."""
    if trunk is None:
        return r, v
    rot = rotation(trunk.angle)[..., None, :, :]
    w, _ = angular_motion(trunk)
    c = trunk.pivot[..., None, :]
    rho = r - c
    x = c + jnp.einsum("...ij,...j->...i", rot, rho)
    u = jnp.einsum("...ij,...j->...i", rot, v + jnp.cross(w[..., None, :], rho))
    return x, u


def _payload_points(system, load, theta, omega) -> tuple[Array, Array]:
    """The payloads' points (..., L, 3) in H and their velocities (closed form)."""
    idx = jnp.asarray(load.limb)
    d, e = swing_frame(system)
    d, e, p = d[idx], e[idx], system.pivot[idx]
    th, om = theta[..., idx], omega[..., idx]
    c, s = jnp.cos(th)[..., None], jnp.sin(th)[..., None]
    dist = load.distance[..., None]
    r = p + dist * (c * d + s * e)
    v = dist * om[..., None] * (-s * d + c * e)
    return r, v


def _robot_points(system, theta, omega, load):
    """(points (..., P, 3), velocities, masses (..., P)) of the robot in the world."""
    trunk = None if load is None else load.trunk
    if backend_of(system).closed_form:
        r, v = com_position(system, theta), com_velocity(system, theta, omega)
        m = jnp.broadcast_to(system.mass, r.shape[:-1])
        if load is not None and load.n_loads:
            rp, vp = _payload_points(system, load, theta, omega)
            r, v = jnp.concatenate([r, rp], -2), jnp.concatenate([v, vp], -2)
            m = jnp.concatenate([m, jnp.broadcast_to(load.mass, rp.shape[:-1])], -1)
        return (*to_world(trunk, r, v), m)
    return _mjx_points(system, theta, omega, load)


def _mjx_points(msys, theta, omega, load):
    """The model's bodies' centres of mass (and the payloads' sites) in the world."""
    mjx = _import_mjx()
    model, k = msys.model, msys.trunk_dofs
    trunk = None if load is None else load.trunk
    shape = jnp.broadcast_shapes(theta.shape[:-1], omega.shape[:-1])
    n = theta.shape[-1]
    parts_q = [jnp.broadcast_to(theta, shape + (n,))]
    parts_v = [jnp.broadcast_to(omega, shape + (n,))]
    if k:
        still = jnp.zeros(shape + (k,), theta.dtype)
        parts_q.insert(0, still if trunk is None else jnp.broadcast_to(trunk.angle, shape + (k,)))
        parts_v.insert(0, still if trunk is None else jnp.broadcast_to(trunk.rate, shape + (k,)))
    q, v = jnp.concatenate(parts_q, -1), jnp.concatenate(parts_v, -1)
    sites = jnp.asarray([] if load is None else list(load.site), int)

    def positions(qpos):
        data = mjx.kinematics(model, mjx.make_data(model).replace(qpos=qpos))
        return jnp.concatenate([data.xipos, data.site_xpos[sites]], 0)

    def one(qpos, qvel):
        return jax.jvp(positions, (qpos,), (qvel,))

    x, u = jax.vmap(one)(q.reshape(-1, q.shape[-1]), v.reshape(-1, v.shape[-1]))
    x = x.reshape(shape + x.shape[-2:]).astype(theta.dtype)
    u = u.reshape(shape + u.shape[-2:]).astype(theta.dtype)
    mass = jnp.broadcast_to(jnp.asarray(model.body_mass, theta.dtype), shape + (model.nbody,))
    if sites.size:
        mass = jnp.concatenate([mass, jnp.broadcast_to(load.mass, shape + sites.shape)], -1)
    return x, u, mass


def com_motion(system, body: BodyModel, theta: Array, omega: Array, load=None):
    """The whole body's centre of mass (..., 3) in the world and its velocity (..., 3).

    The wearer's segments, the limbs and the payloads, at full states (..., n) with their
    loads and trunk (``load``).
    """
    trunk = None if load is None else load.trunk
    upper = jnp.broadcast_to(body.upper_point, theta.shape[:-1] + body.upper_point.shape)
    xu, vu = to_world(trunk, upper, jnp.zeros_like(upper))
    xr, vr, mr = _robot_points(system, theta, omega, load)
    lower = jnp.broadcast_to(body.lower_point, theta.shape[:-1] + body.lower_point.shape)
    points = jnp.concatenate([xu, lower, xr], -2)
    velocity = jnp.concatenate([vu, jnp.zeros_like(lower), vr], -2)
    masses = jnp.concatenate(
        [
            jnp.broadcast_to(body.upper_mass, xu.shape[:-1]),
            jnp.broadcast_to(body.lower_mass, lower.shape[:-1]),
            mr,
        ],
        -1,
    )
    total = jnp.sum(masses, -1, keepdims=True)
    com = jnp.sum(masses[..., None] * points, -2) / total
    vcom = jnp.sum(masses[..., None] * velocity, -2) / total
    return com, vcom


def support_figures(body: BodyModel, gravity: Array, com: Array, vcom: Array):
    """(com_support, margin) (...) of centres of mass (..., 3) moving at vcom (..., 3).

    ``gravity``: g in the world (3,), whose norm sets the inverted pendulum's w0.
    """
    offset = com[..., :2] - body.support_center
    com_support = safe_norm(offset)
    w0 = jnp.sqrt(jnp.linalg.norm(gravity) / (com[..., 2] - body.floor))
    extrapolated = offset + vcom[..., :2] / w0[..., None]
    inside = body.support_half - jnp.abs(extrapolated)
    margin = jnp.where(
        jnp.all(inside > 0, -1),
        jnp.min(inside, -1),
        -safe_norm(jnp.maximum(-inside, 0.0)),
    )
    return com_support, margin


def balance_series(system, body: BodyModel, theta: Array, omega: Array, alpha: Array, load=None):
    """The :class:`BalanceSeries` at full states (..., n) with their loads and trunk."""
    trunk = None if load is None else load.trunk
    g = backend_of(system).gravity(system).astype(theta.dtype)
    com, vcom = com_motion(system, body, theta, omega, load)
    com_support, margin = support_figures(body, g, com, vcom)
    # The moment at the pivot of what is above it, in H.
    upper = jnp.broadcast_to(body.upper_point, theta.shape[:-1] + body.upper_point.shape)
    c = body.pivot
    geff = g if trunk is None else frame_gravity(trunk, g, upper, jnp.zeros_like(upper))
    own = jnp.sum(jnp.cross(upper - c[..., None, :], body.upper_mass[:, None] * geff), -2)
    wrench = system_wrench(system, theta, omega, alpha, load)
    robot = wrench[..., :3] - jnp.cross(c, wrench[..., 3:])
    return BalanceSeries(com, vcom, com_support, margin, own + robot)

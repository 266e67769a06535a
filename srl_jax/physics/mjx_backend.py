"""The MJX backend: the moment about T10 read off MuJoCo XLA's own sensors.

A :class:`MjxSystem` wraps an ``mjx.Model`` of the system: the trunk as the world, a
massless harness at T10 whose site carries ``force`` and ``torque`` sensors, and the limbs'
joints (hinges) below it, given by :func:`srl_jax.to_mjcf` for a config's system or by a
user's MJCF for richer limbs (several joints, real inertias). For joint positions, rates and
accelerations (qpos, qvel, qacc), inverse dynamics (``mjx.inverse``) fills the sensors and

    M = -torque sensor        F = -force sensor

(the sensors report what the trunk exerts on the harness; SPEC section 3). Everything is
jit- and vmap-able; leading batch dimensions are vmapped.

A moving trunk (issue 28) is a body ``trunk`` on three driven hinges, the model's first
coordinates (:data:`~srl_jax.physics.mjcf.TRUNK_JOINTS`, ``to_mjcf(..., trunk_pivot=)``):
its angles, rates and accelerations come from ``load.trunk`` and go into the same inverse
dynamics call; the sensors on the harness then read in the turning frame H.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import warnings

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from srl_jax.physics.mjcf import TRUNK_JOINTS, joint_names, to_mjcf

__all__ = [
    "MjxSystem",
    "mjx_system_from_model",
    "mjx_force",
    "mjx_moment",
    "mjx_outputs",
    "mjx_system",
    "mjx_system_from_xml",
    "mjx_wrench",
]


def _import_mjx():
    # mujoco.mjx prints a line for each optional backend it cannot import (warp); those
    # lines are not ours to show, so its first import runs with stdout captured.
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from mujoco import mjx
    return mjx


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["model"],
    meta_fields=[
        "torque_adr",
        "force_adr",
        "n_limbs",
        "joint_names",
        "joint_range",
        "torque_limit",
        "trunk_dofs",
    ],
)
@dataclasses.dataclass(frozen=True)
class MjxSystem:
    """An MJX model of the system and where its T10 sensors are.

    Attributes:
        model: the ``mjx.Model``.
        torque_adr: sensordata addresses of the T10 torque sensors (one per mount site;
            their moments, all about T10 in H's axes, add up).
        force_adr: sensordata addresses of the T10 force sensors.
        n_limbs: number of joints (hinges or slides; one coordinate each).
        joint_names: the joints, in qpos order.
        joint_range: each joint's (low, high) range (rad or m), -inf/inf where unlimited.
        torque_limit: each joint's actuator force limit (N m or N), inf where none.
        trunk_dofs: 3 where the model's first coordinates are a moving trunk's hinges
            (not counted in ``n_limbs``, ``joint_names``, ranges or limits), else 0.
    """

    model: object
    torque_adr: tuple[int, ...]
    force_adr: tuple[int, ...]
    n_limbs: int
    joint_names: tuple[str, ...]
    joint_range: tuple[tuple[float, float], ...] = ()
    torque_limit: tuple[float, ...] = ()
    trunk_dofs: int = 0

    @property
    def limited(self) -> bool:
        """Whether any joint has a range or an actuator force limit."""
        return bool(np.isfinite(self.joint_range).any() or np.isfinite(self.torque_limit).any())


def _joint_limits(model) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) ranges and (n,) actuator force limits of a compiled model's joints.

    The force limit is the joint's ``actuatorfrcrange`` (URDF's ``effort``), else what
    its actuators can give (``forcerange``, or ``ctrlrange`` times the gear).
    """
    n = model.njnt
    ranges = np.where(model.jnt_limited[:, None] > 0, model.jnt_range, [-np.inf, np.inf])
    limit = np.full(n, np.inf)
    for j in range(n):
        if model.jnt_actfrclimited[j]:
            limit[j] = np.max(np.abs(model.jnt_actfrcrange[j]))
    for a in range(model.nu):
        j, gear = model.actuator_trnid[a, 0], abs(model.actuator_gear[a, 0])
        if model.actuator_trntype[a] != 0 or j < 0 or np.isfinite(limit[j]):
            continue  # only joint transmissions; a joint's own limit wins
        if model.actuator_forcelimited[a]:
            limit[j] = np.max(np.abs(model.actuator_forcerange[a]))
        elif model.actuator_ctrllimited[a]:
            limit[j] = gear * np.max(np.abs(model.actuator_ctrlrange[a]))
    return ranges, limit


def mjx_system_from_model(model, sensors) -> MjxSystem:
    """An :class:`MjxSystem` of a compiled ``mujoco.MjModel``.

    ``sensors``: the (force, torque) sensor names of each T10 site.

    Raises:
        ValueError: a missing sensor, or a joint with more than one coordinate.
    """
    import mujoco

    mjx = _import_mjx()
    adr = {}
    for pair in sensors:
        for sensor in pair[::-1]:  # torque first
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, sensor)
            if sid < 0:
                raise ValueError(
                    f"MJCF: sensor {sensor!r} is missing; allowed: a model with "
                    "'t10_torque' and 't10_force' sensors on the T10 site"
                )
            adr[sensor] = int(model.sensor_adr[sid])
    joints = tuple(joint_names(model))
    ranges, limit = _joint_limits(model)
    k = len(TRUNK_JOINTS) if joints[: len(TRUNK_JOINTS)] == TRUNK_JOINTS else 0
    return MjxSystem(
        model=mjx.put_model(model),
        torque_adr=tuple(adr[t] for _, t in sensors),
        force_adr=tuple(adr[f] for f, _ in sensors),
        n_limbs=int(model.nq) - k,
        joint_names=joints[k:],
        joint_range=tuple(tuple(map(float, r)) for r in ranges[k:]),
        torque_limit=tuple(map(float, limit[k:])),
        trunk_dofs=k,
    )


def mjx_system_from_xml(xml: str) -> MjxSystem:
    """An :class:`MjxSystem` from MJCF text with ``t10_torque`` and ``t10_force`` sensors.

    Raises:
        ValueError: a missing sensor, or a joint that is not a hinge or slide.
    """
    import mujoco

    return mjx_system_from_model(mujoco.MjModel.from_xml_string(xml), [("t10_force", "t10_torque")])


def mjx_system(
    system, load_sites: tuple[tuple[int, float], ...] = (), trunk_pivot=None
) -> MjxSystem:
    """The :class:`MjxSystem` of an analytic :class:`~srl_jax.System` (via its MJCF).

    ``load_sites``: (limb, distance) of each load's site ``load{j}``; ``trunk_pivot``: the
    point of H a moving trunk turns about, or None (:func:`~srl_jax.physics.mjcf.to_mjcf`).
    """
    return mjx_system_from_xml(to_mjcf(system, load_sites=load_sites, trunk_pivot=trunk_pivot))


def _load_forces(msys: MjxSystem, load, q, v, a):
    """Each load's force on its limb (L, 3) in H, and the xfrc_applied (nbody, 6) of them.

    A payload adds m (g - a_site), a_site the site's acceleration (the second derivative
    of its position along q + v t + a t^2 / 2, by forward-mode differentiation of the
    kinematics); a force in the limb's frame turns with the site.
    """
    mjx = _import_mjx()
    model, sites, bodies = msys.model, jnp.asarray(load.site), jnp.asarray(load.body)

    def kinematics(qpos):
        return mjx.kinematics(model, mjx.make_data(model).replace(qpos=qpos))

    def position(qpos):
        return kinematics(qpos).site_xpos[sites]

    def velocity(t):
        return jax.jvp(position, (q + v * t + 0.5 * a * t**2,), (v + a * t,))[1]

    zero = jnp.zeros((), q.dtype)
    acc = jax.jvp(velocity, (zero,), (jnp.ones_like(zero),))[1]
    d = kinematics(q)
    xpos, xmat = d.site_xpos[sites], d.site_xmat[sites]
    in_limb = jnp.asarray([frame == "limb" for frame in load.frame])[:, None]
    force = jnp.where(in_limb, jnp.einsum("lij,lj->li", xmat, load.force), load.force)
    total = load.mass[:, None] * (model.opt.gravity - acc) + force
    torque = jnp.cross(xpos - d.xipos[bodies], total)
    xfrc = jnp.zeros((model.nbody, 6), total.dtype)
    xfrc = xfrc.at[bodies].add(jnp.concatenate([total, torque], -1))
    return total, xfrc, position


def _inverse(
    msys: MjxSystem, theta: Array, omega: Array, alpha: Array, forces: bool, load=None
) -> Array:
    """Sensordata (..., S), and with ``forces`` also the joints' forces (..., S + n).

    With ``load`` (:class:`~srl_jax.core.types.PointLoads`) the loads act on the model as
    applied forces (``xfrc_applied``), which the sensors include; the joints' forces are
    then what the actuators give, qfrc_inverse less the loads' generalized forces J^T f.
    """
    mjx = _import_mjx()
    loaded = load is not None and load.n_loads > 0
    moving = load is not None and load.trunk is not None
    k = msys.trunk_dofs
    if moving and not k:
        raise ValueError(
            "load.trunk: a moving trunk is not allowed on this model; allowed: a model with "
            "the trunk's hinges (srl_jax.physics.mjcf.to_mjcf's trunk_pivot)"
        )

    def one(q, v, a, mass=None, force=None, tq=None, tv=None, ta=None):
        if k:  # the trunk's hinges first: still unless the trunk moves
            zero = jnp.zeros(q.shape[:-1] + (k,), q.dtype)
            q, v, a = (
                jnp.concatenate([zero if x is None else x.astype(q.dtype), y], -1)
                for x, y in ((tq, q), (tv, v), (ta, a))
            )
        data = mjx.make_data(msys.model).replace(qpos=q, qvel=v, qacc=a)
        if loaded:
            values = dataclasses.replace(load, mass=mass, force=force)
            total, xfrc, position = _load_forces(msys, values, q, v, a)
            data = data.replace(xfrc_applied=xfrc)
        data = mjx.inverse(msys.model, data)
        if not forces:
            return data.sensordata
        qfrc = data.qfrc_inverse
        if loaded:
            qfrc = qfrc - jax.vjp(position, q)[1](total)[0]
        return jnp.concatenate([data.sensordata, qfrc[k:]])

    states = [theta, omega, alpha]
    ranks = [1, 1, 1]
    if loaded:
        states += [load.mass, load.force]
        ranks += [1, 2]
    if moving:
        trunk = load.trunk
        states += [trunk.angle, trunk.rate, trunk.acceleration]
        ranks += [1, 1, 1]
    batch = jnp.broadcast_shapes(
        *(x.shape[: x.ndim - r] for x, r in zip(states, ranks, strict=True))
    )
    flat = [
        jnp.broadcast_to(x, batch + x.shape[x.ndim - r :]).reshape((-1,) + x.shape[x.ndim - r :])
        for x, r in zip(states, ranks, strict=True)
    ]
    args = flat[:3] + (flat[3:5] if loaded else [None, None]) + (flat[-3:] if moving else [])
    out = jax.vmap(one)(*args)
    # The model's dtype follows jax_enable_x64; the result takes the inputs' dtype.
    return out.reshape(batch + out.shape[-1:]).astype(jnp.result_type(theta, omega, alpha))


def _sensors(msys: MjxSystem, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    return _inverse(msys, theta, omega, alpha, forces=False, load=load)


def mjx_outputs(msys: MjxSystem, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """(M, F, tau) (..., 6 + n) from one inverse-dynamics call.

    M about T10 (N m), F (N), then every joint's inverse-dynamics force ``qfrc_inverse``
    (N m or N): what its actuator must give for that motion. ``load``: the
    :class:`~srl_jax.core.types.PointLoads` at the model's sites, or None.
    """
    out = _inverse(msys, theta, omega, alpha, forces=True, load=load)
    s, forces = out[..., : -msys.n_limbs], out[..., -msys.n_limbs :]
    return jnp.concatenate([_read(s, msys.torque_adr), _read(s, msys.force_adr), forces], -1)


def _read(sensordata: Array, addresses: tuple[int, ...]) -> Array:
    """Minus the sum of 3-vector sensors (what the wearer receives, over every site)."""
    return -sum(sensordata[..., a : a + 3] for a in addresses)


def mjx_moment(msys: MjxSystem, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """M (..., 3) about T10 from MJX's torque sensor (N m); inputs (..., n_limbs)."""
    return _read(_sensors(msys, theta, omega, alpha, load), msys.torque_adr)


def mjx_force(msys: MjxSystem, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """F (..., 3) at T10 from MJX's force sensor (N)."""
    return _read(_sensors(msys, theta, omega, alpha, load), msys.force_adr)


def mjx_wrench(msys: MjxSystem, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """(M, F) (..., 6) from one inverse-dynamics call: M about T10 (N m), then F (N)."""
    s = _sensors(msys, theta, omega, alpha, load)
    return jnp.concatenate([_read(s, msys.torque_adr), _read(s, msys.force_adr)], -1)


def device_mass(msys: MjxSystem) -> Array:
    """The model's total mass (kg): everything the harness carries."""
    return jnp.sum(msys.model.body_mass)

"""The MJX backend: the moment about T10 read off MuJoCo XLA's own sensors.

A :class:`MjxSystem` wraps an ``mjx.Model`` of the system: the trunk as the world, a
massless harness at T10 whose site carries ``force`` and ``torque`` sensors, and the limbs'
joints (hinges) below it, given by :func:`srl_jax.to_mjcf` for a config's system or by a
user's MJCF for richer limbs (several joints, real inertias). For joint positions, rates and
accelerations (qpos, qvel, qacc), inverse dynamics (``mjx.inverse``) fills the sensors and

    M = -torque sensor        F = -force sensor

(the sensors report what the trunk exerts on the harness; SPEC section 3). Everything is
jit- and vmap-able; leading batch dimensions are vmapped.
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

from srl_jax.physics.mjcf import joint_names, to_mjcf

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
    """

    model: object
    torque_adr: tuple[int, ...]
    force_adr: tuple[int, ...]
    n_limbs: int
    joint_names: tuple[str, ...]
    joint_range: tuple[tuple[float, float], ...] = ()
    torque_limit: tuple[float, ...] = ()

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
    return MjxSystem(
        model=mjx.put_model(model),
        torque_adr=tuple(adr[t] for _, t in sensors),
        force_adr=tuple(adr[f] for f, _ in sensors),
        n_limbs=int(model.nq),
        joint_names=joints,
        joint_range=tuple(tuple(map(float, r)) for r in ranges),
        torque_limit=tuple(map(float, limit)),
    )


def mjx_system_from_xml(xml: str) -> MjxSystem:
    """An :class:`MjxSystem` from MJCF text with ``t10_torque`` and ``t10_force`` sensors.

    Raises:
        ValueError: a missing sensor, or a joint that is not a hinge or slide.
    """
    import mujoco

    return mjx_system_from_model(mujoco.MjModel.from_xml_string(xml), [("t10_force", "t10_torque")])


def mjx_system(system) -> MjxSystem:
    """The :class:`MjxSystem` of an analytic :class:`~srl_jax.System` (via its MJCF)."""
    return mjx_system_from_xml(to_mjcf(system))


def _inverse(msys: MjxSystem, theta: Array, omega: Array, alpha: Array, forces: bool) -> Array:
    """Sensordata (..., S), and with ``forces`` also qfrc_inverse (..., S + n)."""
    mjx = _import_mjx()

    def one(q, v, a):
        data = mjx.inverse(msys.model, mjx.make_data(msys.model).replace(qpos=q, qvel=v, qacc=a))
        if forces:
            return jnp.concatenate([data.sensordata, data.qfrc_inverse])
        return data.sensordata

    batch = jnp.broadcast_shapes(theta.shape, omega.shape, alpha.shape)[:-1]
    flat = [
        jnp.broadcast_to(x, batch + x.shape[-1:]).reshape(-1, x.shape[-1])
        for x in (theta, omega, alpha)
    ]
    out = jax.vmap(one)(*flat)
    # The model's dtype follows jax_enable_x64; the result takes the inputs' dtype.
    return out.reshape(batch + out.shape[-1:]).astype(jnp.result_type(theta, omega, alpha))


def _sensors(msys: MjxSystem, theta: Array, omega: Array, alpha: Array) -> Array:
    return _inverse(msys, theta, omega, alpha, forces=False)


def mjx_outputs(msys: MjxSystem, theta: Array, omega: Array, alpha: Array) -> Array:
    """(M, F, tau) (..., 6 + n) from one inverse-dynamics call.

    M about T10 (N m), F (N), then every joint's inverse-dynamics force ``qfrc_inverse``
    (N m or N): what its actuator must give for that motion.
    """
    out = _inverse(msys, theta, omega, alpha, forces=True)
    s, forces = out[..., : -msys.n_limbs], out[..., -msys.n_limbs :]
    return jnp.concatenate([_read(s, msys.torque_adr), _read(s, msys.force_adr), forces], -1)


def _read(sensordata: Array, addresses: tuple[int, ...]) -> Array:
    """Minus the sum of 3-vector sensors (what the wearer receives, over every site)."""
    return -sum(sensordata[..., a : a + 3] for a in addresses)


def mjx_moment(msys: MjxSystem, theta: Array, omega: Array, alpha: Array) -> Array:
    """M (..., 3) about T10 from MJX's torque sensor (N m); inputs (..., n_limbs)."""
    return _read(_sensors(msys, theta, omega, alpha), msys.torque_adr)


def mjx_force(msys: MjxSystem, theta: Array, omega: Array, alpha: Array) -> Array:
    """F (..., 3) at T10 from MJX's force sensor (N)."""
    return _read(_sensors(msys, theta, omega, alpha), msys.force_adr)


def mjx_wrench(msys: MjxSystem, theta: Array, omega: Array, alpha: Array) -> Array:
    """(M, F) (..., 6) from one inverse-dynamics call: M about T10 (N m), then F (N)."""
    s = _sensors(msys, theta, omega, alpha)
    return jnp.concatenate([_read(s, msys.torque_adr), _read(s, msys.force_adr)], -1)


def device_mass(msys: MjxSystem) -> Array:
    """The model's total mass (kg): everything the harness carries."""
    return jnp.sum(msys.model.body_mass)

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

__all__ = ["MjxSystem", "mjx_force", "mjx_moment", "mjx_system", "mjx_system_from_xml"]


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
    meta_fields=["torque_adr", "force_adr", "n_limbs", "joint_names"],
)
@dataclasses.dataclass(frozen=True)
class MjxSystem:
    """An MJX model of the system and where its T10 sensors are.

    Attributes:
        model: the ``mjx.Model``.
        torque_adr: sensordata address of the T10 torque sensor.
        force_adr: sensordata address of the T10 force sensor.
        n_limbs: number of joints (hinges; one angle each).
        joint_names: the joints, in qpos order.
    """

    model: object
    torque_adr: int
    force_adr: int
    n_limbs: int
    joint_names: tuple[str, ...]


def mjx_system_from_xml(xml: str) -> MjxSystem:
    """An :class:`MjxSystem` from MJCF text with ``t10_torque`` and ``t10_force`` sensors.

    Raises:
        ValueError: a missing sensor, or a joint that is not a hinge.
    """
    import mujoco

    mjx = _import_mjx()
    model = mujoco.MjModel.from_xml_string(xml)
    names = {}
    for sensor in ("t10_torque", "t10_force"):
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, sensor)
        if sid < 0:
            raise ValueError(
                f"MJCF: sensor {sensor!r} is missing; allowed: a model with "
                "'t10_torque' and 't10_force' sensors on the T10 site"
            )
        names[sensor] = int(model.sensor_adr[sid])
    if not np.all(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE):
        raise ValueError("MJCF: joint types other than hinge are not allowed (one angle each)")
    joints = tuple(model.joint(i).name for i in range(model.njnt))
    return MjxSystem(
        model=mjx.put_model(model),
        torque_adr=names["t10_torque"],
        force_adr=names["t10_force"],
        n_limbs=int(model.nq),
        joint_names=joints,
    )


def mjx_system(system) -> MjxSystem:
    """The :class:`MjxSystem` of an analytic :class:`~srl_jax.System` (via its MJCF)."""
    from srl_jax.mjcf import to_mjcf

    return mjx_system_from_xml(to_mjcf(system))


def _sensors(msys: MjxSystem, theta: Array, omega: Array, alpha: Array) -> Array:
    mjx = _import_mjx()

    def one(q, v, a):
        data = mjx.make_data(msys.model).replace(qpos=q, qvel=v, qacc=a)
        return mjx.inverse(msys.model, data).sensordata

    batch = jnp.broadcast_shapes(theta.shape, omega.shape, alpha.shape)[:-1]
    flat = [
        jnp.broadcast_to(x, batch + x.shape[-1:]).reshape(-1, x.shape[-1])
        for x in (theta, omega, alpha)
    ]
    out = jax.vmap(one)(*flat)
    # The model's dtype follows jax_enable_x64; the result takes the inputs' dtype.
    return out.reshape(batch + out.shape[-1:]).astype(jnp.result_type(theta, omega, alpha))


def mjx_moment(msys: MjxSystem, theta: Array, omega: Array, alpha: Array) -> Array:
    """M (..., 3) about T10 from MJX's torque sensor (N m); inputs (..., n_limbs)."""
    s = _sensors(msys, theta, omega, alpha)
    return -s[..., msys.torque_adr : msys.torque_adr + 3]


def mjx_force(msys: MjxSystem, theta: Array, omega: Array, alpha: Array) -> Array:
    """F (..., 3) at T10 from MJX's force sensor (N)."""
    s = _sensors(msys, theta, omega, alpha)
    return -s[..., msys.force_adr : msys.force_adr + 3]

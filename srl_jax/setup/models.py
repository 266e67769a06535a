"""A robot model as it is published (MJCF or URDF), made ready for the MJX backend.

The user's file is left untouched. :func:`device_spec` reads it with ``mujoco.MjSpec``
(URDF is compiled by MuJoCo, with its static links kept) and adds, in memory:

* a site at T10 on the body the limbs are mounted on (``model.mount_body``: the wearer's
  trunk or the backpack frame, welded to the world), oriented as H (the model's world axes:
  x anterior, y left, z up), with ``force`` and ``torque`` sensors. MuJoCo's sensors report
  the wrench the parent (the world: the wearer) exerts on that body and everything it
  carries, so M = -torque and F = -force (SPEC section 3). Without a mount body the world
  is the trunk and every body hanging from it gets such a site; their wrenches add.

:func:`joint_roles` gives each joint its role from name patterns (``fnmatch``):
the disturbing joint is ``disturbance.limb``; then ``compensating`` patterns; then
``fixed`` patterns; a joint no pattern names is an error, so ``fixed: ["*"]`` fixes the
rest. :func:`inertia_warnings` names the bodies whose mass or inertia looks like a
placeholder.
"""

from __future__ import annotations

import contextlib
import fnmatch
import functools
import math
import warnings
from pathlib import Path

import numpy as np

from srl_jax.core.checks import ModelError
from srl_jax.physics.loads import loads_at, with_trunk
from srl_jax.physics.mjcf import POINT_MASS_INERTIA, TRUNK_JOINTS, joint_names
from srl_jax.physics.mjx_backend import mjx_outputs
from srl_jax.physics.trunk import trunk_motion

__all__ = [
    "PLACEHOLDER_GYRATION_M",
    "ModelError",
    "compiled_model",
    "device_model",
    "device_spec",
    "inertia_warnings",
    "joint_forces",
    "joint_names",
    "joint_roles",
    "load_spec",
    "model_path",
    "resolve_joints",
    "torque_report",
    "with_moving_trunk",
]

PLACEHOLDER_GYRATION_M = 1.0
"""A body whose radius of gyration sqrt(I_max / m) exceeds this (m) gets a warning: a
1 kg m^2 inertia on a 0.4 kg link (1.6 m) is a placeholder, not a limb."""


def load_spec(path: str | Path):
    """The ``mujoco.MjSpec`` of an MJCF or URDF file (URDF: static links kept).

    Raises:
        ModelError: the file cannot be read or parsed.
    """
    import mujoco

    path = Path(path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except (OSError, ValueError) as error:
        raise ModelError(f"{path} cannot be read as MJCF or URDF: {error}") from None
    if path.suffix.lower() == ".urdf":
        # URDF's links fixed to their parent would be fused away; the mount body must stay.
        spec.compiler.fusestatic = False
    return spec


def _compile(spec):
    try:
        with _empty_prefix_allowed():
            return spec.compile()
    except ValueError as error:
        raise ModelError(f"MuJoCo cannot compile it: {error}") from None


def joint_roles(
    names: list[str], disturbing: str, compensating: tuple[str, ...], fixed: tuple[str, ...]
) -> list[tuple[str, str]]:
    """(name, role) of every joint, in order: ``compensating`` or ``fixed``.

    The disturbing joint is given the role ``compensating`` here (the layer never changes
    it; :class:`srl_jax.setup.config.Config` knows it by ``disturbance.limb``).

    Raises:
        ModelError: a pattern that names no joint, or a joint that no pattern names.
    """
    for kind, patterns in (("compensating", compensating), ("fixed", fixed)):
        for p in patterns:
            if not fnmatch.filter(names, p):
                raise ModelError(
                    f"joints.{kind}: pattern {p!r} names no joint; the model's joints: "
                    f"{', '.join(names)}"
                )
    roles, orphans = [], []
    for name in names:
        if name == disturbing or any(fnmatch.fnmatchcase(name, p) for p in compensating):
            roles.append((name, "compensating"))
        elif any(fnmatch.fnmatchcase(name, p) for p in fixed):
            roles.append((name, "fixed"))
        else:
            orphans.append(name)
    if orphans:
        raise ModelError(
            f"joints: {', '.join(orphans)} match no pattern; allowed: name every joint by a "
            "pattern of joints.compensating or joints.fixed (fixed: ['*'] fixes the rest)"
        )
    return roles


def _mount_bodies(spec, mount_body: str | None):
    if mount_body is None:
        bodies = list(spec.worldbody.bodies)
        if not bodies:
            raise ModelError("the model has no bodies below the world")
    else:
        body = spec.body(mount_body)
        if body is None:
            names = [b.name for b in spec.worldbody.find_all("body")]
            raise ModelError(
                f"model.mount_body: {mount_body!r} is not a body of the model; its bodies: "
                f"{', '.join(names)}"
            )
        bodies = [body]
    for body in bodies:
        chain = body
        while chain is not None and chain.name != "world":
            if chain.joints:
                raise ModelError(
                    f"body {chain.name!r} moves on joint {chain.joints[0].name!r}; the body "
                    "the limbs are mounted on must be welded to the world (the wearer's trunk)"
                    + ("" if mount_body else ": give model.mount_body")
                )
            chain = chain.parent
    return bodies


def _top_level(body):
    """The ancestor of a body that hangs from the world (the body itself if it does)."""
    while body.parent is not None and body.parent.name != "world":
        body = body.parent
    return body


def with_moving_trunk(spec, pivot_world, moved) -> None:
    """Put the world's bodies ``moved`` (a set of their ids in the spec) on a moving trunk.

    A body ``srl_trunk`` at ``pivot_world`` (the trunk's pivot in the model's world, m)
    turns on three driven hinges, :data:`~srl_jax.physics.mjcf.TRUNK_JOINTS` (about y, x,
    z: flexion, lateral, axial), the first coordinates of qpos; the moved bodies hang from
    it where they were (their sensors, actuators and joints kept), the world's other bodies
    stay. In place. The trunk's own mass is negligible: its hinges are driven, and their
    forces are not the robot's.
    """
    import mujoco

    source = spec.copy()
    bodies = list(spec.worldbody.bodies)
    keep = [b.id in moved for b in bodies]
    for body in bodies:
        spec.delete(body)
    c = np.asarray(pivot_world, float)
    trunk = spec.worldbody.add_body(name="srl_trunk", pos=c.tolist())
    for name, axis in zip(TRUNK_JOINTS, ((0, 1, 0), (1, 0, 0), (0, 0, 1)), strict=True):
        trunk.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis))
    trunk.mass, trunk.inertia = POINT_MASS_INERTIA, [POINT_MASS_INERTIA] * 3
    trunk.explicitinertial = True
    on_trunk, still = trunk.add_frame(pos=(-c).tolist()), spec.worldbody.add_frame()
    with _empty_prefix_allowed():
        for body, move in zip(list(source.worldbody.bodies), keep, strict=True):
            (on_trunk if move else still).attach_body(body, "", "")


@contextlib.contextmanager
def _empty_prefix_allowed():
    """MuJoCo's warning on attaching with an empty prefix, silenced.

    The names are kept on purpose, and the spec is compiled, never saved. Silenced in
    Python and in MuJoCo's own log file (MUJOCO_LOG.TXT, which it would write).
    """
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: None)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Attaching a spec with an empty prefix")
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def device_spec(path: str | Path, mount_body: str | None, t10_m, trunk_pivot=None) -> tuple:
    """The model with its T10 sites and sensors added, and the sensors' names.

    Args:
        path: the MJCF or URDF file.
        mount_body: the body the limbs hang from (None: the world is the trunk).
        t10_m: T10 in the mount body's frame (in the world's, without one), m.
        trunk_pivot: the point of H (m, from T10) a moving trunk turns about: the mount
            body (or every body of the world) then hangs from it (:func:`with_moving_trunk`);
            None: the trunk is the world.

    Returns:
        The ``mujoco.MjSpec`` and the (force, torque) sensor names of each site.
    """
    import mujoco

    spec = load_spec(path)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    bodies = _mount_bodies(spec, mount_body)
    # Where each mount body sits in the world at qpos0 (welded: it never moves).
    model = _compile(spec)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    t10 = np.asarray(t10_m, float)
    if mount_body is not None:
        b = model.body(mount_body).id
        t10_world = data.xpos[b] + data.xmat[b].reshape(3, 3) @ t10
    else:
        t10_world = t10
    sensors = []
    for k, body in enumerate(bodies):
        b = model.body(body.name).id
        rot = data.xmat[b].reshape(3, 3)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.T.ravel())  # site axes = the world's (H's)
        name = f"srl_t10_{k}"
        body.add_site(name=name, pos=rot.T @ (t10_world - data.xpos[b]), quat=quat)
        force = spec.add_sensor(
            name=f"{name}_force",
            type=mujoco.mjtSensor.mjSENS_FORCE,
            objname=name,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
        )
        torque = spec.add_sensor(
            name=f"{name}_torque",
            type=mujoco.mjtSensor.mjSENS_TORQUE,
            objname=name,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
        )
        sensors.append((force.name, torque.name))
    if trunk_pivot is not None:
        moved = {_top_level(body).id for body in bodies}
        with_moving_trunk(spec, t10_world + np.asarray(trunk_pivot, float), moved)
    return spec, sensors


@functools.lru_cache(maxsize=16)
def _device_model(path: str, mtime: float, mount_body, t10_m: tuple, trunk_pivot):
    spec, sensors = device_spec(path, mount_body, t10_m, trunk_pivot)
    return _compile(spec), tuple(sensors)


def device_model(path: str | Path, mount_body: str | None, t10_m, trunk_pivot=None) -> tuple:
    """The compiled ``mujoco.MjModel`` of :func:`device_spec` and its sensors (cached)."""
    path = Path(path)
    pivot = None if trunk_pivot is None else tuple(map(float, trunk_pivot))
    return _device_model(
        str(path.resolve()), _mtime(path), mount_body, tuple(map(float, t10_m)), pivot
    )


def inertia_warnings(model) -> list[str]:
    """One line per body below the world whose mass or inertia looks wrong.

    A moving body (one with a joint, or below one) with zero mass; or a radius of gyration
    sqrt(I_max / m) above :data:`PLACEHOLDER_GYRATION_M`.
    """
    out = []
    moving = np.zeros(model.nbody, bool)
    for b in range(1, model.nbody):
        own = model.body_jntnum[b] > 0 and model.body(b).name != "srl_trunk"  # (driven)
        moving[b] = own or moving[model.body_parentid[b]]
    for b in range(1, model.nbody):
        name, mass = model.body(b).name, float(model.body_mass[b])
        inertia = float(np.max(model.body_inertia[b]))
        if mass <= 0.0:
            if moving[b]:
                out.append(f"body {name!r}: mass 0 on a moving body (a missing inertial?)")
        elif math.sqrt(inertia / mass) > PLACEHOLDER_GYRATION_M:
            out.append(
                f"body {name!r}: inertia {inertia:g} kg m^2 on {mass:g} kg (radius of gyration "
                f"{math.sqrt(inertia / mass):.2f} m): a placeholder?"
            )
    return out


def model_path(config) -> Path:
    """The path of a config's model file (relative to the config file's folder)."""
    path = Path(config.model.file or config.model.mjcf)
    if not path.is_absolute() and config.source != "<string>":
        path = Path(config.source).parent / path
    return path


def compiled_model(config, trunk_pivot=None) -> tuple:
    """A config's compiled ``mujoco.MjModel`` and its T10 sensors' names.

    ``model.file``: the file with the sites and sensors added (:func:`device_model`);
    ``model.mjcf``: the file as it is, sensors ``t10_force``/``t10_torque``.
    ``trunk_pivot``: the point of H (m, from T10) a moving trunk turns about, the robot
    hanging from it (:func:`with_moving_trunk`; the trunk's hinges first in qpos), or None.
    """
    path = model_path(config)
    pivot = None if trunk_pivot is None else tuple(map(float, trunk_pivot))
    if config.model.file is not None:
        return device_model(path, config.model.mount_body, config.model.t10_m, pivot)
    model = _mjcf_model(str(path.resolve()), _mtime(path), pivot)
    return model, (("t10_force", "t10_torque"),)


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError as error:
        raise ModelError(f"{path} cannot be read: {error.strerror}") from None


@functools.lru_cache(maxsize=16)
def _mjcf_model(path: str, mtime: float, trunk_pivot=None):
    import mujoco

    try:
        if trunk_pivot is None:
            return mujoco.MjModel.from_xml_path(path)
        # The body holding the T10 site (its top-level ancestor) hangs from the trunk.
        spec = mujoco.MjSpec.from_file(path)
        model = spec.compile()
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "t10_torque")
        if sid < 0:
            raise ModelError(
                "MJCF: sensor 't10_torque' is missing; allowed: a model with 't10_torque' "
                "and 't10_force' sensors on the T10 site"
            )
        site = int(model.sensor_objid[sid])
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        holder = spec.site(model.site(site).name).parent
        t10 = data.site_xpos[site]
        with_moving_trunk(spec, t10 + np.asarray(trunk_pivot, float), {_top_level(holder).id})
        with _empty_prefix_allowed():
            return spec.compile()
    except ValueError as error:
        raise ModelError(str(error)) from None


def resolve_joints(config) -> list[tuple[str, str]]:
    """(name, role) of every joint of a config's model, its ``joints`` patterns applied."""
    model, _ = compiled_model(config)
    patterns = config.joints
    return joint_roles(
        joint_names(model), config.disturbance.limb, patterns.compensating, patterns.fixed
    )


def joint_forces(system, result, loads=None, trunk=None):
    """(T, n) each joint's inverse-dynamics force over an episode (N m or N).

    What each actuator gives (gravity, inertia and the motion), at the states and
    accelerations of the :class:`~srl_jax.Result`; ``loads``: the episode's
    :class:`~srl_jax.core.types.LoadSchedule` (``params.loads``), whose payloads and forces
    the actuators carry too, or None; ``trunk``: its
    :class:`~srl_jax.physics.trunk.TrunkSchedule` (``params.trunk``), the trunk's true
    motion, or None (still).
    """
    import jax.numpy as jnp

    # Through NumPy: a jitted episode's outputs are committed to their device and NumPy
    # arrays are not, and jit compiles once for each (the same forces, compiled twice).
    state = [jnp.asarray(np.asarray(x)) for x in (result.theta, result.omega, result.alpha)]
    load = None
    if loads is not None or trunk is not None:  # (a result without times needs neither)
        t = jnp.asarray(np.asarray(result.t))
        load = with_trunk(
            None if loads is None else loads_at(loads, t),
            None if trunk is None else trunk_motion(trunk, t),
        )
    return _joint_forces(system, *state, load)


@functools.cache
def _forces_fn():
    import jax

    return jax.jit(lambda system, q, v, a, load: mjx_outputs(system, q, v, a, load)[..., 6:])


def _joint_forces(system, q, v, a, load=None):
    return _forces_fn()(system, q, v, a, load)


def torque_report(system, result, loads=None, trunk=None) -> list[dict]:
    """Per joint with an actuator limit: the episode's largest |force| against the limit.

    Rows ``{"joint", "max", "limit", "share"}`` (share = max / limit), largest share first.
    ``loads``, ``trunk``: as :func:`joint_forces`'.
    """
    forces = np.abs(np.asarray(joint_forces(system, result, loads, trunk))).max(axis=0)
    rows = [
        {"joint": name, "max": float(f), "limit": float(lim), "share": float(f / lim)}
        for name, f, lim in zip(system.joint_names, forces, system.torque_limit, strict=True)
        if math.isfinite(lim)
    ]
    return sorted(rows, key=lambda r: -r["share"])

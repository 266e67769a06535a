"""MJCF of a system: the reference MuJoCo model (SPEC section 3).

The human trunk is the (fixed) world; a massless harness body sits at T10 with a site whose
``force`` and ``torque`` sensors measure what the harness, carrying the limbs, exerts on the
trunk. Each limb is a hinge at its pivot with a point mass at its COM (an explicit inertial
with a negligible isotropic rotational inertia, which MuJoCo needs for a moving body).
MuJoCo's torque sensor reports what the parent exerts on the child, so it reads -M, and the
force sensor -F.
"""

from __future__ import annotations

import numpy as np

from srl_jax.core.checks import InputError, ModelError
from srl_jax.core.types import System

__all__ = ["POINT_MASS_INERTIA", "TRUNK_JOINTS", "joint_names", "to_mjcf"]

TRUNK_JOINTS = ("trunk_flexion", "trunk_lateral", "trunk_axial")
"""The driven hinges of a moving trunk, in qpos order (:func:`to_mjcf`'s ``trunk_pivot``)."""

POINT_MASS_INERTIA = 1e-13
"""Rotational inertia (kg m^2) given to each point mass: MuJoCo needs it positive."""


def _vec(x) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(x))


def _human_geoms(body, t10_height: float) -> tuple[str, str]:
    """Massless geoms of a standing human sized from the anthropometry (pictures).

    (upper body, legs and floor): the first turn with a moving trunk.
    """
    z = lambda height: height - t10_height  # noqa: E731
    shoulder, hip = z(body.acromial_height), z(body.iliocristale_height)
    half_width, depth = body.biacromial_breadth / 2, body.chest_depth
    head_r = 0.1
    upper = [
        f'<geom name="torso" type="box" pos="0.02 0 {(shoulder + hip) / 2:.4f}" '
        f'size="{depth / 2:.4f} {half_width * 0.8:.4f} {(shoulder - hip) / 2:.4f}"/>',
        f'<geom name="head" type="sphere" pos="0.02 0 {z(body.stature) - head_r:.4f}" '
        f'size="{head_r}"/>',
        f'<geom name="neck" type="capsule" fromto="0.02 0 {shoulder:.4f} 0.02 0 '
        f'{z(body.stature) - 2 * head_r:.4f}" size="0.045"/>',
    ]
    lower = []
    for side in (-1, 1):
        y = side * half_width
        upper.append(
            f'<geom type="capsule" fromto="0.02 {y:.4f} {shoulder - 0.03:.4f} 0.05 '
            f'{y * 1.05:.4f} {shoulder - 0.62:.4f}" size="0.045"/>'
        )
        yl = side * body.hip_breadth / 4
        lower.append(
            f'<geom type="capsule" fromto="0.02 {yl:.4f} {hip - 0.05:.4f} 0.02 '
            f'{yl:.4f} {z(0.08):.4f}" size="0.065"/>'
        )
    lower.append(
        f'<geom name="floor" type="plane" pos="0 0 {z(0.0):.4f}" size="2 2 0.1" '
        'rgba="0.85 0.85 0.85 1"/>'
    )

    def joined(geoms):
        return "\n    ".join(
            g.replace("<geom ", '<geom contype="0" conaffinity="0" rgba="0.72 0.62 0.55 1" ', 1)
            if "rgba" not in g
            else g.replace("<geom ", '<geom contype="0" conaffinity="0" ', 1)
            for g in geoms
        )

    return joined(upper), joined(lower)


def to_mjcf(
    system: System,
    *,
    name: str = "srl",
    body=None,
    t10_height: float | None = None,
    load_sites: tuple[tuple[int, float], ...] = (),
    trunk_pivot=None,
) -> str:
    """The MJCF (XML string) of an unbatched :class:`System`.

    Joint ``limb{i}`` of body ``limb{i}`` is limb i's hinge; sensors ``t10_force`` and
    ``t10_torque`` sit on site ``t10`` at the origin of H. With ``body`` (an
    :class:`~srl_jax.setup.anthropometry.Body`) and ``t10_height`` the world also holds massless
    geoms of the standing human (trunk, head, arms, legs, floor) for pictures; otherwise a
    plain trunk box. World geoms carry no mass and collide with nothing, so they do not
    change the sensors. ``load_sites``: (limb, distance) pairs; site ``load{j}`` sits on
    that limb's COM line at that distance from the pivot, its x axis along the limb (the
    zero direction at angle 0), y the direction of increasing angle, z the hinge axis (the
    frame of a load's force in ``limb`` frame). Sites carry no mass.

    ``trunk_pivot`` (a point of H, m): the trunk, the harness and the upper body's geoms
    form body ``trunk``, which turns about that point on three driven hinges, the first
    coordinates of qpos: ``trunk_flexion`` (about y), ``trunk_lateral`` (about x) and
    ``trunk_axial`` (about z), in that order (:mod:`srl_jax.physics.trunk`). The sensors
    then read in the turning frame H.
    """
    system = System(*(np.asarray(x, dtype=float) for x in system))
    if system.mass.ndim != 1:
        raise InputError(f"system: mass shape {system.mass.shape} is not allowed; expected (n,)")
    limbs = []
    sites: dict[int, list[str]] = {}
    for j, (i, distance) in enumerate(load_sites):
        d = system.zero_direction[i]
        e = np.cross(system.axis[i], d)
        sites.setdefault(int(i), []).append(
            f'\n        <site name="load{j}" pos="{_vec(float(distance) * d)}" '
            f'xyaxes="{_vec(d)} {_vec(e)}" size="0.03" rgba="0.9 0.2 0.2 1"/>'
        )
    for i in range(system.mass.shape[0]):
        com = system.com_distance[i] * system.zero_direction[i]
        limbs.append(
            f"""      <body name="limb{i}" pos="{_vec(system.pivot[i])}">
        <joint name="limb{i}" type="hinge" axis="{_vec(system.axis[i])}"/>
        <inertial pos="{_vec(com)}" mass="{float(system.mass[i]):.17g}"
                  diaginertia="{_vec([POINT_MASS_INERTIA] * 3)}"/>
        <geom type="capsule" fromto="0 0 0 {_vec(com)}" size="0.03" rgba="0.9 0.7 0.1 1"
              contype="0" conaffinity="0"/>
        <geom type="sphere" pos="{_vec(com)}" size="0.05" rgba="0.95 0.8 0.1 1"
              contype="0" conaffinity="0"/>{"".join(sites.get(i, []))}
      </body>"""
        )
    limbs_xml = "\n".join(limbs)
    if body is not None and t10_height is not None:
        human, legs = _human_geoms(body, t10_height)
    else:
        human, legs = (
            (
                '<geom name="trunk" type="box" pos="0 0 0" size="0.12 0.18 0.3" '
                'rgba="0.6 0.6 0.7 1" contype="0" conaffinity="0"/>'
            ),
            "",
        )
    harness = f"""    {human}
    <body name="harness" pos="0 0 0">
      <site name="t10" pos="0 0 0" size="0.02" rgba="0.1 0.3 1 1"/>
{limbs_xml}
    </body>"""
    if trunk_pivot is not None:
        c = np.asarray(trunk_pivot, float)
        harness = f"""    <body name="trunk" pos="{_vec(c)}">
      <joint name="trunk_flexion" type="hinge" axis="0 1 0"/>
      <joint name="trunk_lateral" type="hinge" axis="1 0 0"/>
      <joint name="trunk_axial" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{POINT_MASS_INERTIA:g}"
                diaginertia="{_vec([POINT_MASS_INERTIA] * 3)}"/>
      <frame pos="{_vec(-c)}">
{harness}
      </frame>
    </body>"""
    return f"""<mujoco model="{name}">
  <compiler angle="radian" autolimits="true"/>
  <visual><global offwidth="1920" offheight="1080"/></visual>
  <option gravity="{_vec(system.gravity)}" timestep="0.01">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1.2"/>
    {legs}
{harness}
  </worldbody>
  <sensor>
    <force name="t10_force" site="t10"/>
    <torque name="t10_torque" site="t10"/>
  </sensor>
</mujoco>
"""


def joint_names(model) -> list[str]:
    """The model's joints in qpos order (1-dof joints only).

    Raises:
        ModelError: a free or ball joint (more than one coordinate).
    """
    import mujoco

    names = []
    for j in range(model.njnt):
        kind = int(model.jnt_type[j])
        name = model.joint(j).name
        if kind not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ModelError(
                f"joint {name!r} is a {mujoco.mjtJoint(kind).name[6:].lower()} joint; "
                "allowed: hinge and slide joints (one coordinate each)"
            )
        names.append(name)
    return names

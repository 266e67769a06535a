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

from srl_jax.system import System

__all__ = ["POINT_MASS_INERTIA", "to_mjcf"]

POINT_MASS_INERTIA = 1e-13
"""Rotational inertia (kg m^2) given to each point mass: MuJoCo needs it positive."""


def _vec(x) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(x))


def to_mjcf(system: System, *, name: str = "srl") -> str:
    """The MJCF (XML string) of an unbatched :class:`System`.

    Joint ``limb{i}`` of body ``limb{i}`` is limb i's hinge; sensors ``t10_force`` and
    ``t10_torque`` sit on site ``t10`` at the origin of H.
    """
    system = System(*(np.asarray(x, dtype=float) for x in system))
    if system.mass.ndim != 1:
        raise ValueError(f"system: mass shape {system.mass.shape} is not allowed; expected (n,)")
    limbs = []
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
              contype="0" conaffinity="0"/>
      </body>"""
        )
    body = "\n".join(limbs)
    return f"""<mujoco model="{name}">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="{_vec(system.gravity)}" timestep="0.01">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1.2"/>
    <geom name="trunk" type="box" pos="0.0 0 0" size="0.12 0.18 0.3" rgba="0.6 0.6 0.7 1"
          contype="0" conaffinity="0"/>
    <body name="harness" pos="0 0 0">
      <site name="t10" pos="0 0 0" size="0.02" rgba="0.1 0.3 1 1"/>
{body}
    </body>
  </worldbody>
  <sensor>
    <force name="t10_force" site="t10"/>
    <torque name="t10_torque" site="t10"/>
  </sensor>
</mujoco>
"""

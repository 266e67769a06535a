"""The physics backends behind one interface, chosen once per system type.

As brax picks its pipeline once, srl_jax picks a system's backend once, from its type
(:func:`backend_of`): the closed form (:mod:`srl_jax.physics.dynamics`, a
:class:`~srl_jax.core.types.System`) or MuJoCo XLA (:mod:`srl_jax.physics.mjx_backend`, an
:class:`~srl_jax.physics.mjx_backend.MjxSystem`). A :class:`Backend` is what the layers
above ask of the physics: the moment, force and wrench about T10, the limbs' total mass and
gravity, and two static facts about how a system is used.

A new backend is a system type with these functions and one entry of :data:`BACKENDS`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.core.checks import InputError, InputTypeError
from srl_jax.core.types import System
from srl_jax.physics.dynamics import force_at_t10, moment_about_t10, wrench_at_t10
from srl_jax.physics.mjx_backend import MjxSystem, device_mass, mjx_force, mjx_moment, mjx_wrench

__all__ = [
    "ANALYTIC",
    "BACKENDS",
    "MJX",
    "Backend",
    "backend_of",
    "check_state",
    "force",
    "moment",
    "moment_norm",
    "system_force",
    "system_moment",
    "system_wrench",
]


class Backend(NamedTuple):
    """One physics backend: functions of ``(system, theta, omega, alpha)`` and of a system.

    Attributes:
        name: ``analytic`` or ``mjx`` (a config's ``backend``).
        moment: M (..., 3) about T10 (N m); this and ``force`` and ``wrench`` take the
            loads in the limbs' hands as a fifth argument
            (:class:`~srl_jax.core.types.PointLoads`, :mod:`srl_jax.physics.loads`).
        force: F (..., 3) at T10 (N).
        wrench: (M, F) (..., 6).
        total_mass: () the limbs' mass (kg).
        gravity: (3,) gravity in H (m/s^2).
        closed_form: whether the wrench is the closed form of :mod:`~srl_jax.physics.dynamics`
            (its :class:`~srl_jax.physics.dynamics.MomentBasis` scores candidates fast);
            otherwise a model that planners score through fitted models.
        shared_model: whether one system serves every episode of a sweep (closed over and
            replicated, not mapped over episodes).
    """

    name: str
    moment: Callable[..., Array]
    force: Callable[..., Array]
    wrench: Callable[..., Array]
    total_mass: Callable[..., Array]
    gravity: Callable[..., Array]
    closed_form: bool
    shared_model: bool


ANALYTIC = Backend(
    name="analytic",
    moment=moment_about_t10,
    force=force_at_t10,
    wrench=wrench_at_t10,
    total_mass=lambda system: jnp.sum(system.mass),
    gravity=lambda system: system.gravity,
    closed_form=True,
    shared_model=False,
)
MJX = Backend(
    name="mjx",
    moment=mjx_moment,
    force=mjx_force,
    wrench=mjx_wrench,
    total_mass=device_mass,
    gravity=lambda system: system.model.opt.gravity,
    closed_form=False,
    shared_model=True,
)
BACKENDS: dict[type, Backend] = {System: ANALYTIC, MjxSystem: MJX}
"""System type -> its backend."""


def backend_of(system) -> Backend:
    """The backend of a system, from its type: the one place the backend is chosen."""
    try:
        return BACKENDS[type(system)]
    except KeyError:
        raise InputTypeError(
            f"system: {type(system).__name__} is not allowed; allowed: a srl_jax.System or an "
            "MJX system (srl_jax.build_system)"
        ) from None


def check_state(system, theta, omega, alpha) -> None:
    """Trace-time checks of a state's shapes and dtypes against the system (clear errors).

    Raises:
        ValueError: a last axis that is not the number of limbs, or batch shapes that do
            not broadcast.
        TypeError: a non-floating dtype.
    """
    n = system.n_limbs
    shapes = {}
    for name, x in (("theta", theta), ("omega", omega), ("alpha", alpha)):
        shape, dtype = jnp.shape(x), jnp.result_type(x)
        if not jnp.issubdtype(dtype, jnp.floating):
            raise InputTypeError(
                f"{name}: dtype {dtype} is not allowed; allowed: a floating dtype "
                "(rad, rad/s, rad/s^2)"
            )
        if len(shape) == 0 or shape[-1] != n:
            raise InputError(
                f"{name}: shape {shape} is not allowed; allowed: (..., {n}), one value per limb"
            )
        shapes[name] = shape
    try:
        jnp.broadcast_shapes(*shapes.values())
    except ValueError:
        raise InputError(
            f"theta, omega, alpha: shapes {tuple(shapes.values())} do not broadcast"
        ) from None


def system_moment(system, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """M (..., 3) of the system's backend: the closed form, or MJX's torque sensor.

    ``load``: :class:`~srl_jax.core.types.PointLoads` in the limbs' hands, or None.
    """
    check_state(system, theta, omega, alpha)
    return backend_of(system).moment(system, theta, omega, alpha, load)


def system_force(system, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """F (..., 3) of the system's backend.

    ``load``: :class:`~srl_jax.core.types.PointLoads` in the limbs' hands, or None.
    """
    check_state(system, theta, omega, alpha)
    return backend_of(system).force(system, theta, omega, alpha, load)


def system_wrench(system, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """(M, F) (..., 6) of the system's backend: the moment about T10 (N m), then the force (N).

    ``load``: :class:`~srl_jax.core.types.PointLoads` in the limbs' hands, or None.
    """
    check_state(system, theta, omega, alpha)
    return backend_of(system).wrench(system, theta, omega, alpha, load)


_moment_jit = jax.jit(system_moment)


_force_jit = jax.jit(system_force)


def _state_arrays(system, theta, omega, alpha):
    """Sequences to arrays (outside jit: a Python list would be traced number by number)."""
    if not hasattr(system, "n_limbs"):
        raise InputTypeError(
            f"system: {type(system).__name__} is not allowed; allowed: a srl_jax.System or an "
            "MJX system (srl_jax.build_system)"
        )
    out = []
    for name, x in (("theta", theta), ("omega", omega), ("alpha", alpha)):
        if isinstance(x, list | tuple):
            try:
                x = jnp.asarray(x, dtype=jnp.result_type(float))
            except (TypeError, ValueError):
                raise InputTypeError(
                    f"{name}: {x!r} is not allowed; allowed: an array of numbers (..., n)"
                ) from None
        out.append(x)
    return out


def moment(system, theta, omega, alpha, load=None) -> Array:
    """M (..., 3) about T10 (N m) of either backend, jit-compiled.

    Args:
        system: the limbs (:func:`srl_jax.build_system`).
        theta: (..., n) angles (rad); arrays or nested lists.
        omega: (..., n) rates (rad/s).
        alpha: (..., n) accelerations (rad/s^2).
        load: payloads and forces in the limbs' hands
            (:class:`~srl_jax.core.types.PointLoads`, e.g. ``srl_jax.loads_at(params.loads,
            t)``), or None.
    """
    return _moment_jit(system, *_state_arrays(system, theta, omega, alpha), load)


def force(system, theta, omega, alpha, load=None) -> Array:
    """F (..., 3) at T10 (N) of either backend, jit-compiled (arguments as :func:`moment`).

    Args:
        system: the limbs (:func:`srl_jax.build_system`).
        theta: (..., n) angles (rad).
        omega: (..., n) rates (rad/s).
        alpha: (..., n) accelerations (rad/s^2).
        load: as :func:`moment`'s.
    """
    return _force_jit(system, *_state_arrays(system, theta, omega, alpha), load)


def moment_norm(system: System, theta: Array, omega: Array, alpha: Array, load=None) -> Array:
    """|M| (...), the Euclidean norm of the moment (N m), either backend."""
    return jnp.linalg.norm(system_moment(system, theta, omega, alpha, load), axis=-1)

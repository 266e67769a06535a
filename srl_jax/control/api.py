"""The layer for other planners: any nominal motion in, compensated motion out.

An upstream planner gives the nominal (planned) motion of every limb; srl_jax changes the
limbs it may change so that the moment about T10 drops, within the same acceleration box,
deviation band and braking rule as the paper's layer. Two entry points, both pure and
jit-/vmap-able:

* online, one control step at a time: :func:`srl_jax.layer_step` (see :func:`nominal_window`
  to cut the horizon out of sampled trajectories);
* offline, whole trajectories: :func:`plan_offline` takes nominal trajectories (T, n) and
  returns the modified ones.

Which limbs compensate is chosen per call (``compensating``), not hard-wired to the paper's
limb #2: every other limb follows its nominal motion exactly.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.control.rollout import layer_scan
from srl_jax.core.checks import InputError, InputTypeError
from srl_jax.core.types import Nominal, PlannerConfig, PlannerParams, StepInfo
from srl_jax.physics.backend import system_moment
from srl_jax.physics.loads import take_rows

__all__ = ["OfflinePlan", "nominal_from_samples", "nominal_window", "plan_offline"]


class OfflinePlan(NamedTuple):
    """Modified trajectories and what the layer did, per control step (T steps).

    Attributes:
        theta, omega, alpha: (T, n) every limb's modified motion (rad, rad/s, rad/s^2).
        moment_norm: (T,) |M(t_k)| of the modified motion (N m).
        nominal_moment_norm: (T,) |M(t_k)| of the nominal motion (N m).
        info: :class:`~srl_jax.core.types.StepInfo` with (T,) fields.
    """

    theta: Array
    omega: Array
    alpha: Array
    moment_norm: Array
    nominal_moment_norm: Array
    info: StepInfo


def nominal_from_samples(theta: Array, omega: Array, dt) -> Nominal:
    """A :class:`Nominal` (T, n) from sampled angles and rates.

    The accelerations are piecewise constant, alpha_k = (omega_{k+1} - omega_k) / dt, the
    last one repeated.
    """
    alpha = jnp.diff(omega, axis=0) / dt
    return Nominal(theta, omega, jnp.concatenate([alpha, alpha[-1:]], axis=0))


def nominal_window(nominal: Nominal, k: Array, horizon: int, dt) -> Nominal:
    """Rows k..k+H of a sampled nominal; past the end, constant acceleration is extrapolated.

    Args:
        nominal: a :class:`Nominal` of arrays (T, n) (see :func:`nominal_from_samples`).
        k: the control step, 0 <= k < T (a concrete k outside that is refused; a traced one
            is clamped to the last row and extrapolated from there).
        horizon: H, the config's horizon in control periods (a positive integer).
        dt: the sampling period (s).

    Returns arrays (H + 1, n), as :func:`srl_jax.layer_step` takes them.
    """
    if not isinstance(nominal, Nominal):
        raise InputTypeError(
            f"nominal_window: nominal: {type(nominal).__name__} is not allowed; allowed: a "
            "srl_jax.Nominal (see srl_jax.nominal_from_samples)"
        )
    shapes = {f: jnp.shape(getattr(nominal, f)) for f in ("theta", "omega", "alpha")}
    if len(set(shapes.values())) != 1 or len(shapes["theta"]) != 2:
        raise InputError(
            f"nominal_window: nominal: shapes {shapes} are not allowed; allowed: equal (T, n)"
        )
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
        raise InputError(f"nominal_window: horizon: {horizon!r} is not allowed; allowed: int >= 1")
    T = shapes["theta"][0]
    if not isinstance(k, jax.core.Tracer):
        k_value = int(k)
        if not 0 <= k_value < T:
            raise InputError(
                f"nominal_window: k: {k_value} is outside [0, {T - 1}], the nominal's {T} rows"
            )
    return _window(nominal, k, horizon, dt)


def _window(nominal: Nominal, k: Array, horizon: int, dt) -> Nominal:
    T = nominal.theta.shape[0]
    j = jnp.arange(horizon + 1)
    idx = jnp.minimum(k + j, T - 1)
    beyond = ((k + j) - idx).astype(nominal.theta.dtype)[:, None] * dt
    theta, omega, alpha = nominal.theta[idx], nominal.omega[idx], nominal.alpha[idx]
    return Nominal(
        theta + omega * beyond + 0.5 * alpha * beyond**2,
        omega + alpha * beyond,
        alpha,
        take_rows(nominal.load, idx),  # loads past the end stay as in the last row
    )


@functools.partial(jax.jit, static_argnums=0)
def _plan(config: PlannerConfig, system, params: PlannerParams, nominal: Nominal, start, key):
    def window_at(k):
        return _window(nominal, k, config.horizon, params.dt)

    def measure(state, window):
        return state

    def advance(state, window, alpha_c):
        theta_c, omega_c = state
        dt = params.dt
        return theta_c + omega_c * dt + 0.5 * alpha_c * dt**2, omega_c + alpha_c * dt

    def outputs(k, window, theta, omega, alpha, info):
        load = take_rows(window.load, 0)
        m = jnp.linalg.norm(system_moment(system, theta, omega, alpha, load))
        m0 = jnp.linalg.norm(
            system_moment(system, window.theta[0], window.omega[0], window.alpha[0], load)
        )
        return theta, omega, alpha, m, m0, info

    series = layer_scan(
        config,
        system,
        params,
        key,
        nominal.theta.shape[0],
        window_at,
        (start[0], start[1]),
        measure,
        advance,
        outputs,
    )
    return OfflinePlan(*series)


def plan_offline(
    config: PlannerConfig,
    system,
    params: PlannerParams,
    nominal: Nominal,
    key: Array,
    *,
    compensating: tuple[int, ...] | None = None,
    theta_start: Array | None = None,
    omega_start: Array | None = None,
) -> OfflinePlan:
    """Compensate whole nominal trajectories.

    Args:
        config: static planner settings (its ``n_steps`` is ignored: T comes from the
            trajectories).
        system: the limbs (either backend).
        params: limits and control period (the trajectories' sampling period).
        nominal: every limb's nominal motion, arrays (T, n) sampled every ``params.dt``
            (see :func:`nominal_from_samples`).
        key: PRNG key.
        compensating: the limbs the layer may change (default: ``config.compensating``).
        theta_start: (c,) actual initial angles of those limbs (default: on the nominal).
        omega_start: (c,) actual initial rates (default: on the nominal).

    Returns:
        An :class:`OfflinePlan`.
    """
    if compensating is not None:
        compensating = tuple(int(i) for i in compensating)
        n = nominal.theta.shape[-1]
        if (
            not compensating
            or any(i < 0 or i >= n for i in compensating)
            or len(set(compensating)) != len(compensating)
        ):
            raise InputError(
                f"compensating: value {compensating} is not allowed; allowed: "
                f"distinct limb indices in 0..{n - 1}"
            )
        others = [i for i in range(n) if i not in compensating]
        config = dataclasses.replace(
            config, compensating=compensating, disturbing=others[0] if others else -1
        )
    comp = jnp.asarray(config.compensating)
    if nominal.theta.ndim != 2 or nominal.theta.shape != nominal.omega.shape:
        raise InputError(
            f"nominal: theta shape {nominal.theta.shape} and omega shape "
            f"{nominal.omega.shape} are not allowed; allowed: equal (T, n)"
        )
    theta0 = nominal.theta[0, comp] if theta_start is None else jnp.asarray(theta_start)
    omega0 = nominal.omega[0, comp] if omega_start is None else jnp.asarray(omega_start)
    return _plan(config, system, params, nominal, (theta0, omega0), key)

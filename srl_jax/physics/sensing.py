r"""What the robot senses of its wearer's trunk: a simulated IMU and a Kalman filter.

An IMU on the trunk reads the trunk's angles and rates (:mod:`srl_jax.physics.trunk`) with
white noise (standard deviations ``noise``: rad, rad/s; seeded) ``latency`` control
periods late: at step k it reads y_k = x(t_{k-L}) + v_k. A Kalman filter (dynamax's
``lgssm_filter``) estimates each axis's angle and rate from those readings under the model

    angle_{k+1} = angle_k + T (1 - e^{-dt/T}) rate_k,     rate_{k+1} = e^{-dt/T} rate_k + w_k,

an Ornstein-Uhlenbeck rate with correlation time T (``rate_time``) and stationary standard
deviation ``rate_std`` (w_k's variance rate_std^2 (1 - e^{-2 dt/T})). Its mean prediction
(:func:`srl_jax.physics.trunk.extrapolate`) is what a ``predicted`` planner expects over its
window; a ``still`` planner holds the estimated angles.

The trunk's motion does not depend on what the robot does, so the readings and the filter
run over the whole episode before its scan (:func:`sense_trunk`); step k uses only the
readings up to k (the filter is causal).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.physics.trunk import TrunkSchedule, trunk_motion

__all__ = ["imu_readings", "sense_trunk", "transition"]


def transition(dt: Array, rate_time: Array, rate_std: Array) -> tuple[Array, Array]:
    """One axis's (F, Q) (2, 2) each: the model's transition and process noise over dt."""
    decay = jnp.exp(-dt / rate_time)
    f = jnp.array([[1.0, 0.0], [0.0, 0.0]]).astype(decay.dtype)
    f = f.at[0, 1].set(rate_time * (1.0 - decay)).at[1, 1].set(decay)
    q = jnp.zeros((2, 2), decay.dtype).at[1, 1].set(rate_std**2 * (1.0 - decay**2))
    # A floor on the angle's process noise keeps the covariance well conditioned.
    q = q.at[0, 0].set((1e-6 * rate_std * dt) ** 2 + jnp.finfo(decay.dtype).tiny)
    return f, q


def imu_readings(schedule: TrunkSchedule, n_steps: int, dt: Array) -> Array:
    """(n_steps, 6) the IMU's readings: the three angles then the three rates (rad, rad/s).

    Step k reads the trunk at t_{k - latency} (t_0 before the first step) with seeded
    white noise.
    """
    dtype = schedule.pivot.dtype
    k = jnp.arange(n_steps)
    seen = jnp.maximum(k - schedule.latency, 0).astype(dtype) * dt
    truth = trunk_motion(schedule, seen)
    clean = jnp.concatenate([truth.angle, truth.rate], -1)
    noise = jnp.repeat(schedule.noise, 3)
    return clean + noise * jax.random.normal(schedule.key, clean.shape, dtype)


def sense_trunk(schedule: TrunkSchedule, n_steps: int, dt: Array) -> TrunkSchedule:
    """The schedule with its ``estimate`` (n_steps, 3, 2) and ``estimate_lag`` filled.

    ``estimate[k]``: the filter's angles and rates of the trunk at t_k - latency dt, from
    the readings up to step k.
    """
    from dynamax.linear_gaussian_ssm import lgssm_filter
    from dynamax.linear_gaussian_ssm.inference import (
        ParamsLGSSM,
        ParamsLGSSMDynamics,
        ParamsLGSSMEmissions,
        ParamsLGSSMInitial,
    )

    dtype = schedule.pivot.dtype
    # dynamax runs its filter in JAX's default float (its log-likelihood starts as a Python
    # float), so the filter runs in that, and its estimates are cast back to the schedule's.
    work = jnp.result_type(float)
    rate_time, rate_std = schedule.rate_time.astype(work), schedule.rate_std.astype(work)
    f1, q1 = transition(jnp.asarray(dt, work), rate_time, rate_std)
    # State (angle_x, angle_y, angle_z, rate_x, rate_y, rate_z): one 2-state model per axis.
    eye = jnp.eye(3, dtype=work)
    f = jnp.block([[f1[0, 0] * eye, f1[0, 1] * eye], [f1[1, 0] * eye, f1[1, 1] * eye]])
    q = jnp.block([[q1[0, 0] * eye, q1[0, 1] * eye], [q1[1, 0] * eye, q1[1, 1] * eye]])
    r = jnp.diag(jnp.repeat(schedule.noise.astype(work) ** 2, 3))
    start_std = jnp.concatenate([jnp.full(3, 0.2, work), jnp.full(3, 1.0, work) * rate_std])
    params = ParamsLGSSM(
        initial=ParamsLGSSMInitial(mean=jnp.zeros(6, work), cov=jnp.diag(start_std**2)),
        dynamics=ParamsLGSSMDynamics(
            weights=f, bias=jnp.zeros(6, work), input_weights=jnp.zeros((6, 0), work), cov=q
        ),
        emissions=ParamsLGSSMEmissions(
            weights=jnp.eye(6, dtype=work),
            bias=jnp.zeros(6, work),
            input_weights=jnp.zeros((6, 0), work),
            cov=r,
        ),
    )
    readings = imu_readings(schedule, n_steps, dt).astype(work)
    means = lgssm_filter(params, readings).filtered_means
    estimate = jnp.stack([means[:, :3], means[:, 3:]], -1)
    return dataclasses.replace(
        schedule,
        estimate=estimate.astype(dtype),
        estimate_lag=(schedule.latency * jnp.asarray(dt, dtype)).astype(dtype),
    )

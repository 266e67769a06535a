r"""Scoring a step's candidates on an MJX model: fast (quadratic) or per candidate (exact).

For a held acceleration alpha (c,) of the compensating joints, the model's outputs at the
horizon's predicted states (the wrench at T10 and every joint's inverse-dynamics force,
``qfrc_inverse``) are a function f(alpha) of a state that moves with alpha by
alpha tau^2 / 2 in position, alpha tau in rate and alpha in acceleration. Inverse dynamics
is linear in the accelerations and quadratic in the rates; only the positions enter
nonlinearly, and they move by O(dt^2). So the second-order expansion about the nominal
acceleration alpha_0,

    f(alpha) ~ f(alpha_0) + J d + d^T H d / 2,        d = alpha - alpha_0,

is exact but for third-order terms in d tau^2 (the tests hold it to 1e-9 relative).
``quadratic`` scoring fits that quadratic once per step from f at
1 + 2c + c(c-1)/2 accelerations (the centre, +-alpha_max along each joint, and each pair:
one batched call of inverse dynamics, 36 for c = 7), then every candidate is a small
polynomial, however many a step scores. ``exact`` scoring runs inverse dynamics once per
candidate (the reference; ``tests/test_models.py`` checks the two agree to 1e-9 relative
in float64).

The same outputs give the robot's limits: a candidate is infeasible where a joint's
inverse-dynamics force exceeds its actuator limit at the step's start or a predicted state
(:func:`torque_excess`), and a compensating joint's range is one more band
(:func:`range_interval`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.physics.feasibility import feasible_interval, predict
from srl_jax.physics.loads import take_rows
from srl_jax.physics.mjx_backend import mjx_outputs

__all__ = [
    "SCORING",
    "WindowModel",
    "actuator_limits",
    "has_ranges",
    "limited_joints",
    "outputs_model",
    "range_band",
    "range_interval",
    "select_outputs",
    "torque_excess",
    "window_model",
    "window_outputs",
    "wrench_size",
]

SCORING = ("quadratic", "exact")
"""How an MJX model scores a held planner's candidates (``planner.mjx_scoring``)."""

_UNLIMITED = 1e6
"""Half-width (rad) standing in for an unlimited joint's range."""


def select_outputs(config, system, out: Array) -> Array:
    """(..., K) what a step scores of the (..., 6 + n) outputs of ``mjx_outputs``.

    The wrench: M (3), and F after it (6) with an objective; then the forces of the joints
    with an actuator limit (:func:`limited_joints`), in order.
    """
    n_wrench = wrench_size(config)
    limited = jnp.asarray(limited_joints(system), int)
    return jnp.concatenate([out[..., :n_wrench], out[..., 6 + limited]], -1)


def wrench_size(config) -> int:
    """How many wrench outputs a step scores: M (3), and F too (6) with an objective."""
    return 6 if config.objective else 3


def outputs_model(
    config, system, nominal, theta: Array, omega: Array, tau: Array, alpha0: Array, step
) -> Callable[[Array], tuple[Array, Array]]:
    """The map alpha (c,) -> (wrench (H, 3 or 6), forces (H + 1, m)) at the predicted states.

    The wrench is M, and F after it with an objective, at the H predicted states; the forces
    are those of the joints with an actuator limit (:func:`limited_joints`), in order, at
    the step's start (the measured state, accelerating at alpha) and the H predicted states.

    ``config.mjx_scoring``: ``quadratic`` (the expansion about ``alpha0``, fitted from
    points ``step`` (c,) apart, the acceleration box) or ``exact``.
    """
    comp = jnp.asarray(config.compensating)
    n_wrench = wrench_size(config)
    start = 1 if limited_joints(system) else 0  # the step's start, for the forces only
    times = jnp.concatenate([jnp.zeros(start, tau.dtype), tau])
    rows = nominal.theta.shape[0] - 1 + start

    def exact(alpha: Array) -> Array:
        theta_j, omega_j = predict(theta, omega, alpha, times)
        q = nominal.theta[1 - start :].at[:, comp].set(theta_j)
        v = nominal.omega[1 - start :].at[:, comp].set(omega_j)
        a = nominal.alpha[1 - start :].at[:, comp].set(jnp.broadcast_to(alpha, theta_j.shape))
        load = take_rows(nominal.load, slice(1 - start, None))
        return select_outputs(config, system, mjx_outputs(system, q, v, a, load))

    def split(out):
        return out[..., start:, :n_wrench], out[..., n_wrench:]

    if config.mjx_scoring == "exact":
        return lambda alpha: split(exact(alpha))
    f0, jac, hess = _fit_quadratic(exact, alpha0, jnp.broadcast_to(step, alpha0.shape))
    c = alpha0.shape[0]
    k_out = f0.shape[1]

    def quadratic(alpha: Array) -> tuple[Array, Array]:
        # Written out output by output with scalar coefficients: under vmap each output is
        # an elementwise loop over the candidates (as moment_components), where a matrix
        # product, or arrays of a few outputs, would leave XLA's CPU loops barely vectorised.
        d = [alpha[i] - alpha0[i] for i in range(c)]
        pairs = [(i, j, d[i] * d[j]) for i in range(c) for j in range(i, c)]

        def value(h, k):
            out = f0[h, k] + sum(jac[h, k, i] * d[i] for i in range(c))
            return out + sum((0.5 if i == j else 1.0) * hess[h, k, i, j] * dd for i, j, dd in pairs)

        wrench = [[value(h, k) for k in range(n_wrench)] for h in range(start, rows)]
        forces = [[value(h, k) for k in range(n_wrench, k_out)] for h in range(rows)]
        wrench = jnp.stack([jnp.stack(row) for row in wrench])
        forces = (
            jnp.stack([jnp.stack(row) for row in forces])
            if k_out > n_wrench
            else jnp.zeros((rows, 0), f0.dtype)
        )
        return wrench, forces

    return quadratic


def _fit_quadratic(f, x0: Array, h: Array, batched: bool = True) -> tuple[Array, Array, Array]:
    """f(x0), its Jacobian and Hessian from f at 1 + 2c + c(c-1)/2 points, in one batch.

    The points x0, x0 +- h_i e_i and x0 + h_i e_i + h_j e_j (i < j) determine a quadratic
    exactly (central differences for the gradient and the diagonal, the mixed ones by
    inclusion-exclusion); f is one to third-order terms. One vmapped call of the primal
    function: no derivatives of the model to compile (``batched=False``: one call per
    point, for an f that is itself a large batch).
    """
    c = x0.shape[0]
    eye = jnp.eye(c, dtype=x0.dtype) * h
    i, j = jnp.triu_indices(c, 1)
    points = jnp.concatenate([x0[None], x0 + eye, x0 - eye, x0 + eye[i] + eye[j]])
    values = jax.vmap(f)(points) if batched else jax.lax.map(f, points)
    f0, plus, minus, pairs = (
        values[0],
        values[1 : c + 1],
        values[c + 1 : 2 * c + 1],
        values[2 * c + 1 :],
    )
    move = lambda x: jnp.moveaxis(x, 0, -1)  # noqa: E731  (c, ...) -> (..., c)
    jac = move((plus - minus) / (2.0 * h.reshape((c,) + (1,) * f0.ndim)))
    diag = move((plus + minus - 2.0 * f0) / (h**2).reshape((c,) + (1,) * f0.ndim))
    mixed = move((pairs - plus[i] - plus[j] + f0) / (h[i] * h[j]).reshape((-1,) + (1,) * f0.ndim))
    hess = jnp.zeros(f0.shape + (c, c), f0.dtype)
    hess = hess.at[..., jnp.arange(c), jnp.arange(c)].set(diag)
    hess = hess.at[..., i, j].set(mixed).at[..., j, i].set(mixed)
    return f0, jac, hess


def limited_joints(system) -> tuple[int, ...]:
    """The joints with an actuator force limit (static)."""
    return tuple(i for i, lim in enumerate(system.torque_limit) if math.isfinite(lim))


def actuator_limits(system, dtype) -> Array:
    """(m,) the force limits of the joints with one (:func:`limited_joints`), in order."""
    return jnp.asarray([system.torque_limit[i] for i in limited_joints(system)], dtype)


def has_ranges(system, config) -> bool:
    """Whether a compensating joint has a range (static)."""
    return any(math.isfinite(x) for i in config.compensating for x in system.joint_range[i])


def torque_excess(forces: Array, limit: Array) -> Array:
    """() the largest |force| / limit - 1 over the rows and the limited joints (<= 0: ok)."""
    limited = jnp.isfinite(limit)
    ratio = jnp.abs(forces) / jnp.where(limited, limit, 1.0)
    return jnp.max(jnp.where(limited, ratio, 0.0)) - 1.0


def range_band(system, config, dtype) -> tuple[Array, Array]:
    """(middle, half-width) (c,) of each compensating joint's range.

    An unlimited joint gets a band about 0 too wide to bind.
    """
    comp = jnp.asarray(config.compensating)
    bounds = jnp.asarray(system.joint_range, dtype)[comp]
    limited = jnp.all(jnp.isfinite(bounds), axis=-1)
    mid = jnp.where(limited, 0.5 * (bounds[:, 0] + bounds[:, 1]), 0.0)
    half = jnp.where(limited, 0.5 * (bounds[:, 1] - bounds[:, 0]), _UNLIMITED)
    return mid, half


def range_interval(
    system, config, theta_free: Array, omega_free_end: Array, tau: Array, alpha_max, braking
) -> tuple[Array, Array]:
    """(lo, hi) (c,) of the accelerations that keep each compensating joint in its range.

    The range is a band about its middle with a fixed (not moving) centre: at every
    predicted state, and (with ``braking``) able to stop inside it braking at alpha_max.
    """
    mid, half = range_band(system, config, theta_free.dtype)
    return feasible_interval(
        theta_free - mid, omega_free_end, tau, alpha_max, half, braking=braking
    )


class WindowModel(NamedTuple):
    """A quadratic model of an MJX model's outputs about each nominal row (receding windows).

    At row i of the nominal, the outputs (the wrench, then the forces of the joints with an
    actuator limit, as :func:`outputs_model`) with the compensating joints at
    x = (deviation, relative rate, relative acceleration) (3c,) from the nominal are
    f0 + J x + x^T H x / 2.

    Attributes:
        f0: (R, K) the outputs on the nominal.
        jac: (R, K, 3c).
        hess: (R, K, 3c, 3c).
    """

    f0: Array
    jac: Array
    hess: Array

    def rows(self, start: Array, length: int) -> WindowModel:
        """The rows start .. start + length - 1 (a traced start)."""
        return jax.tree.map(lambda x: jax.lax.dynamic_slice_in_dim(x, start, length), self)


def window_model(config, system, params, nominal) -> WindowModel:
    """Fit :class:`WindowModel` at every row of ``nominal`` (R rows, every limb).

    Inverse dynamics is linear in the accelerations and quadratic in the rates; only the
    angles enter nonlinearly, and a plan's deviation stays inside the band. The quadratic
    is fitted from points at the band's edge, the rate at which a limb can still stop at
    its edge (sqrt(4 alpha_max delta_max)) and alpha_max, along each coordinate and each
    pair (:func:`_fit_quadratic`: 1 + 6c + 3c(3c - 1)/2 inverse-dynamics calls per row, once
    per episode). Its error is third order in the deviation (``tests/test_models.py``
    bounds it); a receding planner uses it to search and descend, and scores the plans it
    may apply by inverse dynamics (:mod:`srl_jax.planners.receding`).
    """
    comp = jnp.asarray(config.compensating)
    c = len(config.compensating)
    dtype = nominal.theta.dtype
    a_max = jnp.broadcast_to(jnp.asarray(params.alpha_max, dtype), (c,))
    delta = jnp.broadcast_to(jnp.asarray(params.delta_max, dtype), (c,))
    step = jnp.concatenate([delta, jnp.sqrt(4.0 * a_max * delta), a_max])

    def outputs(x: Array) -> Array:
        q, v, a = (
            n.at[:, comp].add(x[i * c : (i + 1) * c])
            for i, n in enumerate((nominal.theta, nominal.omega, nominal.alpha))
        )
        return select_outputs(config, system, mjx_outputs(system, q, v, a, nominal.load))

    return WindowModel(*_fit_quadratic(outputs, jnp.zeros(3 * c, dtype), step, batched=False))


def window_outputs(model: WindowModel, dev: Array, v: Array, r: Array) -> Array:
    """(P, K) the modelled outputs at relative states (P, c) each, row by row."""
    x = jnp.concatenate([dev, v, r], -1)
    linear = jnp.einsum("pkm,pm->pk", model.jac, x)
    quadratic = jnp.einsum("pkmn,pm,pn->pk", model.hess, x, x)
    return model.f0 + linear + 0.5 * quadratic

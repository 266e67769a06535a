"""The deviation band, the braking condition, and the exact feasible set of one step.

A compensating limb at angle theta and rate omega that holds a constant acceleration alpha
for tau_j = j dt (j = 1..H) is predicted in closed form at

    theta_j = theta + omega tau_j + alpha tau_j^2 / 2,     omega_j = omega + alpha tau_j.

With the nominal trajectory (theta_nom_j, omega_nom_j), the deviation and the relative rate

    dev_j = theta_j - theta_nom_j = c_j + alpha tau_j^2 / 2,
    v = omega_H - omega_nom_H = b + alpha tau_H

are affine in alpha. The step is feasible when (SPEC section 6)

* band:    |dev_j| <= delta_max for j = 1..H, and
* braking: |dev_H + v |v| / (2 alpha_max)| <= delta_max (the limb can still stop inside the
  band braking at alpha_max; ``paper`` feasibility drops this condition).

Each condition is monotone in alpha, and the limbs do not interact, so the feasible set of a
step is a box: one interval [lo, hi] per limb, intersected with [-alpha_max, alpha_max].
The braking bounds come from solving g(v) = v|v|/(2 a) + v tau/2 = K in closed form,
v = 2K / (sqrt(tau^2/4 + 2|K|/a) + tau/2) (the cancellation-free root).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

__all__ = [
    "band_ok",
    "braking_ok",
    "feasible_interval",
    "predict",
    "stopping_point",
]


def predict(theta: Array, omega: Array, alpha: Array, tau: Array) -> tuple[Array, Array]:
    """Closed-form constant-acceleration states at times ``tau`` (H,) -> (H, ...) each."""
    tau = tau.reshape(tau.shape + (1,) * jnp.ndim(theta))
    return theta + omega * tau + 0.5 * alpha * tau**2, omega + alpha * tau


def stopping_point(dev: Array, v: Array, alpha_max: Array) -> Array:
    """Deviation at which a limb braking at ``alpha_max`` comes to relative rest."""
    return dev + v * jnp.abs(v) / (2.0 * alpha_max)


def band_ok(dev: Array, delta_max: Array) -> Array:
    """Whether |dev| <= delta_max, elementwise."""
    return jnp.abs(dev) <= delta_max


def braking_ok(dev: Array, v: Array, alpha_max: Array, delta_max: Array) -> Array:
    """Whether the limb can still stop inside the band, elementwise."""
    return jnp.abs(stopping_point(dev, v, alpha_max)) <= delta_max


def _rate_reaching(k: Array, tau: Array, alpha_max: Array) -> Array:
    """The relative rate v that solves v|v|/(2 a) + v tau/2 = k."""
    q = 0.5 * tau
    return 2.0 * k / (jnp.sqrt(q**2 + 2.0 * jnp.abs(k) / alpha_max) + q)


def feasible_interval(
    dev_free: Array,
    v_free: Array,
    tau: Array,
    alpha_max: Array,
    delta_max: Array,
    *,
    braking: bool,
) -> tuple[Array, Array]:
    """The exact feasible accelerations [lo, hi] of each limb for one step.

    Args:
        dev_free: (H, c) deviations c_j at tau_j with zero acceleration.
        v_free: (c,) relative rate b at tau_H with zero acceleration.
        tau: (H,) prediction times j dt.
        alpha_max: () acceleration box.
        delta_max: () deviation band.
        braking: include the braking condition.

    Returns:
        (lo, hi), each (c,). lo > hi where no acceleration is feasible.
    """
    half_tau2 = (0.5 * tau**2)[:, None]
    lo = jnp.maximum(-alpha_max, jnp.max((-delta_max - dev_free) / half_tau2, axis=0))
    hi = jnp.minimum(alpha_max, jnp.min((delta_max - dev_free) / half_tau2, axis=0))
    if braking:
        tau_h = tau[-1]
        # f(alpha) = c_H + (v - b) tau/2 + v|v|/(2a) with v = b + alpha tau; f = +-delta.
        k_hi = delta_max - dev_free[-1] + 0.5 * v_free * tau_h
        k_lo = -delta_max - dev_free[-1] + 0.5 * v_free * tau_h
        lo = jnp.maximum(lo, (_rate_reaching(k_lo, tau_h, alpha_max) - v_free) / tau_h)
        hi = jnp.minimum(hi, (_rate_reaching(k_hi, tau_h, alpha_max) - v_free) / tau_h)
    return lo, hi

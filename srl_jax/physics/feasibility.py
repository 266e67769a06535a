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

import jax
import jax.numpy as jnp
from jax import Array

__all__ = [
    "band_ok",
    "braking_ok",
    "feasible_interval",
    "filter_plan",
    "period_interval",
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
        brake_lo, brake_hi = _braking_interval(dev_free[-1], v_free, tau[-1], alpha_max, delta_max)
        lo, hi = jnp.maximum(lo, brake_lo), jnp.minimum(hi, brake_hi)
    return lo, hi


def _braking_interval(dev_end, v_free, tau, alpha_max, delta_max) -> tuple[Array, Array]:
    """The accelerations held for ``tau`` that end able to stop inside the band.

    ``dev_end`` and ``v_free`` are the deviation and relative rate at the end with zero
    (relative) acceleration. f(alpha) = c + (v - b) tau/2 + v|v|/(2a) with v = b + alpha
    tau is monotone; f = +-delta in closed form.
    """
    k_hi = delta_max - dev_end + 0.5 * v_free * tau
    k_lo = -delta_max - dev_end + 0.5 * v_free * tau
    lo = (_rate_reaching(k_lo, tau, alpha_max) - v_free) / tau
    hi = (_rate_reaching(k_hi, tau, alpha_max) - v_free) / tau
    return lo, hi


def _band_upper(dev: Array, v: Array, duration: Array, delta_max: Array) -> Array:
    """Largest relative acceleration that keeps dev(s) <= delta_max for s in [0, duration].

    dev(s) = dev + v s + r s^2 / 2. Its maximum over the period is monotone in r: at the
    period's end while the rate keeps its sign (r >= -v / duration), else the parabola's
    peak dev + v^2 / (2 |r|) where the rate crosses zero inside the period.
    """
    gap = delta_max - dev
    at_end = 2.0 * (gap - v * duration) / duration**2
    safe_gap = jnp.where(gap > 0, gap, 1.0)
    at_peak = jnp.where(gap > 0, -(v**2) / (2.0 * safe_gap), -jnp.inf)
    return jnp.where(gap >= 0.5 * v * duration, at_end, at_peak)


def period_interval(
    dev: Array,
    v: Array,
    duration: Array,
    box_lo: Array,
    box_hi: Array,
    alpha_max: Array,
    delta_max: Array,
) -> tuple[Array, Array]:
    """The exact feasible relative accelerations [lo, hi] of one period.

    A limb at deviation ``dev`` and relative rate ``v`` that holds the relative
    acceleration r (its acceleration minus the nominal's) for ``duration`` stays inside the
    band at every instant of the period (the parabola's peak included, not only at its
    end), and ends it able to stop inside the band braking at ``alpha_max`` (the braking
    condition). Every condition is monotone in r, so the set is an interval, intersected
    with the box [box_lo, box_hi] (the acceleration limit, relative to the nominal).

    Args:
        dev: (...) deviation at the period's start (rad).
        v: (...) relative rate at the period's start (rad/s).
        duration: () the period (s).
        box_lo: (...) lower end of the box on r (rad/s^2).
        box_hi: (...) upper end of the box on r (rad/s^2).
        alpha_max: () braking acceleration (rad/s^2).
        delta_max: () the band (rad).

    Returns:
        (lo, hi), each (...). lo > hi where no acceleration is feasible.
    """
    hi = jnp.minimum(box_hi, _band_upper(dev, v, duration, delta_max))
    lo = jnp.maximum(box_lo, -_band_upper(-dev, -v, duration, delta_max))
    # Braking at the period's end: the stop point of (dev + v T + r T^2/2, v + r T).
    brake_lo, brake_hi = _braking_interval(dev + v * duration, v, duration, alpha_max, delta_max)
    return jnp.maximum(lo, brake_lo), jnp.minimum(hi, brake_hi)


def _interval_or_push(dev, v, duration, box_lo, box_hi, alpha_max, delta_max):
    """:func:`period_interval`, or, where it is empty, the push back towards the band.

    The interval is empty only on the band's or the braking curve's edge (round-off) or
    from a state that cannot stop inside the band; there both ends are the acceleration
    that pushes back towards the band as hard as the box allows, on the side the limb would
    stop.
    """
    lo, hi = period_interval(dev, v, duration, box_lo, box_hi, alpha_max, delta_max)
    inward = jnp.clip(jnp.where(stopping_point(dev, v, alpha_max) < 0, lo, hi), box_lo, box_hi)
    empty = ~(lo <= hi)
    return jnp.where(empty, inward, lo), jnp.where(empty, inward, hi)


def filter_plan(
    dev0: Array,
    v0: Array,
    r: Array,
    duration: Array,
    box_lo: Array,
    box_hi: Array,
    alpha_max: Array,
    delta_max: Array,
    band_tolerance: float = 1e-6,
    ranges: tuple[Array, Array, Array, Array] | None = None,
) -> tuple[Array, Array, Array, Array]:
    """Make a plan of relative accelerations feasible, period by period (a safety filter).

    Period j's acceleration is clipped to that period's exact feasible interval
    (:func:`period_interval`) at the state the clipped plan reaches, so every plan that
    comes out satisfies the box, the band at every instant and the braking condition at
    every period's end; a plan that already does comes out unchanged. Where a period has
    no feasible acceleration (round-off on an edge, or a state that cannot stop inside the
    band), the limb pushes back towards the band as hard as the box allows.

    Args:
        dev0: (c,) the deviation now (rad).
        v0: (c,) the relative rate now (rad/s).
        r: (P, c) the plan's relative accelerations, one per period.
        duration: () the period (s).
        box_lo: (P, c) lower end of the box on r per period (-limit minus the nominal's).
        box_hi: (P, c) upper end (the limit minus the nominal's).
        alpha_max: () braking acceleration (rad/s^2).
        delta_max: () the band (rad).
        band_tolerance: slack (rad) for round-off in ``ok``.
        ranges: optional joint ranges, a second band every period keeps as well (about the
            range's fixed middle, not the nominal): ``(offset, rate, accel, half)``, the
            nominal angle minus the range's middle (P + 1, c) and the nominal rate (P + 1, c)
            at each period's start and the window's end, the nominal acceleration (P, c)
            of each period, and the range's half-width (c,).
            Where the two bands leave no acceleration, the range wins: the limb pushes back
            towards the band as far as the range allows.

    Returns:
        The feasible plan (P, c), the deviations and relative rates at each period's start
        (P, c) each, and () ``ok``: every period starts inside the band and the plan ends
        able to stop inside it (to ``band_tolerance``).
    """

    def period(carry, inputs):
        dev, v = carry
        r_j, lo_box, hi_box = inputs[:3]
        if ranges is not None:  # the range: the same band about its middle, absolute motion
            offset, rate, accel = inputs[3:]
            at, rel, half = dev + offset, v + rate, ranges[3]
            lo_r, hi_r = _interval_or_push(
                at, rel, duration, lo_box + accel, hi_box + accel, alpha_max, half
            )
            lo_r, hi_r = lo_r - accel, hi_r - accel
            lo_box, hi_box = jnp.maximum(lo_box, lo_r), jnp.minimum(hi_box, hi_r)
        lo, hi = _interval_or_push(dev, v, duration, lo_box, hi_box, alpha_max, delta_max)
        r_j = jnp.clip(r_j, lo, hi)
        if ranges is not None:  # where the two bands leave nothing, the range wins
            r_j = jnp.clip(r_j, lo_r, hi_r)
        nxt = (dev + v * duration + 0.5 * r_j * duration**2, v + r_j * duration)
        return nxt, (r_j, dev, v)

    inputs = (r, box_lo, box_hi)
    if ranges is not None:
        inputs += (ranges[0][:-1], ranges[1][:-1], ranges[2])
    (dev_end, v_end), (r, dev, v) = jax.lax.scan(period, (dev0, v0), inputs)
    inside = jnp.all(jnp.abs(dev) <= delta_max + band_tolerance)
    ok = inside & jnp.all(
        jnp.abs(stopping_point(dev_end, v_end, alpha_max)) <= delta_max + band_tolerance
    )
    if ranges is not None:
        offset, rate, _, half = ranges
        inside_range = jnp.all(jnp.abs(dev + offset[:-1]) <= half + band_tolerance)
        stop = stopping_point(dev_end + offset[-1], v_end + rate[-1], alpha_max)
        ok &= inside_range & jnp.all(jnp.abs(stop) <= half + band_tolerance)
    return r, dev, v, ok

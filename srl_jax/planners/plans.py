r"""Time-varying plans over a receding horizon, parameterised by knots.

A plan is K knot values z (K, c) of the compensating limbs' relative accelerations (their
accelerations minus the nominal's), on a grid of one knot every ``knot_periods`` control
periods. The grid is fixed in time, not to the current step: knot i sits ``i knot_periods
- phase`` periods from now, where ``phase`` (0 <= phase < knot_periods) counts the periods
since knot 0. Shifting a plan by one period (:func:`shift`) therefore leaves the
trajectory it describes unchanged: the same spline, one period of it spent; when the
first knot is passed, it is dropped and the last one repeated. So a warm start is exact.

The acceleration of period j of the window (held over the period, as the layer applies it)
is the spline's value at the period's start (as hydrax's spline controllers interpolate
knots):

* ``zoh``: zero-order hold, z_i on [i, i + 1) knot spacings;
* ``linear``: linear interpolation between neighbouring knots;
* ``cubic``: Catmull-Rom cubic through the knots (C^1, ends clamped).

Each is a linear map ``periods = B(phase) z`` with B (P, K) (:func:`interpolation_matrix`),
tabulated for every phase once, at trace time (:func:`interpolation_tables`).
"""

from __future__ import annotations

from typing import Literal

import jax.numpy as jnp
import numpy as np
from jax import Array

from srl_jax.core.checks import InputError

__all__ = [
    "INTERPOLATIONS",
    "Interpolation",
    "interpolation_matrix",
    "interpolation_tables",
    "n_knots",
    "shift",
]

Interpolation = Literal["zoh", "linear", "cubic"]
INTERPOLATIONS: tuple[str, ...] = ("zoh", "linear", "cubic")


def n_knots(periods: int, knot_periods: int) -> int:
    """Knots a window of ``periods`` needs at any phase (the cubic's neighbours included)."""
    return (periods - 1 + knot_periods - 1) // knot_periods + 4


def _weights(u: np.ndarray, k: int, interpolation: str) -> np.ndarray:
    """(P, K) weights of the knots at fractional knot positions u (P,)."""
    i = np.floor(u).astype(int)
    f = (u - i)[:, None]
    cols = np.arange(k)

    def at(offset: int) -> np.ndarray:
        return (np.clip(i + offset, 0, k - 1)[:, None] == cols).astype(float)

    if interpolation == "zoh":
        return at(0)
    if interpolation == "linear":
        return (1.0 - f) * at(0) + f * at(1)
    if interpolation == "cubic":
        # Catmull-Rom: p(f) = sum_m w_m(f) z_{i+m}, m = -1..2.
        f2, f3 = f * f, f * f * f
        return (
            (-0.5 * f3 + f2 - 0.5 * f) * at(-1)
            + (1.5 * f3 - 2.5 * f2 + 1.0) * at(0)
            + (-1.5 * f3 + 2.0 * f2 + 0.5 * f) * at(1)
            + (0.5 * f3 - 0.5 * f2) * at(2)
        )
    raise InputError(
        f"interpolation: value {interpolation!r} is not allowed; allowed: "
        f"{', '.join(INTERPOLATIONS)}"
    )


def interpolation_matrix(
    periods: int, knot_periods: int, k: int, phase: int, interpolation: str
) -> np.ndarray:
    """B (P, K): the per-period accelerations of a window are B @ z (NumPy, static).

    Args:
        periods: P, the window's control periods.
        knot_periods: control periods between knots.
        k: K, the plan's knots.
        phase: periods since knot 1 (0 <= phase < knot_periods).
        interpolation: ``zoh``, ``linear`` or ``cubic``.
    """
    u = (np.arange(periods) + phase) / knot_periods + 1.0  # knot 0 is one spacing behind
    return _weights(u, k, interpolation)


def interpolation_tables(
    periods: int, knot_periods: int, k: int, interpolation: str
) -> tuple[np.ndarray, np.ndarray]:
    """B and its pseudo-inverse for every phase: (knot_periods, P, K) and (knot_periods, K, P).

    ``pinv[phase] @ r`` is the least-squares knots of per-period accelerations r; it gives
    back z for r = B z (the knots a window can see).
    """
    b = np.stack(
        [
            interpolation_matrix(periods, knot_periods, k, ph, interpolation)
            for ph in range(knot_periods)
        ]
    )
    return b, np.linalg.pinv(b)


def shift(z: Array, phase: Array, knot_periods: int) -> tuple[Array, Array]:
    """The plan one period later: (z, phase + 1), or the knots moved on by one.

    The trajectory the plan describes is unchanged (the last knot is repeated at the end).
    """
    nxt = phase + 1
    passed = nxt >= knot_periods
    moved = jnp.concatenate([z[1:], z[-1:]], axis=0)
    return jnp.where(passed, moved, z), jnp.where(passed, 0, nxt)

"""Input checks shared by every entry point: errors, physical ranges, seeds, dtypes.

One table (:data:`QUANTITIES`) says, for each physical quantity a user types, its unit and
the range that is physically meaningful; the config (degrees, percent), the sweep spec and
the Python API (radians) all check against it, so a value in the wrong unit is refused with
the same one-line message wherever it enters:

    theta0: 40 rad is outside [-pi, pi] rad; the API takes radians (degrees belong in a config)

A value that is legal but suspicious (a limb of 0.8 % of body mass, a band of 0.35 deg)
gives one :class:`SuspiciousValueWarning`, once per message.
"""

from __future__ import annotations

import math
import operator
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ModelError",
    "ConfigError",
    "InputError",
    "InputTypeError",
    "QUANTITIES",
    "Quantity",
    "SuspiciousValueWarning",
    "check_dtype",
    "check_quantity",
    "prng_key",
    "quantity_problem",
    "warn_if_suspicious",
]


class InputError(ValueError):
    """Something the user gave is wrong: a value, an argument, an option or a path.

    The CLI exits 2 on it (one line on stderr); a failure while running exits 1.
    """


class InputTypeError(InputError, TypeError):
    """An argument of the wrong kind (a list where a config is expected, a float seed)."""


class ConfigError(InputError):
    """A config value is missing, misspelt, of the wrong type or out of range."""


class SuspiciousValueWarning(UserWarning):
    """A legal value that is probably a mistake (a fraction for a percent, radians for deg)."""


class LimitsWarning(UserWarning):
    """A planner that cannot promise to keep a model's actuator limits over the episode."""


@dataclass(frozen=True)
class Quantity:
    """A physical quantity's unit, its meaningful range, and how it is commonly mistaken.

    Attributes:
        unit: the unit the value is in (``deg``, ``rad/s``, ``%BM``, ...).
        low, high: the allowed range.
        low_open: whether ``low`` itself is excluded (a mass of 0 is not a mass).
        hint: what the message adds (the usual mistake).
        suspicious_below: a legal value below this gets a warning (with ``suspicious_hint``).
        suspicious_hint: what that warning says.
        shown: how the range is printed (e.g. ``[-pi, pi]``), default from low and high.
    """

    unit: str
    low: float
    high: float
    low_open: bool = False
    hint: str = ""
    suspicious_below: float | None = None
    suspicious_hint: str = ""
    shown: str = ""

    def range_text(self) -> str:
        """The allowed range as the messages print it, e.g. ``(0, 100] kg``."""
        if self.shown:
            return self.shown
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}] {self.unit}"


_API = "the API takes radians (degrees belong in a config)"
QUANTITIES: dict[str, Quantity] = {
    "angle_deg": Quantity("deg", -180.0, 180.0, hint="a hinge angle, in degrees"),
    "angle_rad": Quantity("rad", -math.pi, math.pi, hint=_API, shown="[-pi, pi] rad"),
    "rate_deg_s": Quantity("deg/s", -360.0, 360.0, hint="at most one turn per second"),
    "rate_rad_s": Quantity(
        "rad/s",
        -2 * math.pi,
        2 * math.pi,
        hint=_API + "; at most one turn per second",
        shown="[-2 pi, 2 pi] rad/s",
    ),
    "mass_percent_bm": Quantity(
        "%BM",
        0.5,
        50.0,
        hint="a percent of body mass: 10 means 10 %, not 0.1",
        suspicious_below=1.0,
        suspicious_hint="a limb under 1 % of body mass; was a fraction given for a percent?",
    ),
    "mass_kg": Quantity("kg", 0.0, 100.0, low_open=True, hint="one limb's mass"),
    "control_period_s": Quantity(
        "s",
        0.0,
        0.1,
        low_open=True,
        hint="a control period (the paper's is 0.01 s); was a duration or milliseconds given?",
        shown="(0, 0.1] s",
    ),
    "alpha_max_deg_s2": Quantity(
        "deg/s^2",
        0.0,
        10_000.0,
        low_open=True,
        hint="an acceleration limit in deg/s^2",
        suspicious_below=1.0,
        suspicious_hint="an acceleration limit under 1 deg/s^2; were rad/s^2 given?",
    ),
    "delta_max_deg": Quantity(
        "deg",
        0.0,
        180.0,
        low_open=True,
        hint="a deviation band in degrees",
        suspicious_below=1.0,
        suspicious_hint="a band under 1 deg; were radians given?",
    ),
    "target_deg": Quantity("deg", -180.0, 180.0, hint="the disturbing limb's target angle"),
    "duration_s": Quantity("s", 0.0, 60.0, low_open=True, hint="the disturbing motion's time"),
    "gravity_m_s2": Quantity(
        "m/s^2", 0.0, 20.0, hint="the norm of g (9.81 on Earth); were ft/s^2 or cm/s^2 given?"
    ),
}


def quantity_problem(quantity: str, value) -> str | None:
    """What is wrong with ``value`` (a number or array) as this quantity, or None."""
    q = QUANTITIES[quantity]
    x = np.asarray(value, dtype=float)
    below = operator.le if q.low_open else operator.lt
    bad = below(x, q.low) | (x > q.high) | ~np.isfinite(x)
    if not np.any(bad):
        return None
    worst = float(x[bad].flat[0])
    return f"{worst:g} {q.unit} is outside the allowed {q.range_text()}" + (
        f"; {q.hint}" if q.hint else ""
    )


def check_quantity(quantity: str, name: str, value) -> None:
    """Raise :class:`InputError` if any of ``value`` lies outside the quantity's range.

    A legal value below the quantity's ``suspicious_below`` warns once
    (:class:`SuspiciousValueWarning`).

    Args:
        quantity: a key of :data:`QUANTITIES`.
        name: the field or argument, as the message names it.
        value: a number or an array of numbers.
    """
    problem = quantity_problem(quantity, value)
    if problem is not None:
        raise InputError(f"{name}: {problem}")
    warn_if_suspicious(quantity, name, value)


def warn_if_suspicious(quantity: str, name: str, value) -> None:
    """One :class:`SuspiciousValueWarning` (per message) for a legal but unlikely value."""
    q = QUANTITIES[quantity]
    x = np.asarray(value, dtype=float)
    if q.suspicious_below is not None and np.any(x < q.suspicious_below):
        warnings.warn(
            f"{name}: {float(np.min(x)):g} {q.unit}: {q.suspicious_hint}",
            SuspiciousValueWarning,
            stacklevel=3,
        )


_FLOATS = ("float32", "float64")


def check_dtype(dtype, name: str = "dtype"):
    """The float dtype to compute in, refusing what cannot hold the band.

    None is JAX's default float, resolved here: a call that names the default shares its
    compilations with one that leaves it out.

    bfloat16 and float16 carry 8 and 11 bits: a deviation band of 20 deg on an angle of
    90 deg is below their resolution, and the limbs leave it. float64 needs
    ``jax_enable_x64`` (else JAX silently computes in float32).
    """
    import jax
    import jax.numpy as jnp

    if dtype is None:  # resolved now, so that None and the default named share compilations
        return jnp.dtype(jnp.result_type(float))
    try:
        resolved = np.dtype(dtype)
    except TypeError:
        raise InputTypeError(
            f"{name}: {dtype!r} is not a dtype; allowed: float32, float64 (or None)"
        ) from None
    if resolved.name not in _FLOATS:
        raise InputError(
            f"{name}: {resolved.name} is not allowed; allowed: float32, float64"
            + (
                " (a 16-bit float cannot resolve the deviation band: the limbs leave it)"
                if resolved.kind == "f" or resolved.name == "bfloat16"
                else ""
            )
        )
    if resolved.name == "float64" and not jax.config.jax_enable_x64:
        raise InputError(
            f"{name}: float64 needs 64-bit JAX: jax.config.update('jax_enable_x64', True) "
            "first (the CLI: --precision float64); without it JAX computes in float32"
        )
    return jnp.dtype(resolved)


_SEED_LIMIT = 2**64


def prng_key(seed, name: str = "seed"):
    """The PRNG key of a non-negative integer seed below 2^64; distinct seeds, distinct keys.

    Seeds below 2^32 give ``jax.random.key(seed)`` (results of earlier versions are kept);
    a larger seed folds its upper 32 bits in, so it never aliases a small one (with 64-bit
    JAX off, ``jax.random.key(2**32)`` would equal ``key(0)``).
    """
    import jax

    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise InputTypeError(
            f"{name}: {seed!r} ({type(seed).__name__}) is not allowed; allowed: an integer "
            "in [0, 2^64)"
        )
    seed = int(seed)
    if not 0 <= seed < _SEED_LIMIT:
        raise InputError(f"{name}: {seed} is outside [0, 2^64); allowed: a non-negative integer")
    key = jax.random.key(seed & 0xFFFFFFFF)
    if seed >> 32:
        key = jax.random.fold_in(key, seed >> 32)
    return key


class ModelError(ValueError):
    """A model that cannot be used as given (the message says why)."""

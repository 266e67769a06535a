"""The config schema's building blocks: strict field types, the strict base model, one-line errors.

Every field of the schema (:mod:`srl_jax.setup.sections`, :mod:`srl_jax.setup.config`) is
a strict, finite float of a known range or a literal; a bad value anywhere becomes one line
that names the file, the field, the value and what is allowed
(:func:`format_validation_error`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Literal

import pydantic
from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from srl_jax.core.checks import (
    ConfigError,
    quantity_problem,
)

__all__ = ["UNIT_TOLERANCE", "RangeError", "StrictModel", "format_validation_error", "ranged"]


class RangeError(ValueError):
    """A value outside its quantity's range; the message names unit and range itself."""


def ranged(quantity: str):
    """A strict float checked against :data:`srl_jax.core.checks.QUANTITIES` (unit in message)."""

    def check(value: float) -> float:
        problem = quantity_problem(quantity, value)
        if problem is not None:
            raise RangeError(problem)
        return value

    return Annotated[float, Field(strict=True, allow_inf_nan=False), AfterValidator(check)]


Real = Annotated[float, Field(strict=True, allow_inf_nan=False)]
PositiveReal = Annotated[float, Field(strict=True, gt=0, allow_inf_nan=False)]
NonNegativeReal = Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(strict=True, gt=0, le=1, allow_inf_nan=False)]
Vector3 = tuple[Real, Real, Real]
Length = Annotated[float, Field(strict=True, gt=0, le=10.0, allow_inf_nan=False)]
AccelLimit = Annotated[float, Field(strict=True, gt=0, le=1e6, allow_inf_nan=False)]
BandLimit = Annotated[float, Field(strict=True, gt=0, le=180, allow_inf_nan=False)]
Coordinate = Annotated[float, Field(strict=True, ge=-10.0, le=10.0, allow_inf_nan=False)]
Mount = Literal["upper_right", "upper_left", "lower_right", "lower_left"]
BodyQuantity = Literal[
    "body_mass",
    "stature",
    "thumb_tip_reach",
    "acromial_height",
    "iliocristale_height",
    "biacromial_breadth",
    "hip_breadth",
    "chest_depth",
]
UNIT_TOLERANCE = 1e-6


class StrictModel(BaseModel):
    """Frozen, no unknown fields, and validated however it is made.

    ``model_copy(update=...)`` validates the result (pydantic's own skips validation), and
    nested models are revalidated when the outer one is (``revalidate_instances``), so a
    config changed through either is checked like one read from a file.
    """

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, revalidate_instances="always"
    )

    def model_copy(self, *, update: Mapping | None = None, deep: bool = False):
        """A copy; with ``update``, validated (a bad value raises :class:`ConfigError`)."""
        if not update:
            return super().model_copy(deep=deep)
        source = getattr(self, "source", "<model_copy>")
        data = {**self.model_dump(), **dict(update)}
        try:
            return type(self).model_validate(data)
        except pydantic.ValidationError as error:
            raise ConfigError(format_validation_error(source, error)) from None


_UNION_TAGS = ("constrained-", "literal[", "function-", "tuple[", "dict[", "list[")
_TYPE_TAGS = {"float", "int", "str", "bool", "none", "tuple", "literal", "dict", "list"}


def _location(loc: tuple) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item in _TYPE_TAGS or str(item).startswith(_UNION_TAGS):
            continue  # pydantic's names for the members of a union, not fields
        else:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts) or "<top level>"


def format_validation_error(source: str, error: pydantic.ValidationError) -> str:
    """One line: ``FILE: FIELD: value V is not allowed: WHAT IS ALLOWED`` per bad field."""
    by_field: dict[str, list[dict]] = {}
    items = error.errors(include_url=False)
    for item in items:
        # A list whose bad items were dropped is then also too short "after validation":
        # the items' own errors say what is wrong.
        inner = any(
            len(i["loc"]) > len(item["loc"]) and i["loc"][: len(item["loc"])] == item["loc"]
            for i in items
        )
        if item["type"] == "too_short" and inner:
            continue
        by_field.setdefault(_location(item["loc"]), []).append(item)
    lines = []
    for where, items in by_field.items():
        first = items[0]
        ranged = [i for i in items if isinstance(i.get("ctx", {}).get("error"), RangeError)]
        if ranged:  # the message names the value, its unit and the range
            lines.append(f"{source}: {where}: {ranged[0]['ctx']['error']}")
        elif first["type"] == "missing":
            lines.append(f"{source}: {where}: missing (a required field)")
        elif first["type"] == "extra_forbidden":
            lines.append(
                f"{source}: {where}: unknown field (misspelt?) with value {first['input']!r}"
            )
        else:
            allowed = " or ".join(
                dict.fromkeys(
                    i["msg"].removeprefix("Value error, ").removeprefix("Input should be ")
                    for i in items
                )
            )
            if isinstance(first["input"], dict):  # a check across fields names them itself
                lines.append(f"{source}: {where}: {allowed}")
            else:
                lines.append(
                    f"{source}: {where}: value {first['input']!r} is not allowed; allowed: "
                    f"{allowed}"
                )
    return "; ".join(lines)

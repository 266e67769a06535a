"""Anthropometry: the shipped ANSUR II percentile table, and the body quantities it gives.

The table (`srl_jax/data/ansur2_male_percentiles.csv`, source in `srl_jax/data/README.md`)
holds the 5th, 50th and 95th percentiles of the ANSUR II male survey in SI units. This module
is an edge: it reads a file and returns plain floats; the core never sees it.
"""

from __future__ import annotations

import csv
import functools
from importlib import resources
from typing import NamedTuple

from srl_jax.core.checks import InputError

__all__ = [
    "Body",
    "PERCENTILES",
    "SUBJECTS",
    "body_from_table",
    "body_of_subject",
    "n_subjects",
    "percentile_table",
    "subject_table",
]

PERCENTILES = (5, 50, 95)


class Body(NamedTuple):
    """The human quantities the system is built from (SI units: kg, m).

    Attributes:
        body_mass: body mass BM (kg).
        stature: standing height (m).
        thumb_tip_reach: thumb-tip reach, the default limb length (m).
        acromial_height: shoulder (acromion) height above the floor (m).
        iliocristale_height: iliac crest height above the floor (m).
        biacromial_breadth: shoulder breadth (m).
        hip_breadth: standing hip breadth (m).
        chest_depth: chest depth (m), used for pictures only.
    """

    body_mass: float
    stature: float
    thumb_tip_reach: float
    acromial_height: float
    iliocristale_height: float
    biacromial_breadth: float
    hip_breadth: float
    chest_depth: float


_COLUMNS = {
    "body_mass": "weightkg",
    "stature": "stature",
    "thumb_tip_reach": "thumbtipreach",
    "acromial_height": "acromialheight",
    "iliocristale_height": "iliocristaleheight",
    "biacromial_breadth": "biacromialbreadth",
    "hip_breadth": "hipbreadth",
    "chest_depth": "chestdepth",
}


@functools.cache
def percentile_table() -> dict[str, dict[int, float]]:
    """The shipped table as ``{column: {percentile: value}}`` in SI units."""
    text = resources.files("srl_jax").joinpath("data/ansur2_male_percentiles.csv").read_text()
    rows = csv.DictReader(text.splitlines())
    return {row["column"]: {p: float(row[f"p{p:02d}"]) for p in PERCENTILES} for row in rows}


def body_from_table(percentile: int) -> Body:
    """The ANSUR II male body at one of the tabulated percentiles (5, 50 or 95).

    Every quantity is taken at the same percentile, as the paper does with NASA-STD-3000.
    """
    if percentile not in PERCENTILES:
        raise InputError(f"percentile {percentile!r} is not tabulated; allowed: {PERCENTILES}")
    table = percentile_table()
    return Body(**{name: table[col][percentile] for name, col in _COLUMNS.items()})


SUBJECTS = "ansur2_male"
"""The shipped population: every man of the ANSUR II survey (4,082 subjects)."""


@functools.cache
def subject_table() -> dict[str, tuple[float, ...]]:
    """The shipped subjects (`srl_jax/data/ansur2_male_subjects.csv`) as columns, SI units.

    One row per ANSUR II man, in the public file's order (``subject`` 0..4081; the
    survey's ``subject_id``); the columns of :class:`Body`.
    """
    text = resources.files("srl_jax").joinpath("data/ansur2_male_subjects.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    out = {name: tuple(float(row[name]) for row in rows) for name in Body._fields}
    out["subject_id"] = tuple(int(row["subject_id"]) for row in rows)
    return out


def n_subjects() -> int:
    """How many subjects the shipped population has."""
    return len(subject_table()["body_mass"])


def body_of_subject(subject: int) -> Body:
    """The body of one ANSUR II man (``subject``: his row, 0..n_subjects() - 1)."""
    table = subject_table()
    if not 0 <= subject < n_subjects():
        raise InputError(f"subject {subject!r} is not allowed; allowed: 0..{n_subjects() - 1}")
    return Body(**{name: table[name][subject] for name in Body._fields})

"""The wearer's segments from de Leva (1996), scaled to the body (issue 28).

The shipped table (``srl_jax/data/de_leva_1996_male.csv``, its source in the data README)
gives each segment's mass fraction, centre of mass along it and length for de Leva's
reference men (stature 1.741 m). The wearer's lengths are those times stature / 1.741 m,
stacked upright from the floor: the ankle (lateral malleolus) at 0.039 stature (Drillis,
Contini and Bluestein 1964), the shank and the thigh up to the hip joint centres, the
lower, middle and upper trunk up to the suprasternale, the head down from the vertex
(stature), the arms hanging from the shoulders at the acromial height. Every centre of
mass is on the body's vertical line through T10 (x = 0 in H), the arms at +-half the
biacromial breadth, the legs at +-a quarter of the hip breadth. The base of support is a
rectangle of the foot's length by the stance width, centred below the wearer's own
upright centre of mass.
"""

from __future__ import annotations

import csv
import math
from importlib import resources

import jax.numpy as jnp
import numpy as np

from srl_jax.physics.balance import BodyModel

__all__ = ["DE_LEVA_STATURE_M", "body_model", "segment_table"]

DE_LEVA_STATURE_M = 1.741
"""The mean stature of de Leva's (1996) reference men (m)."""

ANKLE_HEIGHT_FRACTION = 0.039
"""The ankle's height as a fraction of stature (Drillis, Contini and Bluestein 1964)."""


def segment_table() -> list[dict]:
    """The shipped de Leva (1996) male segment table, one dict per segment."""
    text = resources.files("srl_jax.data").joinpath("de_leva_1996_male.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    for row in rows:
        for key in ("count", "mass_fraction", "com_fraction", "length_m"):
            row[key] = float(row[key])
    return rows


def body_model(
    body,
    t10_height: float,
    pivot,
    *,
    stance_width: float | None = None,
    foot_length: float | None = None,
    margin_threshold: float = 0.05,
    dtype=None,
) -> BodyModel:
    """The :class:`~srl_jax.physics.balance.BodyModel` of a body (an anthropometry ``Body``).

    Args:
        body: the wearer (``srl_jax.setup.anthropometry.Body``).
        t10_height: T10's height above the floor (m): the world's origin.
        pivot: the trunk's pivot in H (m, L5/S1 by default): the split and ``lumbar_total``'s
            point.
        stance_width: the feet's outer width (m; default the hip breadth).
        foot_length: (m; default de Leva's foot, scaled).
        margin_threshold: the margin of stability counted as near the edge (m).
        dtype: array dtype.
    """
    seg = {row["segment"]: row for row in segment_table()}
    k = body.stature / DE_LEVA_STATURE_M

    def length(name):
        return seg[name]["length_m"] * k

    ankle = ANKLE_HEIGHT_FRACTION * body.stature
    knee = ankle + length("shank")
    hip = knee + length("thigh")
    navel = hip + length("lower_trunk")
    xiphion = navel + length("middle_trunk")
    sternum = xiphion + length("upper_trunk")
    shoulder = body.acromial_height
    elbow, wrist = (
        shoulder - length("upper_arm"),
        shoulder - length("upper_arm") - length("forearm"),
    )
    # (segment, centre-of-mass height above the floor, y offsets)
    arms = (body.biacromial_breadth / 2, -body.biacromial_breadth / 2)
    legs = (body.hip_breadth / 4, -body.hip_breadth / 4)
    places = {
        "head": (body.stature - seg["head"]["com_fraction"] * length("head"), (0.0,)),
        "upper_trunk": (
            sternum - seg["upper_trunk"]["com_fraction"] * length("upper_trunk"),
            (0.0,),
        ),
        "middle_trunk": (
            xiphion - seg["middle_trunk"]["com_fraction"] * length("middle_trunk"),
            (0.0,),
        ),
        "lower_trunk": (navel - seg["lower_trunk"]["com_fraction"] * length("lower_trunk"), (0.0,)),
        "upper_arm": (shoulder - seg["upper_arm"]["com_fraction"] * length("upper_arm"), arms),
        "forearm": (elbow - seg["forearm"]["com_fraction"] * length("forearm"), arms),
        "hand": (wrist - seg["hand"]["com_fraction"] * length("hand"), arms),
        "thigh": (hip - seg["thigh"]["com_fraction"] * length("thigh"), legs),
        "shank": (knee - seg["shank"]["com_fraction"] * length("shank"), legs),
        "foot": (ankle / 2, legs),
    }
    foot = foot_length if foot_length is not None else length("foot")
    upper, lower = ([], []), ([], [])
    for name, (height, ys) in places.items():
        part = upper if seg[name]["part"] == "upper" else lower
        x = (seg["foot"]["com_fraction"] - 0.5) * foot if name == "foot" else 0.0
        for y in ys:
            part[0].append((x, y, height - t10_height))
            part[1].append(seg[name]["mass_fraction"] * body.body_mass)
    total = sum(upper[1]) + sum(lower[1])
    if not math.isclose(total, body.body_mass, rel_tol=1e-3):
        raise ValueError(f"de Leva's mass fractions sum to {total / body.body_mass:.4f}, not 1")
    points = np.asarray(upper[0] + lower[0])
    masses = np.asarray(upper[1] + lower[1])
    center = (masses @ points)[:2] / masses.sum()  # below the wearer's own centre of mass
    width = stance_width if stance_width is not None else body.hip_breadth

    def array(x):
        return jnp.asarray(x, dtype=dtype)

    return BodyModel(
        upper_point=array(upper[0]),
        upper_mass=array(upper[1]),
        lower_point=array(lower[0]),
        lower_mass=array(lower[1]),
        support_center=array(center),
        support_half=array([foot / 2, width / 2]),
        floor=array(-t10_height),
        pivot=array(pivot),
        margin_threshold=array(margin_threshold),
    )

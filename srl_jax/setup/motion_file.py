"""A recorded trunk motion: a CSV of ``t_s, flexion_deg, lateral_deg, axial_deg`` (issue 28).

Read at the edge, checked line by line; the config refuses a file with one line
(:meth:`srl_jax.setup.config.Config._check_wearer`), and the build resamples it to the
control period (:mod:`srl_jax.setup.build`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from srl_jax.setup.sections import TRUNK_RANGES_DEG

__all__ = ["COLUMNS", "motion_path", "read_motion_file"]

COLUMNS = ("t_s", "flexion_deg", "lateral_deg", "axial_deg")
"""The header of a recorded motion's CSV."""


def motion_path(config, motion=None) -> Path:
    """The path of a recorded motion (relative to the config file's folder).

    ``motion``: a :class:`~srl_jax.setup.sections.MotionConfig` (default: the config's).
    """
    path = Path((motion or config.wearer.motion).file)
    if not path.is_absolute() and config.source != "<string>":
        path = Path(config.source).parent / path
    return path


def read_motion_file(path: Path, planner) -> tuple[np.ndarray, np.ndarray]:
    """(t (K,), angles (K, 3)) in s and rad of a recorded motion, checked.

    ``planner``: the config's planner settings (the episode the recording must cover).

    Raises:
        ValueError: one line naming the file: a missing file or column, a value that is
            not a finite number, times that do not increase, an angle beyond
            :data:`~srl_jax.setup.sections.TRUNK_RANGES_DEG`, or a recording that does not
            cover the episode.
    """
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as error:
        raise ValueError(f"{path}: cannot be read ({error.strerror})") from None
    header = tuple(x.strip() for x in rows[0]) if rows else ()
    if header != COLUMNS:
        raise ValueError(
            f"{path}: header {list(header)} is not allowed; allowed: {', '.join(COLUMNS)}"
        )
    values: list[list[float]] = []
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        try:
            numbers = [float(x) for x in row]
        except ValueError:
            raise ValueError(
                f"{path}: line {line}: {row} is not allowed; allowed: 4 numbers"
            ) from None
        if len(numbers) != 4 or not all(math.isfinite(x) for x in numbers):
            raise ValueError(
                f"{path}: line {line}: {row} is not allowed; allowed: 4 finite numbers"
            )
        if values and numbers[0] <= values[-1][0]:
            raise ValueError(
                f"{path}: line {line}: time {numbers[0]:g} s is not allowed; allowed: times "
                f"that increase (the line before is at {values[-1][0]:g} s)"
            )
        for (axis, (low, high)), x in zip(TRUNK_RANGES_DEG.items(), numbers[1:], strict=True):
            if not low <= x <= high:
                raise ValueError(
                    f"{path}: line {line}: {axis} {x:g} deg is not allowed; allowed: "
                    f"{low:g} to {high:g} deg (physiological range)"
                )
        values.append(numbers)
    last = (planner.n_steps - 1) * planner.control_period_s
    if len(values) < 2 or values[0][0] > 0 or values[-1][0] < last - 1e-9:
        span = f"{values[0][0]:g} to {values[-1][0]:g} s" if values else "no samples"
        raise ValueError(
            f"{path}: it covers {span}; allowed: a recording from 0 s to at least the "
            f"episode's last step, {last:g} s"
        )
    table = np.asarray(values)
    return table[:, 0], np.deg2rad(table[:, 1:])

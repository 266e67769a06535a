"""A sweep's spec: the axes, their values and ranges, validated against the base config.

See :mod:`srl_jax.app.sweeps` for what a sweep runs and writes.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Literal

import pydantic
from pydantic import Field, model_validator

from srl_jax.core.checks import quantity_problem
from srl_jax.setup.anthropometry import n_subjects
from srl_jax.setup.config import (
    Config,
    ConfigError,
    StrictModel,
    format_validation_error,
    load_config,
)
from srl_jax.setup.sections import MotionConfig, SensingConfig
from srl_jax.setup.yaml_file import read_yaml

__all__ = ["SCALAR_AXES", "TRUNK_AXES", "AxisSpec", "SweepSpec", "check_axes", "load_sweep"]


SCALAR_AXES = (
    "mass_percent_bm",
    "com_fraction",
    "alpha_max_deg_s2",
    "delta_max_deg",
    "body_percentile",
    "seed",
    "payload_mass_kg",
    "payload_pick_s",
    "contact_force_n",
    "bend_flexion_deg",
    "bend_lateral_deg",
    "bend_axial_deg",
    "bend_start_s",
    "bend_duration_s",
    "imu_noise_deg",
    "imu_noise_deg_s",
    "imu_latency_steps",
)
TRUNK_AXES = {
    "bend_flexion_deg": "flexion_deg",
    "bend_lateral_deg": "lateral_deg",
    "bend_axial_deg": "axial_deg",
    "bend_start_s": "start_s",
    "bend_duration_s": "duration_s",
    "imu_noise_deg": "noise_deg",
    "imu_noise_deg_s": "noise_deg_s",
    "imu_latency_steps": "latency_steps",
}
"""The axes of a moving wearer (issue 28) -> their field of ``wearer.motion`` (a ``bend``)
or ``wearer.sensing`` (a sensed future): the bend's angles and times, the IMU's noise and
latency."""
LOAD_AXES = {
    "payload_mass_kg": "payloads",
    "payload_pick_s": "payloads",
    "contact_force_n": "contacts",
}
"""The axes of the loads in the limbs' hands: every payload's mass (kg) or pick time (s),
every contact force's magnitude (N, its direction kept); each needs its config section."""


class AxisSpec(StrictModel):
    """One swept quantity: explicit ``values`` (grid, or random choice) or ``[low, high]``.

    The ``compensating`` axis takes lists of limb names as its values, ``case`` case labels,
    and ``subject`` a ``population`` (or subjects' rows as ``values``).
    """

    values: (
        tuple[Annotated[float, Field(strict=True)], ...]
        | tuple[tuple[Annotated[str, Field(min_length=1)], ...], ...]
        | tuple[Annotated[str, Field(min_length=1)], ...]
        | None
    ) = None
    low: Annotated[float, Field(strict=True)] | None = None
    high: Annotated[float, Field(strict=True)] | None = None
    population: Literal["ansur2_male"] | None = None
    count: Annotated[int, Field(strict=True, ge=1)] | None = None

    @property
    def size(self) -> int:
        """How many values a grid takes from this axis."""
        if self.population is not None:
            return self.count or n_subjects()
        return len(self.values)

    @model_validator(mode="after")
    def _check(self) -> AxisSpec:
        if self.population is not None:
            if self.values is not None or self.low is not None or self.high is not None:
                raise ValueError("give either 'population' or 'values'/'low'/'high', not both")

            if self.count is not None and self.count > n_subjects():
                raise ValueError(f"count {self.count} exceeds the {n_subjects()} subjects")
            return self
        if self.count is not None:
            raise ValueError("'count' is for a 'population' (a sample of its subjects)")
        if self.values is None and (self.low is None or self.high is None):
            raise ValueError("give 'values', or both 'low' and 'high'")
        if self.values is not None and (self.low is not None or self.high is not None):
            raise ValueError("give either 'values' or 'low'/'high', not both")
        if self.values is not None and len(self.values) == 0:
            raise ValueError("'values' must not be empty")
        if self.low is not None and not self.low <= self.high:
            raise ValueError(f"low {self.low} must not exceed high {self.high}")
        return self


MAX_EPISODES = 10**9
"""The most episodes one sweep may hold."""


MAX_SERIES_VALUES = 10**9
"""The most time-series values (episodes x steps) a sweep with ``time_series`` may write."""


class SweepSpec(StrictModel):
    """A sweep: the base config, the mode, the axes, and how to run it."""

    config: str = "configs/paper.yaml"
    base_case: str | None = None
    mode: Literal["grid", "random"] = "random"
    episodes: Annotated[int, Field(strict=True, ge=1, le=MAX_EPISODES)] | None = None
    seed: Annotated[int, Field(strict=True, ge=0, le=2**32 - 1)] = 0
    chunk_size: Annotated[int, Field(strict=True, ge=1, le=10**7)] = 1024
    batch: Annotated[int, Field(strict=True, ge=1, le=10**6)] = 64
    time_series: bool = False
    axes: dict[str, AxisSpec]
    source: str = "<string>"

    @model_validator(mode="after")
    def _check(self) -> SweepSpec:
        if self.mode == "random" and self.episodes is None:
            raise ValueError("mode 'random' needs 'episodes'")
        if self.mode == "grid":
            if self.episodes is not None:
                raise ValueError("mode 'grid' takes no 'episodes' (it is the grid's size)")
            bad = [k for k, a in self.axes.items() if a.values is None and a.population is None]
            if bad:
                raise ValueError(f"mode 'grid' needs 'values' on every axis, not on {bad}")
            if self.n_episodes > MAX_EPISODES:
                raise ValueError(
                    f"the grid has {self.n_episodes:.3g} episodes; allowed: <= {MAX_EPISODES:.0e}"
                )
        return self

    @property
    def n_episodes(self) -> int:
        """How many episodes the sweep has."""
        if self.mode == "random":
            return self.episodes
        return math.prod(a.size for a in self.axes.values())

    def dump(self, exclude: set[str]) -> dict:
        """The spec's fields, leaving out the axes' unset ``population``.

        So a spec written before the subject axis existed keeps its fingerprint.
        """
        data = self.model_dump(exclude=exclude)
        for axis in data.get("axes", {}).values():
            if axis.get("population") is None:
                axis.pop("population", None)
        return data

    def fingerprint(self) -> str:
        """A hash of everything that determines the results (not the chunk size)."""
        data = self.dump(exclude={"chunk_size", "batch", "source"})
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


_AXIS_QUANTITIES = {
    "theta0_deg": "angle_deg",
    "omega0_deg_s": "rate_deg_s",
    "mass_percent_bm": "mass_percent_bm",
    "alpha_max_deg_s2": "alpha_max_deg_s2",
    "delta_max_deg": "delta_max_deg",
}
"""Each axis's quantity in :data:`srl_jax.core.checks.QUANTITIES` (its unit and range)."""


def _check_load_axis(spec: SweepSpec, config: Config, name: str, values) -> None:
    """A load axis needs its section in the config, and values its entries can take."""
    section = LOAD_AXES[name]
    entries = getattr(config, section)
    if not entries:
        raise ConfigError(
            f"{spec.source}: axes.{name}: not allowed: {config.source} has no '{section}'; "
            f"allowed: a base config with {section}"
        )
    if min(values) < 0:
        raise ConfigError(
            f"{spec.source}: axes.{name}: values {list(values)} are not allowed; allowed: >= 0"
        )
    if name == "payload_pick_s":
        episode_s = config.planner.n_steps * config.planner.control_period_s
        last = min([episode_s] + [p.place_s for p in entries if p.place_s is not None])
        if max(values) >= last:
            raise ConfigError(
                f"{spec.source}: axes.payload_pick_s: values {list(values)} are not allowed; "
                f"allowed: 0 to below {last:g} s (the episode's end, or a payload's place_s)"
            )
    if name == "contact_force_n" and any(not any(c.force_n) for c in entries):
        raise ConfigError(
            f"{spec.source}: axes.contact_force_n: not allowed with a zero force_n (no "
            "direction to scale); allowed: contacts with a non-zero force_n"
        )


def _check_trunk_axis(spec: SweepSpec, config: Config, name: str, values) -> None:
    """A bend axis needs a bend, an IMU axis a sensed future; values a config could hold."""
    field = TRUNK_AXES[name]
    motion, sensing = config.wearer.motion, config.wearer.sensing
    if name.startswith("bend_") and (motion is None or motion.kind != "bend"):
        raise ConfigError(
            f"{spec.source}: axes.{name}: not allowed: {config.source} has no wearer.motion "
            "of kind 'bend'; allowed: a base config whose trunk bends"
        )
    if name.startswith("imu_") and sensing.future == "known":
        raise ConfigError(
            f"{spec.source}: axes.{name}: not allowed: {config.source}'s planner knows the "
            "trunk's future (wearer.sensing.future 'known'); allowed: 'predicted' or 'still'"
        )
    section, model = (
        (motion, MotionConfig) if name.startswith("bend_") else (sensing, SensingConfig)
    )
    for value in (min(values), max(values)):
        number = int(value) if name == "imu_latency_steps" else float(value)
        if name == "imu_latency_steps" and number != value:
            raise ConfigError(
                f"{spec.source}: axes.{name}: values {list(values)} are not allowed; "
                "allowed: non-negative integers"
            )
        try:
            model.model_validate({**section.model_dump(), field: number})
        except pydantic.ValidationError as error:
            reason = error.errors()[0]["msg"]
            raise ConfigError(
                f"{spec.source}: axes.{name}: value {value:g} is not allowed: {reason}"
            ) from None
    if name == "bend_start_s":
        episode_s = config.planner.n_steps * config.planner.control_period_s
        if max(values) >= episode_s:
            raise ConfigError(
                f"{spec.source}: axes.bend_start_s: values {list(values)} are not allowed; "
                f"allowed: 0 to below {episode_s:g} s (the episode)"
            )


def check_axes(spec: SweepSpec, config: Config) -> None:
    """Refuse, with one line naming the axis, a spec's axes the base config cannot take."""
    system_axes = {"mass_percent_bm", "com_fraction", "body_percentile"} & set(spec.axes)
    if config.backend != "analytic" and system_axes:
        raise ConfigError(
            f"{spec.source}: axes: {sorted(system_axes)} are not allowed with backend "
            f"{config.backend!r} (its model is fixed); allowed: initial states, "
            "alpha_max_deg_s2, delta_max_deg, seed"
        )
    moving_names = [config.limb_names[i] for i in config.moving_limbs]
    if "subject" in spec.axes and config.backend != "analytic":
        raise ConfigError(
            f"{spec.source}: axes.subject: not allowed with backend {config.backend!r} (its "
            "model is fixed); allowed: the analytic backend"
        )
    if "subject" in spec.axes and "body_percentile" in spec.axes:
        raise ConfigError(
            f"{spec.source}: axes: subject and body_percentile both choose the body; "
            "allowed: one of them"
        )
    if "case" in spec.axes and spec.base_case is not None:
        raise ConfigError(
            f"{spec.source}: base_case {spec.base_case!r} and axes.case both choose the "
            "initial state; allowed: one of them"
        )
    allowed = [*SCALAR_AXES, "compensating", "case", "subject"] + [
        f"{q}.{n}" for q in ("theta0_deg", "omega0_deg_s") for n in moving_names
    ]
    for name, axis in spec.axes.items():
        if name not in allowed:
            raise ConfigError(f"{spec.source}: axes.{name}: unknown axis; allowed: {allowed}")
        if axis.population is not None and name != "subject":
            raise ConfigError(
                f"{spec.source}: axes.{name}: population is not allowed; allowed: on the "
                "'subject' axis"
            )
        if name == "subject":
            _check_subjects(spec, axis)
            continue
        values = axis.values if axis.values is not None else (axis.low, axis.high)
        if name == "case":
            bad = [v for v in values if not isinstance(v, str) or v not in config.cases]
            if axis.values is None or bad:
                raise ConfigError(
                    f"{spec.source}: axes.case: values {list(values)} are not allowed; "
                    f"allowed: case labels of {config.source}, {sorted(config.cases)}"
                )
            continue
        if any(isinstance(v, str) for v in values):
            raise ConfigError(
                f"{spec.source}: axes.{name}: values {list(values)} are not allowed; allowed: "
                "numbers (labels are for the 'case' axis)"
            )
        names_given = any(isinstance(v, tuple) for v in values)
        if name == "compensating":
            if axis.values is None or not names_given:
                raise ConfigError(
                    f"{spec.source}: axes.compensating: values {values} are not allowed; "
                    f"allowed: lists of limb names of {moving_names}, e.g. values: "
                    f"[{moving_names[:2]}, {moving_names}]"
                )
            for subset in values:
                try:
                    config.replace(compensating=list(subset))
                except ConfigError as error:
                    message = str(error).split("compensating: ", 1)[-1]
                    raise ConfigError(f"{spec.source}: axes.compensating: {message}") from None
            continue
        if names_given:
            raise ConfigError(
                f"{spec.source}: axes.{name}: values {list(values)} are not allowed; allowed: "
                "numbers (lists of limb names are for the 'compensating' axis)"
            )
        if name == "body_percentile" and (
            axis.values is None or not set(values) <= {5.0, 50.0, 95.0}
        ):
            raise ConfigError(
                f"{spec.source}: axes.body_percentile: values {values} are not "
                "allowed; allowed: values from 5, 50, 95"
            )
        if name == "seed" and (axis.values is None or any(v != int(v) or v < 0 for v in values)):
            raise ConfigError(
                f"{spec.source}: axes.seed: values {values} are not allowed; "
                "allowed: a list of non-negative integers"
            )
        quantity = _AXIS_QUANTITIES.get(name.split(".")[0])
        problem = quantity and quantity_problem(quantity, values)
        if problem:
            raise ConfigError(f"{spec.source}: axes.{name}: {problem}")
        if name == "seed" and max(values) > 2**32 - 1:
            raise ConfigError(
                f"{spec.source}: axes.seed: values {values} are not allowed; allowed: "
                "integers in [0, 2^32)"
            )
        if name in LOAD_AXES:
            _check_load_axis(spec, config, name, values)
        if name in TRUNK_AXES:
            _check_trunk_axis(spec, config, name, values)
        if name == "com_fraction" and (min(values) <= 0 or max(values) > 1):
            raise ConfigError(
                f"{spec.source}: axes.com_fraction: values {values} are not "
                "allowed; allowed: in (0, 1]"
            )
    series = spec.n_episodes * config.planner.n_steps
    if spec.time_series and series > MAX_SERIES_VALUES:
        raise ConfigError(
            f"{spec.source}: time_series: {spec.n_episodes} episodes x "
            f"{config.planner.n_steps} steps = {series:.3g} values per series is too many "
            f"to merge into one file; allowed: <= {MAX_SERIES_VALUES:.0e} (fewer episodes, "
            "or time_series: false)"
        )
    if spec.base_case is not None and spec.base_case not in config.cases:
        raise ConfigError(
            f"{spec.source}: base_case: value {spec.base_case!r} is not allowed; "
            f"allowed: {sorted(config.cases)}"
        )


def _check_subjects(spec: SweepSpec, axis: AxisSpec) -> None:

    if axis.population is not None:
        return
    n = n_subjects()
    values = axis.values if axis.values is not None else (axis.low, axis.high)
    if axis.values is None or any(
        not isinstance(v, float | int) or v != int(v) or not 0 <= v < n for v in values
    ):
        raise ConfigError(
            f"{spec.source}: axes.subject: values {list(values)} are not allowed; allowed: "
            f"'population: ansur2_male' (every subject, or drawn at random), or values: "
            f"rows 0..{n - 1} of srl_jax/data/ansur2_male_subjects.csv"
        )


def load_sweep(path: str | Path) -> tuple[SweepSpec, Config]:
    """Read and validate a sweep spec and its base config.

    The base config's path is taken relative to the working directory, else to the spec's
    folder.
    """
    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: <top level>: a sweep spec must be a mapping of fields")
    try:
        spec = SweepSpec.model_validate({**data, "source": str(path)})
    except pydantic.ValidationError as error:
        raise ConfigError(format_validation_error(str(path), error)) from None
    config_path = Path(spec.config)
    if not config_path.is_absolute() and not config_path.exists():
        config_path = path.parent / spec.config
    config = load_config(config_path)
    check_axes(spec, config)
    return spec, config

"""The config file: its schema, validation, and loading (an edge: YAML, degrees, percent).

A config is parsed and validated once, here, into a frozen :class:`Config`. Everything
downstream (:func:`srl_jax.build_system`, the planner) reads SI numbers derived from it. A bad
value raises :class:`ConfigError`, whose one-line message names the file, the field, the
value and what is allowed.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Literal

import pydantic
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from srl_jax.core.checks import (
    ConfigError,
    InputTypeError,
    ModelError,
    SuspiciousValueWarning,
    quantity_problem,
    warn_if_suspicious,
)
from srl_jax.planners import PLANNERS
from srl_jax.setup.models import resolve_joints
from srl_jax.setup.yaml_file import read_yaml
from srl_jax.task.objective import KINDS, TERMS

__all__ = [
    "CaseConfig",
    "Config",
    "ConfigError",
    "DisturbanceConfig",
    "HumanConfig",
    "JointConfig",
    "JointPatterns",
    "LimbConfig",
    "ModelConfig",
    "ObjectiveConfig",
    "ObjectiveTerm",
    "PlanConfig",
    "PlannerSettings",
    "RefineConfig",
    "SamplerConfig",
    "format_validation_error",
    "load_config",
    "parse_config",
    "replace",
    "validated",
]


class _RangeError(ValueError):
    """A value outside its quantity's range; the message names unit and range itself."""


def _ranged(quantity: str):
    """A strict float checked against :data:`srl_jax.core.checks.QUANTITIES` (unit in message)."""

    def check(value: float) -> float:
        problem = quantity_problem(quantity, value)
        if problem is not None:
            raise _RangeError(problem)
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
_UNIT_TOL = 1e-6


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


class HumanConfig(StrictModel):
    """The human: a row of the shipped anthropometric table, plus optional overrides.

    Attributes:
        table: the anthropometric table; only the shipped ANSUR II male table exists.
        percentile: 5, 50 or 95.
        t10_height_fraction: T10 height as a fraction of stature (SPEC: 0.70).
        t10_height_rounding_m: the estimate is rounded to a multiple of this (SPEC: to the
            centimetre, 0.70 x 1.755 m -> 1.23 m); 0 keeps it unrounded.
        t10_height_m: an explicit T10 height above the floor, instead of the estimate.
        harness_offset_m: distance of the limb mounts behind T10 (back surface + harness).
        overrides: body quantities (SI: kg, m) that replace the table's, e.g.
            ``{body_mass: 82.2}``.
        l5s1_height_m: an explicit L5/S1 height above the floor (objective term
            ``l5s1_moment``), instead of the estimate ...
        l5s1_below_iliac_crest_m: ... iliocristale height minus this (the intercristal line
            is at L4/L5; L5/S1 is one lumbar level, about 0.04 m, below it).
    """

    table: Literal["ansur2_male"] = "ansur2_male"
    percentile: Literal[5, 50, 95] = 50
    t10_height_fraction: Fraction = 0.70
    t10_height_rounding_m: Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)] = 0.01
    t10_height_m: PositiveReal | None = None
    harness_offset_m: Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)] = 0.13
    overrides: dict[BodyQuantity, PositiveReal] = Field(default_factory=dict)
    l5s1_height_m: PositiveReal | None = None
    l5s1_below_iliac_crest_m: Annotated[
        float, Field(strict=True, ge=0, le=0.5, allow_inf_nan=False)
    ] = 0.04


class LimbConfig(StrictModel):
    """One robotic limb: a hinge with a point mass at its centre of mass.

    Give the pivot either as a named ``mount`` (derived from the anthropometry) or as an
    explicit ``pivot_m`` in the body frame H, and the mass either in ``mass_percent_bm``
    (percent of body mass) or ``mass_kg``.
    """

    name: Annotated[str, Field(min_length=1)]
    mount: Mount | None = None
    pivot_m: tuple[Coordinate, Coordinate, Coordinate] | None = None
    axis: Vector3 = (0.0, 1.0, 0.0)
    zero_direction: Vector3 = (0.0, 0.0, -1.0)
    mass_percent_bm: _ranged("mass_percent_bm") | None = None
    mass_kg: _ranged("mass_kg") | None = None
    length: Literal["thumb_tip_reach"] | Length = "thumb_tip_reach"
    com_fraction: Fraction = 0.5

    @field_validator("axis", "zero_direction")
    @classmethod
    def _unit(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.sqrt(sum(x * x for x in value))
        if abs(norm - 1.0) > _UNIT_TOL:
            raise ValueError(f"a unit vector (norm 1 +- {_UNIT_TOL:g}; this one's is {norm:.6g})")
        return value

    @model_validator(mode="after")
    def _check(self) -> LimbConfig:
        if (self.mount is None) == (self.pivot_m is None):
            raise ValueError(
                f"mount={self.mount!r}, pivot_m={self.pivot_m!r} is not allowed: give exactly "
                "one of 'mount' and 'pivot_m'"
            )
        if (self.mass_percent_bm is None) == (self.mass_kg is None):
            raise ValueError(
                f"mass_percent_bm={self.mass_percent_bm!r}, mass_kg={self.mass_kg!r} is not "
                "allowed: give exactly one of 'mass_percent_bm' and 'mass_kg'"
            )
        dot = sum(a * b for a, b in zip(self.axis, self.zero_direction, strict=True))
        if abs(dot) > _UNIT_TOL:
            raise ValueError(
                f"axis {self.axis} and zero_direction {self.zero_direction} are not allowed: "
                f"they must be orthogonal (dot product {dot:.6g}, allowed 0)"
            )
        return self


class DisturbanceConfig(StrictModel):
    """The disturbing motion: from rest at 0, constant acceleration to ``target_deg``.

    It reaches the target after ``duration_s`` and holds still there.
    """

    limb: Annotated[str, Field(min_length=1)]
    target_deg: _ranged("target_deg") = 90.0
    duration_s: _ranged("duration_s") = 2.5


class SamplerConfig(StrictModel):
    """How a step's candidates are drawn (:mod:`srl_jax.planners.samplers`).

    Attributes:
        kind: ``uniform`` (the paper's random search), ``mppi`` or ``cem``.
        std_fraction: standard deviation of the Gaussian samplers, fraction of alpha_max.
        temperature_nm: MPPI's temperature lambda (N m).
        cem_iterations: CEM rounds per step.
        cem_elite_fraction: CEM's elite fraction.
    """

    kind: Literal["uniform", "mppi", "cem"] = "uniform"
    std_fraction: PositiveReal = 0.3
    temperature_nm: PositiveReal = 0.05
    cem_iterations: Annotated[int, Field(strict=True, ge=1, le=100)] = 5
    cem_elite_fraction: Fraction = 0.1


class RefineConfig(StrictModel):
    """Gradient refinement after sampling (:mod:`srl_jax.planners.refine`); 0 steps: off.

    Attributes:
        steps: projected optimiser steps per control step.
        optimizer: ``sgd``, ``adam`` or ``rmsprop`` (optax).
        learning_rate: the optimiser's learning rate (SI; for adam, about the step size in
            rad/s^2).
    """

    steps: Annotated[int, Field(strict=True, ge=0, le=1000)] = 0
    optimizer: Literal["sgd", "adam", "rmsprop"] = "adam"
    learning_rate: PositiveReal = 0.05


class PlanConfig(StrictModel):
    """A receding-horizon planner's plan (:mod:`srl_jax.planners.plans`; ``kind: rh_*`` only).

    Attributes:
        horizon_s: how far ahead each step plans (s); the window stops counting at the
            episode's end, so a horizon of the whole episode plans the rest of it.
        knot_period_s: time between the plan's knots (s).
        interpolation: ``zoh`` (zero-order hold), ``linear`` or ``cubic`` (Catmull-Rom).
        probe_fraction: also score, every step, the 2^c plans in which every compensating
            limb holds +-this fraction of alpha_max (for up to 4 limbs; 0: none).
    """

    horizon_s: Annotated[float, Field(strict=True, gt=0, le=100, allow_inf_nan=False)] = 2.5
    knot_period_s: Annotated[float, Field(strict=True, gt=0, le=10, allow_inf_nan=False)] = 0.1
    interpolation: Literal["zoh", "linear", "cubic"] = "zoh"
    probe_fraction: Annotated[float, Field(strict=True, ge=0, le=1, allow_inf_nan=False)] = 0.0


MAX_STEP_STATES = 10**9
"""The most predicted states (candidates x horizon) one control step may score."""


class PlannerSettings(StrictModel):
    """The compensation layer (SPEC section 6).

    Attributes:
        n_candidates: candidates per control step (>= 2: the nominal and the previous
            choice are candidates 0 and 1).
        horizon: control periods each candidate is held and scored over.
        control_period_s: dt.
        n_steps: control steps per episode.
        alpha_max_deg_s2: box on the compensating accelerations.
        delta_max_deg: deviation band around the nominal trajectories.
        feasibility: ``braking`` (band plus stopping condition, the default) or ``paper``.
        activation: ``always`` or ``rate`` (only while the nominal |M| rises faster than
            ``rate_threshold_nm_s``).
        rate_threshold_nm_s: the rise rate of the predicted nominal |M| that activates the
            layer in ``rate`` mode (N m/s).
        sampler: how candidates are drawn (default: the paper's uniform random search).
        refine: optional gradient refinement (default: off).
        kind: the planner (:data:`srl_jax.planners.PLANNERS`): ``held`` (the paper's layer,
            default) or a receding-horizon planner ``rh_sampling``, ``rh_mppi``, ``rh_cem``,
            ``rh_gradient``, ``rh_hybrid``. These plan over ``plan`` (not ``horizon``); they
            use ``n_candidates`` plans per step and ``sampler.std_fraction``,
            ``sampler.temperature_nm``, ``sampler.cem_elite_fraction`` and ``refine``.
        plan: the receding-horizon plan (horizon, knots, interpolation).
        mjx_scoring: how an MJX model scores candidates: ``quadratic`` (default; the held
            planner's, a second-order expansion in the acceleration, tested to 1e-9; a
            receding planner's, a model of the window fitted once per episode to search on,
            the plans it may apply by inverse dynamics) or ``exact`` (inverse dynamics per
            candidate and plan, the reference).
    """

    n_candidates: Annotated[int, Field(strict=True, ge=2, le=10_000_000)] = 3000
    horizon: Annotated[int, Field(strict=True, ge=1, le=10_000)] = 1
    control_period_s: _ranged("control_period_s") = 0.01
    n_steps: Annotated[int, Field(strict=True, ge=1, le=10_000_000)] = 250
    alpha_max_deg_s2: _ranged("alpha_max_deg_s2") = 20.0
    delta_max_deg: _ranged("delta_max_deg") = 20.0
    feasibility: Literal["braking", "paper"] = "braking"
    activation: Literal["always", "rate"] = "always"
    rate_threshold_nm_s: Real = 0.0
    sampler: SamplerConfig = SamplerConfig()
    refine: RefineConfig = RefineConfig()
    kind: str = "held"
    plan: PlanConfig = PlanConfig()
    mjx_scoring: Literal["quadratic", "exact"] = "quadratic"

    @field_validator("kind")
    @classmethod
    def _known_planner(cls, value: str) -> str:

        if value not in PLANNERS:
            raise ValueError(f"a planner of the registry: {', '.join(PLANNERS)}")
        return value

    @model_validator(mode="after")
    def _check_plan(self) -> PlannerSettings:
        states = self.n_candidates * self.horizon
        if self.kind == "held" and states > MAX_STEP_STATES:
            raise ValueError(
                f"n_candidates x horizon = {self.n_candidates} x {self.horizon} = {states:.3g} "
                f"predicted states per step is too many; allowed: <= {MAX_STEP_STATES:.0e} "
                "(about 4 GB in float32)"
            )
        if self.kind != "held":
            periods = self.plan.horizon_s / self.control_period_s
            if not 1 <= round(periods) <= 10_000:
                raise ValueError(
                    f"plan.horizon_s {self.plan.horizon_s:g} s is {periods:g} control periods "
                    f"of {self.control_period_s:g} s; allowed: 1 to 10000 periods"
                )
            if round(self.plan.knot_period_s / self.control_period_s) < 1:
                raise ValueError(
                    f"plan.knot_period_s {self.plan.knot_period_s:g} s is shorter than the "
                    f"control period {self.control_period_s:g} s; allowed: >= one period"
                )
        return self


class JointConfig(StrictModel):
    """One joint of a user's MJCF model (``model.mjcf``), in the model's qpos order.

    Attributes:
        name: the MJCF joint's name.
        role: ``compensating`` (the layer may change it) or ``fixed`` (it holds its nominal
            motion, at rest at 0). The disturbing joint is ``disturbance.limb``.
        alpha_max_deg_s2: this joint's acceleration box (default: the planner's).
        delta_max_deg: this joint's deviation band (default: the planner's).
    """

    name: Annotated[str, Field(min_length=1)]
    role: Literal["compensating", "fixed"] = "compensating"
    alpha_max_deg_s2: _ranged("alpha_max_deg_s2") | None = None
    delta_max_deg: _ranged("delta_max_deg") | None = None


class JointPatterns(StrictModel):
    """The joints' roles by name pattern (``fnmatch``: ``*``, ``?``, ``[...]``).

    The disturbing joint is ``disturbance.limb``; a joint matched by a ``compensating``
    pattern compensates; else one matched by a ``fixed`` pattern holds still at 0. Every
    joint must be named by one of them (``fixed: ["*"]`` fixes the rest), and every
    pattern must name a joint.
    """

    compensating: tuple[Annotated[str, Field(min_length=1)], ...] = ()
    fixed: tuple[Annotated[str, Field(min_length=1)], ...] = ()


class ModelConfig(StrictModel):
    """A robot model of the limbs (MJX backend only); paths are relative to the config file.

    Give either ``file``, a model as it is published (MJCF, or URDF, which MuJoCo compiles),
    with ``mount_body`` and ``t10_m``: srl_jax adds the T10 site and its sensors itself
    (:mod:`srl_jax.setup.models`); or ``mjcf``, a model already holding a site at T10 on a
    massless harness body with sensors named ``t10_torque`` and ``t10_force``.

    Attributes:
        file: the MJCF or URDF file, used as it is.
        mount_body: the body the limbs hang from (the wearer's trunk or the backpack
            frame, welded to the world); default: the world is the trunk.
        t10_m: T10 in the mount body's frame (in the world's without one), m. H's axes
            are the model's world axes (x anterior, y left, z up).
        mjcf: a model with the T10 sensors already in it.
    """

    file: Annotated[str, Field(min_length=1)] | None = None
    mount_body: Annotated[str, Field(min_length=1)] | None = None
    t10_m: tuple[Coordinate, Coordinate, Coordinate] | None = None
    mjcf: Annotated[str, Field(min_length=1)] | None = None

    @model_validator(mode="after")
    def _check(self) -> ModelConfig:
        if (self.file is None) == (self.mjcf is None):
            raise ValueError(
                f"file={self.file!r}, mjcf={self.mjcf!r} is not allowed: give exactly one of "
                "'file' (a published model; srl_jax adds the sensors) and 'mjcf'"
            )
        if self.file is not None and self.t10_m is None:
            raise ValueError("t10_m: missing: 'file' needs T10's place in the mount body (m)")
        if self.mjcf is not None and (self.mount_body or self.t10_m):
            raise ValueError(
                "mount_body and t10_m are for 'file'; an 'mjcf' model has its T10 site already"
            )
        return self


ObjectiveKind = Literal[KINDS]
_POINT_KINDS = tuple(k for k, term in TERMS.items() if term.point in ("l5s1", "floor", "given"))


class ObjectiveTerm(StrictModel):
    """One term of the layer's objective (:mod:`srl_jax.task.objective`).

    Attributes:
        kind: ``t10_moment`` (|M| about T10, N m), ``l5s1_moment`` (the moment about
            L5/S1), ``moment`` (about ``point_m``), ``cop_shift`` (the shift of the centre
            of pressure under the feet, m) or ``jerk`` (the compensating limbs' jerk,
            rad/s^3).
        weight: the term's weight (N m per unit of the term).
        axis_weights: weights of the x, y, z components (a moment's; the CoP shift's x, y)
            inside the norm; not for ``jerk``.
        point_m: the point in H (m): required for ``moment``; for ``l5s1_moment`` and
            ``cop_shift`` it replaces the anthropometric estimate (L5/S1; the floor below
            T10).
    """

    kind: ObjectiveKind
    weight: PositiveReal = 1.0
    axis_weights: tuple[NonNegativeReal, NonNegativeReal, NonNegativeReal] | None = None
    point_m: tuple[Coordinate, Coordinate, Coordinate] | None = None

    @model_validator(mode="after")
    def _check(self) -> ObjectiveTerm:
        if TERMS[self.kind].to_term is None and self.axis_weights is not None:
            raise ValueError(
                f"axis_weights {list(self.axis_weights)} is not allowed for kind {self.kind!r}; "
                "allowed: for the moment and CoP terms"
            )
        if TERMS[self.kind].point == "given" and self.point_m is None:
            raise ValueError(f"point_m: missing: kind {self.kind!r} needs the point (m, in H)")
        if self.point_m is not None and self.kind not in _POINT_KINDS:
            raise ValueError(
                f"point_m {list(self.point_m)} is not allowed for kind {self.kind!r}; "
                f"allowed for: {', '.join(_POINT_KINDS)}"
            )
        if self.axis_weights is not None and not any(self.axis_weights):
            raise ValueError(
                f"axis_weights {list(self.axis_weights)} is not allowed: at least one must "
                "be positive"
            )
        return self


class ObjectiveConfig(StrictModel):
    """What the layer minimises, a weighted sum of terms (default: |M| about T10).

    The offline optimum minimises the same objective. ``jerk`` may appear once.
    """

    terms: Annotated[tuple[ObjectiveTerm, ...], Field(min_length=1)]

    @model_validator(mode="after")
    def _check(self) -> ObjectiveConfig:
        kinds = [t.kind for t in self.terms]
        if kinds.count("jerk") > 1:
            raise ValueError(
                f"terms: kinds {kinds} are not allowed: 'jerk' may appear once (sum the weights)"
            )
        return self


class CaseConfig(StrictModel):
    """Initial state of the moving limbs (config order), and whether to compensate."""

    theta0_deg: tuple[_ranged("angle_deg"), ...]
    omega0_deg_s: tuple[_ranged("rate_deg_s"), ...]
    compensate: Annotated[bool, Field(strict=True)] = True


class Config(StrictModel):
    """A whole system, planner and its named cases, as read from a YAML file.

    Attributes:
        source: the file the config came from (for error messages), or ``<string>``.
        compensating: names of the limbs the layer may change (default: every limb but the
            disturbing one and fixed joints). The others keep their nominal motion (the
            case's initial angle and constant rate); cases still give every moving limb's
            state.
        backend: how the moment is computed: ``analytic`` (the closed form) or ``mjx``
            (MuJoCo XLA's torque sensor on the model :func:`srl_jax.to_mjcf` builds).
        objective: what the layer (and the offline optimum) minimises; default (None):
            |M| about T10, as the paper.
    """

    name: str = "srl"
    source: str = "<string>"
    backend: Literal["analytic", "mjx"] = "analytic"
    human: HumanConfig = HumanConfig()
    gravity_m_s2: Vector3 = (0.0, 0.0, -9.81)
    limbs: tuple[LimbConfig, ...] = ()
    model: ModelConfig | None = None
    joints: tuple[JointConfig, ...] | JointPatterns = ()
    disturbance: DisturbanceConfig
    compensating: tuple[Annotated[str, Field(min_length=1)], ...] | None = None
    planner: PlannerSettings = PlannerSettings()
    objective: ObjectiveConfig | None = None
    cases: dict[str, CaseConfig] = Field(default_factory=dict)
    mass_sweep_percent_bm: tuple[_ranged("mass_percent_bm"), ...] = (5.0, 10.0, 15.0, 20.0)

    @field_validator("gravity_m_s2")
    @classmethod
    def _gravity(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        problem = quantity_problem("gravity_m_s2", math.sqrt(sum(x * x for x in value)))
        if problem is not None:
            raise _RangeError(f"{list(value)}: |g| = {problem}")
        return value

    @model_validator(mode="after")
    def _check(self) -> Config:
        if self.model is None and not self.limbs:
            raise ValueError("limbs: missing: give 'limbs', or 'model' (an MJCF) and 'joints'")
        if self.model is not None:
            if self.limbs:
                raise ValueError("give either 'limbs' or 'model' with 'joints', not both")
            if not self.joints:
                raise ValueError("joints: missing: a 'model' needs its 'joints' listed")
            if self.backend != "mjx":
                raise ValueError(
                    f"backend {self.backend!r} is not allowed with an MJCF 'model'; allowed: mjx"
                )
        elif self.joints:
            raise ValueError("'joints' are for an MJCF 'model'; the closed form takes 'limbs'")
        names = self.limb_names
        if len(set(names)) != len(names):
            raise ValueError(f"limb names {names} are not allowed: names must be unique")
        if self.disturbance.limb not in names:
            raise ValueError(
                f"disturbance.limb {self.disturbance.limb!r} is not a limb; allowed: {names}"
            )
        if self.compensating is not None:
            moving = [names[i] for i in self.moving_limbs]
            bad = [n for n in self.compensating if n not in moving]
            if (
                bad
                or not self.compensating
                or len(set(self.compensating)) != len(self.compensating)
            ):
                raise ValueError(
                    f"compensating: value {list(self.compensating)} is not allowed; allowed: "
                    f"one or more distinct limb names of {moving} (the disturbing limb "
                    f"{self.disturbance.limb!r} and fixed joints cannot compensate)"
                )
        n_comp = len(self.moving_limbs)
        for case_name, case in self.cases.items():
            for field in ("theta0_deg", "omega0_deg_s"):
                if len(getattr(case, field)) != n_comp:
                    raise ValueError(
                        f"cases.{case_name}.{field} {list(getattr(case, field))} has "
                        f"{len(getattr(case, field))} values; allowed: {n_comp} (one per "
                        "moving limb: every limb but the disturbing one and fixed joints)"
                    )
        self._warn_suspicious()
        return self

    def _warn_suspicious(self) -> None:
        """One warning per legal but unlikely value (a fraction for a percent, ...)."""
        for i, limb in enumerate(self.limbs):
            if limb.mass_percent_bm is not None:
                warn_if_suspicious(
                    "mass_percent_bm", f"limbs[{i}].mass_percent_bm", limb.mass_percent_bm
                )
        for field in ("alpha_max_deg_s2", "delta_max_deg"):
            warn_if_suspicious(field, f"planner.{field}", getattr(self.planner, field))
        episode_s = self.planner.n_steps * self.planner.control_period_s
        if episode_s < self.disturbance.duration_s:
            warnings.warn(
                f"planner: the episode ({self.planner.n_steps} steps of "
                f"{self.planner.control_period_s:g} s = {episode_s:g} s) ends before the "
                f"disturbing motion does ({self.disturbance.duration_s:g} s)",
                SuspiciousValueWarning,
                stacklevel=2,
            )

    def replace(self, updates: Mapping[str, object] | None = None, /, **fields) -> Config:
        """A validated copy with fields changed (see :func:`srl_jax.setup.config.replace`)."""
        return replace(self, updates, **fields)

    @property
    def joint_list(self) -> tuple[JointConfig, ...]:
        """The model's joints with their roles, in qpos order.

        ``joints`` as listed, or its patterns resolved against the model file.
        """
        if not isinstance(self.joints, JointPatterns):
            return self.joints

        try:
            roles = resolve_joints(self)
        except ModelError as error:
            raise ValueError(str(error)) from None
        return tuple(JointConfig(name=n, role=r) for n, r in roles)

    @property
    def limb_names(self) -> list[str]:
        """The names of the limbs (or of the MJCF model's joints), in order."""
        return [x.name for x in (self.joint_list if self.model is not None else self.limbs)]

    @property
    def moving_limbs(self) -> tuple[int, ...]:
        """Indices of the limbs with a case state: all but the disturbing one and fixed joints.

        The cases' ``theta0_deg``/``omega0_deg_s`` give one value per moving limb, in order.
        """
        fixed = {j.name for j in self.joint_list if j.role == "fixed"}
        return tuple(
            i
            for i, n in enumerate(self.limb_names)
            if n != self.disturbance.limb and n not in fixed
        )

    @property
    def compensating_limbs(self) -> tuple[int, ...]:
        """Indices of the limbs (joints) the layer may change (``compensating``, in order)."""
        if self.compensating is None:
            return self.moving_limbs
        chosen = set(self.compensating)
        return tuple(i for i in self.moving_limbs if self.limb_names[i] in chosen)

    @property
    def passive_limbs(self) -> tuple[int, ...]:
        """Indices of the moving limbs that do not compensate (they keep their nominal)."""
        return tuple(i for i in self.moving_limbs if i not in self.compensating_limbs)

    @property
    def fixed_limbs(self) -> tuple[int, ...]:
        """Indices of the joints that hold their nominal motion (MJCF models only)."""
        fixed = {j.name for j in self.joint_list if j.role == "fixed"}
        return tuple(
            i for i, n in enumerate(self.limb_names) if n in fixed and n != self.disturbance.limb
        )

    @property
    def disturbing_limb(self) -> int:
        """Index of the disturbing limb (joint)."""
        return self.limb_names.index(self.disturbance.limb)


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
    for item in error.errors(include_url=False):
        by_field.setdefault(_location(item["loc"]), []).append(item)
    lines = []
    for where, items in by_field.items():
        first = items[0]
        ranged = [i for i in items if isinstance(i.get("ctx", {}).get("error"), _RangeError)]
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


def parse_config(data: object, source: str = "<string>") -> Config:
    """Validate an already-parsed mapping (e.g. from YAML) into a :class:`Config`.

    Raises:
        ConfigError: with one line naming the source, the field, the value and what is
            allowed.
    """
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: <top level>: value of type {type(data).__name__} is not allowed: "
            "a config must be a mapping of fields"
        )
    try:
        return Config.model_validate({**data, "source": source})
    except pydantic.ValidationError as error:
        raise ConfigError(format_validation_error(source, error)) from None


def load_config(path: str | Path) -> Config:
    """Read, parse (safe YAML only) and validate a config file.

    Args:
        path: a YAML file such as ``configs/paper.yaml``.

    Returns:
        The frozen, validated :class:`Config`.

    Raises:
        ConfigError: the file is missing, is not valid YAML, or holds a bad value.
    """
    path = Path(path)
    return parse_config(read_yaml(path), source=str(path))


def _thaw(x):
    """Tuples to lists, recursively (a dumped config, ready to be edited in place)."""
    if isinstance(x, dict):
        return {k: _thaw(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_thaw(v) for v in x]
    return x


def replace(config: Config, updates: Mapping[str, object] | None = None, /, **fields) -> Config:
    """A validated copy of ``config`` with some fields changed: the way to change a config.

    Keys are dotted paths in the config's own units (degrees, percent), as in its YAML:
    ``"planner.n_candidates"``, ``"limbs.2.mass_percent_bm"`` (a limb, or an MJCF joint, by
    its name), ``"cases.2-1.theta0_deg"``, ``"human.overrides.body_mass"``; keyword
    arguments change top-level fields. The result is validated like a file: a bad value
    raises :class:`ConfigError` naming the field, the value and what is allowed.

    Example:
        ``srl_jax.replace(config, {"planner.n_candidates": 300, "limbs.2.mass_percent_bm": 12})``
    """
    if not isinstance(config, Config):
        raise InputTypeError(
            f"config: {type(config).__name__} is not allowed; allowed: a srl_jax.Config "
            "(srl_jax.load_config)"
        )
    changes = {**dict(updates or {}), **fields}
    data = _thaw(config.model_dump())
    for path, value in changes.items():
        if not isinstance(path, str) or not path:
            raise InputTypeError(f"replace: key {path!r} is not allowed; allowed: a dotted path")
        parts = path.split(".")
        node = data
        for depth, part in enumerate(parts):
            where = ".".join(parts[: depth + 1])
            last = depth == len(parts) - 1
            if isinstance(node, list):
                names = [item.get("name") if isinstance(item, dict) else None for item in node]
                if part not in names:
                    raise ConfigError(
                        f"{config.source}: {where}: no item named {part!r}; allowed: "
                        f"{[n for n in names if n is not None]} (limbs and joints by name)"
                    )
                index = names.index(part)
                if last:
                    node[index] = value
                else:
                    node = node[index]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                else:
                    if node.get(part) is None:  # e.g. an unset ``model``: a new mapping
                        node[part] = {}
                    node = node[part]
            else:
                raise ConfigError(
                    f"{config.source}: {where}: {'.'.join(parts[:depth])} is a value "
                    f"({node!r}), not a mapping of fields"
                )
    return parse_config(data, source=config.source)


def validated(config) -> Config:
    """``config`` checked where it is used: a :class:`Config` valid as it stands, or a path.

    A config built without validation (``Config.model_construct``, or a field set through
    ``object.__setattr__``) fails here, loudly, instead of running with a wrong value.
    """
    if isinstance(config, str | Path):
        return load_config(config)
    if not isinstance(config, Config):
        raise InputTypeError(
            f"config: {type(config).__name__} is not allowed; allowed: a srl_jax.Config "
            "(srl_jax.load_config) or the path of a YAML config"
        )
    try:
        Config.model_validate(config)
    except pydantic.ValidationError as error:
        raise ConfigError(
            f"{format_validation_error(config.source, error)} (this config was built without "
            "validation; change a config with srl_jax.replace(config, {...}))"
        ) from None
    return config

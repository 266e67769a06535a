"""The config's sections, each a frozen, strict pydantic model.

The wearer, the limbs, the disturbance, the planner, a robot model, the objective and the
cases; :class:`srl_jax.Config` (:mod:`srl_jax.setup.config`) holds them and checks them
against each other.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from srl_jax.planners import PLANNERS
from srl_jax.setup.fields import (
    UNIT_TOLERANCE,
    BodyQuantity,
    Coordinate,
    Fraction,
    Length,
    Mount,
    NonNegativeReal,
    PositiveReal,
    Real,
    StrictModel,
    Vector3,
    ranged,
)
from srl_jax.task.objective import KINDS, TERMS, wrench_kinds

__all__ = [
    "BalanceConfig",
    "CaseConfig",
    "ContactConfig",
    "DisturbanceConfig",
    "HumanConfig",
    "JointConfig",
    "JointPatterns",
    "LimbConfig",
    "ModelConfig",
    "MotionConfig",
    "ObjectiveConfig",
    "ObjectiveTerm",
    "PayloadConfig",
    "PlanConfig",
    "PlannerSettings",
    "PostureConfig",
    "RefineConfig",
    "SamplerConfig",
    "SensingConfig",
    "TRUNK_RANGES_DEG",
    "WearerConfig",
]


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
    mass_percent_bm: ranged("mass_percent_bm") | None = None
    mass_kg: ranged("mass_kg") | None = None
    length: Literal["thumb_tip_reach"] | Length = "thumb_tip_reach"
    com_fraction: Fraction = 0.5

    @field_validator("axis", "zero_direction")
    @classmethod
    def _unit(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.sqrt(sum(x * x for x in value))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            raise ValueError(
                f"a unit vector (norm 1 +- {UNIT_TOLERANCE:g}; this one's is {norm:.6g})"
            )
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
        if abs(dot) > UNIT_TOLERANCE:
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
    target_deg: ranged("target_deg") = 90.0
    duration_s: ranged("duration_s") = 2.5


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
        peak_guard: a plan is feasible only if its predicted |M| stays at or below the
            uncompensated episode's peak over the window (issue 27): with the window at the
            episode's end, max |M| is never above the uncompensated episode's.
        peak_ratchet: with the peak guard, the bound is also each applied plan's own
            predicted peak: a plan is feasible only if its predicted |M| stays at or below
            the previous step's plan's (its shift keeps it, with the window at the
            episode's end; a shorter window sees new periods it may not keep), so the
            predicted peak only falls; this makes the episode's max far less sensitive to
            round-off (issue 27; ``benchmarks/precision_trials.py``), at a small cost in
            mean |M|.
        sensed_guard: with the peak guard, keep it also where the planner does not know
            the trunk's or the disturbance's future (``wearer.sensing``), on the bound it
            can know: the uncompensated twin's largest |M| so far and over the window, as
            the planner sees them (the sensed trunk and its prediction). It holds the plans'
            predicted |M| under the expected future, not the episode's: the trunk's motion
            over the period applied, and a peak the prediction did not see, may still take
            max |M| above the uncompensated episode's (docs/trunk.md). False: the guard is
            off on a future the planner does not know.
        first_steps: before the first step (the nominal is known to the end), descend
            from every start the first step scores (the nominal continuation, the probes)
            by this many Adam steps on the filtered plan's cost and start from the best
            (issue 27; 0: start from the nominal continuation).
        first_solver: the first plan's descents: ``adam`` (``first_steps`` Adam steps,
            cosine-decayed from ``refine.learning_rate``) or ``lbfgs`` (``first_steps``
            L-BFGS iterations with a line search: fewer needed, each dearer).
        first_polish: then this many L-BFGS iterations from the 3 best of those descents'
            ends, the best of all kept (0: none; needs ``first_steps``).
        first_linesearch: the line search of the first plan's L-BFGS iterations
            (``first_solver: lbfgs`` or ``first_polish``): ``zoom`` (optax's default, strong
            Wolfe conditions) or ``backtracking`` (sufficient decrease only: fewer trial
            points an iteration).
    """

    horizon_s: Annotated[float, Field(strict=True, gt=0, le=100, allow_inf_nan=False)] = 2.5
    knot_period_s: Annotated[float, Field(strict=True, gt=0, le=10, allow_inf_nan=False)] = 0.1
    interpolation: Literal["zoh", "linear", "cubic"] = "zoh"
    probe_fraction: Annotated[float, Field(strict=True, ge=0, le=1, allow_inf_nan=False)] = 0.0
    peak_guard: bool = False
    peak_ratchet: bool = False
    sensed_guard: bool = False
    first_steps: Annotated[int, Field(strict=True, ge=0, le=10000)] = 0
    first_solver: Literal["adam", "lbfgs"] = "adam"
    first_polish: Annotated[int, Field(strict=True, ge=0, le=10000)] = 0
    first_linesearch: Literal["zoom", "backtracking"] = "zoom"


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
    control_period_s: ranged("control_period_s") = 0.01
    n_steps: Annotated[int, Field(strict=True, ge=1, le=10_000_000)] = 250
    alpha_max_deg_s2: ranged("alpha_max_deg_s2") = 20.0
    delta_max_deg: ranged("delta_max_deg") = 20.0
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
    alpha_max_deg_s2: ranged("alpha_max_deg_s2") | None = None
    delta_max_deg: ranged("delta_max_deg") | None = None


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
            of pressure under the feet, m), ``lumbar_total`` (the moment at L5/S1 of the
            robot and the wearer's upper body), ``jerk`` (the compensating limbs' jerk,
            rad/s^3), ``com_support`` (the whole body's centre of mass from the support's
            centre, m) or ``margin`` (the margin of stability's shortfall below
            ``wearer.balance.margin_threshold_m``, m).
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
        if not wrench_kinds(tuple(kinds)):
            raise ValueError(
                f"terms: kinds {kinds} are not allowed: at least one moment or CoP term is "
                f"needed ({', '.join(wrench_kinds(KINDS))})"
            )
        return self


EventTime = Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)]


TRUNK_RANGES_DEG = {"flexion": (-40.0, 100.0), "lateral": (-45.0, 45.0), "axial": (-60.0, 60.0)}
"""Physiological ranges of the trunk's angles about L5/S1 (deg): extension to forward
flexion of the trunk with the hips, lateral bending, axial rotation (whole-trunk ranges of
standing adults; a motion beyond them is refused)."""


def _trunk_angle(axis: str):
    low, high = TRUNK_RANGES_DEG[axis]
    return Annotated[float, Field(strict=True, ge=low, le=high, allow_inf_nan=False)]


class MotionConfig(StrictModel):
    """How the wearer's trunk moves (issue 28): it turns about a pivot, L5/S1 by default.

    Angles: flexion (forward +), lateral bending (right +), axial rotation (left +), applied
    in that order (:mod:`srl_jax.physics.trunk`).

    Attributes:
        kind: ``bend`` (a minimum-jerk move to the angles from ``start_s`` over
            ``duration_s``, a hold of ``hold_s``, and the same move back), ``sway``
            (``amplitude_deg sin(2 pi t / period_s)`` per axis) or ``recorded`` (``file``: a
            CSV of ``t_s, flexion_deg, lateral_deg, axial_deg``, resampled to the control
            period).
        flexion_deg, lateral_deg, axial_deg: the bend's angles.
        start_s, duration_s, hold_s: the bend's times.
        amplitude_deg, period_s: the sway's, per axis (flexion, lateral, axial).
        file: the recorded motion (relative to the config file's folder).
        smoothing_s: the recorded motion, resampled to the control period, is smoothed by a
            zero-phase Gaussian of this standard deviation before its rates and
            accelerations are taken (central differences); 0: as it is.
        pivot_m: the point of H the trunk turns about (m; default: L5/S1, from the body).
    """

    kind: Literal["bend", "sway", "recorded"]
    flexion_deg: _trunk_angle("flexion") = 0.0
    lateral_deg: _trunk_angle("lateral") = 0.0
    axial_deg: _trunk_angle("axial") = 0.0
    start_s: EventTime = 0.0
    duration_s: Annotated[float, Field(strict=True, gt=0, le=60, allow_inf_nan=False)] = 1.0
    hold_s: Annotated[float, Field(strict=True, ge=0, le=3600, allow_inf_nan=False)] = 0.0
    amplitude_deg: tuple[
        Annotated[float, Field(strict=True, ge=0, le=40, allow_inf_nan=False)], ...
    ] = (0.0, 0.0, 0.0)
    period_s: tuple[
        Annotated[float, Field(strict=True, gt=0.1, le=60, allow_inf_nan=False)], ...
    ] = (
        2.0,
        2.0,
        2.0,
    )
    file: Annotated[str, Field(min_length=1)] | None = None
    smoothing_s: Annotated[float, Field(strict=True, ge=0, le=1, allow_inf_nan=False)] = 0.05
    pivot_m: tuple[Coordinate, Coordinate, Coordinate] | None = None

    @model_validator(mode="after")
    def _check(self) -> MotionConfig:
        for field in ("amplitude_deg", "period_s"):
            if len(getattr(self, field)) != 3:
                raise ValueError(
                    f"{field}: value {list(getattr(self, field))} is not allowed; allowed: 3 "
                    "values (flexion, lateral, axial)"
                )
        if (self.kind == "recorded") != (self.file is not None):
            raise ValueError(
                f"file: value {self.file!r} is not allowed with kind {self.kind!r}; allowed: "
                "a file for kind 'recorded' (and only for it)"
            )
        return self


class PostureConfig(StrictModel):
    """A posture the wearer may move to, a hedge of :class:`SensingConfig`.

    Attributes:
        flexion_deg, lateral_deg, axial_deg: its angles (the physiological ranges of
            :class:`MotionConfig`).
        duration_s: the minimum-jerk move's duration, from the current angles.
    """

    flexion_deg: _trunk_angle("flexion") = 0.0
    lateral_deg: _trunk_angle("lateral") = 0.0
    axial_deg: _trunk_angle("axial") = 0.0
    duration_s: Annotated[float, Field(strict=True, gt=0, le=60, allow_inf_nan=False)] = 1.0

    @property
    def angles_deg(self) -> tuple[float, float, float]:
        """Flexion, lateral, axial (deg)."""
        return (self.flexion_deg, self.lateral_deg, self.axial_deg)


class SensingConfig(StrictModel):
    """What the planner knows of the trunk's and the disturbing limb's future (issue 28).

    Attributes:
        future: ``known`` (the oracle: the trunk's motion to the episode's end), ``predicted``
            (a Kalman filter on a simulated IMU, its prediction over the planning window) or
            ``still`` (the trunk assumed to stay at the filter's current angles).
        noise_deg, noise_deg_s: the IMU's white noise on angles and rates (standard
            deviations).
        latency_steps: control periods between a motion and its reading.
        rate_time_s, rate_std_deg_s: the filter's model of the trunk: rates that decay with
            this correlation time, of this standard deviation (:mod:`srl_jax.physics.sensing`).
        seed: the IMU noise's seed.
        disturbance_future: ``known`` (the paper's) or ``predicted``: the disturbing limb's
            motion seen only as it happens (as when the wearer teleoperates it).
        hedge: a receding planner that does not know the trunk's future scores each plan
            against 7 futures, the expected one and six more in which the wearer starts to
            move now, at +-``hedge`` x ``rate_std_deg_s`` on each axis (carried by the
            filter's model: :func:`srl_jax.physics.trunk.hedged_futures`), and keeps the
            plan best on their mean; 0: the expected future alone. A known future has
            nothing to hedge against (the hedge is off), and the held planner, which
            has no plan to score on them, refuses one.
        hedge_postures: postures (:class:`PostureConfig`) the wearer may move to, each
            one more future a receding planner that does not know the trunk's future
            scores each plan on: from the expected motion to the posture in a
            minimum-jerk move of its duration, started now (beside the six of ``hedge``,
            or alone with ``hedge`` 0). A prior of what the wearer's bends are like,
            where ``hedge`` is a move either way.
        hedge_stride: with ``hedge`` or ``hedge_postures`` (closed form), a plan's cost on
            each hedge is its mean over every this many period starts of the window (the
            expected future's over every one): fewer rows to score, where |M| changes
            little from one period to the next; 1: every period start.
    """

    future: Literal["known", "predicted", "still"] = "known"
    noise_deg: Annotated[float, Field(strict=True, ge=0, le=30, allow_inf_nan=False)] = 0.5
    noise_deg_s: Annotated[float, Field(strict=True, ge=0, le=300, allow_inf_nan=False)] = 2.0
    latency_steps: Annotated[int, Field(strict=True, ge=0, le=1000)] = 1
    rate_time_s: Annotated[float, Field(strict=True, gt=0, le=60, allow_inf_nan=False)] = 0.5
    rate_std_deg_s: Annotated[float, Field(strict=True, gt=0, le=1000, allow_inf_nan=False)] = 30.0
    seed: Annotated[int, Field(strict=True, ge=0)] = 0
    disturbance_future: Literal["known", "predicted"] = "known"
    hedge: Annotated[float, Field(strict=True, ge=0, le=5, allow_inf_nan=False)] = 0.0
    hedge_postures: Annotated[list[PostureConfig], Field(max_length=16)] = []
    hedge_stride: Annotated[int, Field(strict=True, ge=1, le=100)] = 5


class BalanceConfig(StrictModel):
    """The wearer's own body and base of support, for the balance series (issue 28).

    Attributes:
        stance_width_m: the feet's outer width (default: the hip breadth).
        foot_length_m: the foot's length (default: de Leva's, scaled to the stature).
        margin_threshold_m: a margin of stability below this counts as time near the edge.
    """

    stance_width_m: Annotated[float, Field(strict=True, gt=0, le=2, allow_inf_nan=False)] | None = (
        None
    )
    foot_length_m: Annotated[float, Field(strict=True, gt=0, le=1, allow_inf_nan=False)] | None = (
        None
    )
    margin_threshold_m: Annotated[float, Field(strict=True, ge=0, le=1, allow_inf_nan=False)] = 0.05


class WearerConfig(StrictModel):
    """The wearer in motion: how the trunk moves and what the planner senses of it.

    Attributes:
        motion: the trunk's motion (:class:`MotionConfig`); None: still, as the paper's.
        sensing: :class:`SensingConfig`.
        balance: the wearer's body and support (:class:`BalanceConfig`); the balance series
            are reported where it is given or the trunk moves.
    """

    motion: MotionConfig | None = None
    sensing: SensingConfig = SensingConfig()
    balance: BalanceConfig | None = None


class CaseConfig(StrictModel):
    """Initial state of the moving limbs (config order), and whether to compensate.

    ``wearer``: the case's own trunk motion and sensing, in place of the config's (a
    lateral bend beside a forward one); None: the config's.
    """

    theta0_deg: tuple[ranged("angle_deg"), ...]
    omega0_deg_s: tuple[ranged("rate_deg_s"), ...]
    compensate: Annotated[bool, Field(strict=True)] = True
    wearer: WearerConfig | None = None


LoadPoint = (
    Literal["tip"] | Annotated[float, Field(strict=True, ge=0, le=10.0, allow_inf_nan=False)]
)
"""Where a load sits: ``tip``, a distance (m) from the limb's pivot along the limb, or a site."""


class PayloadConfig(StrictModel):
    """A payload a limb picks up (and maybe sets down): a point mass held at a point.

    Attributes:
        limb: the limb (a joint of an MJCF model) that holds it.
        mass_kg: its mass (kg, >= 0).
        at: ``tip`` (the closed form's limb length from the pivot), a distance along the
            limb from its pivot (m), or a site of an MJCF model.
        pick_s: when it is picked up (s from the episode's start).
        place_s: when it is set down (s; default: held to the end).
        known: whether the planner knows in advance (part of the robot's task); false: it
            sees the payload only when it is picked up (an unplanned load, such as a part
            handed over), and expects it to stay.
    """

    limb: Annotated[str, Field(min_length=1)]
    mass_kg: NonNegativeReal
    at: LoadPoint | Annotated[str, Field(min_length=1)] = "tip"
    pick_s: EventTime
    place_s: EventTime | None = None
    known: Annotated[bool, Field(strict=True)] = True

    @model_validator(mode="after")
    def _check(self) -> PayloadConfig:
        if self.place_s is not None and self.place_s <= self.pick_s:
            raise ValueError(
                f"place_s: value {self.place_s:g} is not allowed; allowed: after pick_s "
                f"({self.pick_s:g} s)"
            )
        return self


class ContactConfig(StrictModel):
    """A force the surroundings push on a limb at a point (a tool against a wall).

    Attributes:
        limb: the limb (a joint of an MJCF model) it pushes on.
        force_n: the force on the limb (N), in ``frame``.
        frame: ``world`` (the body frame H: x forward, y left, z up) or ``limb`` (turning
            with the limb: x along it from pivot to tip, y the direction of increasing
            angle, z the hinge axis; on an MJCF model the site's own frame).
        at: as a payload's.
        start_s, end_s: when it acts (s).
        ramp_s: a smooth (minimum-jerk) rise over this long after ``start_s`` and the same
            fall before ``end_s`` (0: a step).
        known: as a payload's.
    """

    limb: Annotated[str, Field(min_length=1)]
    force_n: Vector3
    frame: Literal["world", "limb"] = "world"
    at: LoadPoint | Annotated[str, Field(min_length=1)] = "tip"
    start_s: EventTime
    end_s: EventTime
    ramp_s: NonNegativeReal = 0.0
    known: Annotated[bool, Field(strict=True)] = True

    @model_validator(mode="after")
    def _check(self) -> ContactConfig:
        if self.end_s <= self.start_s:
            raise ValueError(
                f"end_s: value {self.end_s:g} is not allowed; allowed: after start_s "
                f"({self.start_s:g} s)"
            )
        if 2 * self.ramp_s > self.end_s - self.start_s:
            raise ValueError(
                f"ramp_s: value {self.ramp_s:g} is not allowed; allowed: at most half of "
                f"end_s - start_s ({(self.end_s - self.start_s) / 2:g} s: a rise and a fall)"
            )
        return self

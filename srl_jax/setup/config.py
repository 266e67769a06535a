"""The whole config: parsing, loading and changing it (an edge: YAML, degrees, percent).

Its sections are :mod:`srl_jax.setup.sections`, their field types and the one-line errors
:mod:`srl_jax.setup.fields`, the YAML reader :mod:`srl_jax.setup.yaml_file`. A config is
parsed and validated once, here, into a frozen :class:`Config`. Everything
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
from pydantic import Field, field_validator, model_validator

from srl_jax.core.checks import (
    ConfigError,
    InputTypeError,
    ModelError,
    SuspiciousValueWarning,
    quantity_problem,
    warn_if_suspicious,
)
from srl_jax.setup.fields import (
    RangeError,
    StrictModel,
    Vector3,
    format_validation_error,
    ranged,
)
from srl_jax.setup.models import resolve_joints
from srl_jax.setup.motion_file import motion_path, read_motion_file
from srl_jax.setup.sections import (
    CaseConfig,
    ContactConfig,
    DisturbanceConfig,
    HumanConfig,
    JointConfig,
    JointPatterns,
    LimbConfig,
    ModelConfig,
    ObjectiveConfig,
    ObjectiveTerm,
    PayloadConfig,
    PlanConfig,
    PlannerSettings,
    RefineConfig,
    SamplerConfig,
    WearerConfig,
)
from srl_jax.setup.yaml_file import read_yaml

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
    "flat_overrides",
    "format_validation_error",
    "load_config",
    "parse_config",
    "replace",
    "validated",
]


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
        payloads: masses the limbs pick up and set down (:class:`PayloadConfig`).
        contacts: forces from the surroundings on the limbs (:class:`ContactConfig`).
        wearer: the wearer's trunk in motion and what the planner senses of it
            (:class:`~srl_jax.setup.sections.WearerConfig`; default: still, known).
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
    payloads: tuple[PayloadConfig, ...] = ()
    contacts: tuple[ContactConfig, ...] = ()
    wearer: WearerConfig = WearerConfig()
    cases: dict[str, CaseConfig] = Field(default_factory=dict)
    mass_sweep_percent_bm: tuple[ranged("mass_percent_bm"), ...] = (5.0, 10.0, 15.0, 20.0)

    @field_validator("gravity_m_s2")
    @classmethod
    def _gravity(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        problem = quantity_problem("gravity_m_s2", math.sqrt(sum(x * x for x in value)))
        if problem is not None:
            raise RangeError(f"{list(value)}: |g| = {problem}")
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
        if self.planner.plan.peak_guard and (self.planner.kind == "held" or self.objective):
            raise ValueError(
                "planner.plan.peak_guard: value True is not allowed "
                + (
                    "with planner.kind 'held'"
                    if self.planner.kind == "held"
                    else "with an objective"
                )
                + "; allowed: a receding planner (rh_*) minimising |M| about T10"
            )
        if self.planner.plan.peak_ratchet and not self.planner.plan.peak_guard:
            raise ValueError(
                "planner.plan.peak_ratchet: value True is not allowed without the peak guard; "
                "allowed: false, or true with planner.plan.peak_guard: true"
            )
        if self.planner.plan.sensed_guard and not self.planner.plan.peak_guard:
            raise ValueError(
                "planner.plan.sensed_guard: value True is not allowed without the peak guard; "
                "allowed: false, or true with planner.plan.peak_guard: true"
            )
        if self.planner.plan.first_steps and self.planner.kind == "held":
            raise ValueError(
                f"planner.plan.first_steps: value {self.planner.plan.first_steps} is not "
                "allowed with planner.kind 'held'; allowed: 0, or a receding planner (rh_*)"
            )
        if self.planner.plan.first_polish and not self.planner.plan.first_steps:
            raise ValueError(
                f"planner.plan.first_polish: value {self.planner.plan.first_polish} is not "
                "allowed with planner.plan.first_steps 0; allowed: 0, or first_steps > 0 "
                "(it polishes the first plan's descents)"
            )
        plan = self.planner.plan
        if plan.first_linesearch != "zoom" and not (
            plan.first_steps and (plan.first_solver == "lbfgs" or plan.first_polish)
        ):
            raise ValueError(
                f"planner.plan.first_linesearch: value {plan.first_linesearch!r} is not "
                "allowed without L-BFGS iterations in the first plan; allowed: 'zoom', or "
                "first_steps > 0 with first_solver 'lbfgs' or first_polish > 0"
            )
        self._check_loads()
        self._check_wearer()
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

    def _check_loads(self) -> None:
        """Payloads and contacts against the limbs and the episode (one line each)."""
        names = self.limb_names
        episode_s = self.planner.n_steps * self.planner.control_period_s
        loads = [("payloads", i, x) for i, x in enumerate(self.payloads)]
        loads += [("contacts", i, x) for i, x in enumerate(self.contacts)]
        for section, i, load in loads:
            where = f"{section}[{i}]"
            if load.limb not in names:
                raise ValueError(f"{where}.limb: {load.limb!r} is not a limb; allowed: {names}")
            if load.limb in [names[j] for j in self.fixed_limbs]:
                raise ValueError(
                    f"{where}.limb: {load.limb!r} is a fixed joint; allowed: a limb that moves"
                )
            times = (
                [("pick_s", load.pick_s), ("place_s", load.place_s)]
                if section == "payloads"
                else [("start_s", load.start_s), ("end_s", load.end_s)]
            )
            for field, value in times:
                last = field in ("place_s", "end_s")
                if value is not None and (value > episode_s if last else value >= episode_s):
                    raise ValueError(
                        f"{where}.{field}: value {value:g} is outside the episode; allowed: "
                        f"0 to {episode_s:g} s ({self.planner.n_steps} steps of "
                        f"{self.planner.control_period_s:g} s)"
                    )
            if isinstance(load.at, str) and load.at != "tip" and self.model is None:
                raise ValueError(
                    f"{where}.at: site {load.at!r} is not allowed without an MJCF 'model'; "
                    "allowed: 'tip' or a distance from the pivot (m)"
                )
            if self.model is not None and not (isinstance(load.at, str) and load.at != "tip"):
                raise ValueError(
                    f"{where}.at: {load.at!r} is not allowed with an MJCF 'model'; allowed: "
                    "the name of a site of the model on that limb"
                )
            if not load.known and self.backend == "mjx" and self.planner.kind != "held":
                if self.planner.mjx_scoring == "quadratic":
                    raise ValueError(
                        f"{where}.known: value False is not allowed with a receding planner "
                        "on an MJX model with mjx_scoring 'quadratic' (its model of every "
                        "window is fitted once per episode, so it would see the load in "
                        "advance); allowed: true, or planner.mjx_scoring: exact"
                    )

    def _check_wearer(self) -> None:
        """The trunk's motion and sensing against the episode, the model and the planner.

        The config's ``wearer`` and each case's own.
        """
        self._check_one_wearer("wearer", self.wearer)
        for name, case in self.cases.items():
            if case.wearer is not None:
                self._check_one_wearer(f"cases.{name}.wearer", case.wearer)

    def _check_one_wearer(self, where: str, wearer) -> None:
        motion, sensing = wearer.motion, wearer.sensing
        episode_s = self.planner.n_steps * self.planner.control_period_s
        if motion is not None and motion.kind == "bend" and motion.start_s >= episode_s:
            raise ValueError(
                f"{where}.motion.start_s: value {motion.start_s:g} is outside the episode; "
                f"allowed: 0 to {episode_s:g} s"
            )
        if motion is not None and motion.kind == "recorded":
            try:
                read_motion_file(motion_path(self, motion), self.planner)
            except ValueError as error:
                raise ValueError(f"{where}.motion.file: {error}") from None
        if sensing.future != "known" and motion is None:
            raise ValueError(
                f"{where}.sensing.future: value {sensing.future!r} is not allowed without "
                f"{where}.motion; allowed: 'known' (a still trunk has nothing to sense)"
            )
        if sensing.future != "known" and self.planner.kind == "held":  # no plan to hedge
            if sensing.hedge > 0:
                raise ValueError(
                    f"{where}.sensing.hedge: value {sensing.hedge:g} is not allowed with "
                    f"planner.kind 'held' (it has no plan to score on the hedges); allowed: 0, "
                    "or a receding planner (rh_*)"
                )
            if sensing.hedge_postures:
                raise ValueError(
                    f"{where}.sensing.hedge_postures: {len(sensing.hedge_postures)} postures "
                    "are not allowed with planner.kind 'held' (it has no plan to score on the "
                    "hedges); allowed: none, or a receding planner (rh_*)"
                )
        unknown = sensing.future != "known" or sensing.disturbance_future != "known"
        if (
            unknown
            and self.backend == "mjx"
            and self.planner.kind != "held"
            and self.planner.mjx_scoring == "quadratic"
        ):
            raise ValueError(
                f"{where}.sensing: a future that is not known is not allowed with a receding "
                "planner on an MJX model with mjx_scoring 'quadratic' (its model of every "
                "window is fitted once per episode, so it would see the future); allowed: "
                "future and disturbance_future 'known', or planner.mjx_scoring: exact"
            )

    def _warn_suspicious(self) -> None:
        """One warning per legal but unlikely value (a fraction for a percent, ...)."""
        for i, limb in enumerate(self.limbs):
            if limb.mass_percent_bm is not None:
                warn_if_suspicious(
                    "mass_percent_bm", f"limbs[{i}].mass_percent_bm", limb.mass_percent_bm
                )
        for field in ("alpha_max_deg_s2", "delta_max_deg"):
            warn_if_suspicious(field, f"planner.{field}", getattr(self.planner, field))
        if self.planner.kind == "held":  # the receding plan's fields mean nothing to it
            default = PlanConfig()
            for field in PlanConfig.model_fields:
                value = getattr(self.planner.plan, field)
                if value != getattr(default, field):
                    warnings.warn(
                        f"planner.plan.{field}: value {value!r} is ignored by planner.kind "
                        "'held' (it holds one acceleration over planner.horizon periods); "
                        "the receding planners (rh_*) use it",
                        SuspiciousValueWarning,
                        stacklevel=2,
                    )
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


def flat_overrides(tree: Mapping[str, object], prefix: str = "") -> dict[str, object]:
    """A nested mapping (a YAML section) as the dotted paths :func:`replace` takes.

    ``flat_overrides({"plan": {"horizon_s": 2.5}}, "planner.")`` is
    ``{"planner.plan.horizon_s": 2.5}``: a section merged into a config's field by field
    (``replace(config, flat_overrides(yaml_planner, "planner."))``).
    """
    out: dict[str, object] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            out.update(flat_overrides(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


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

"""From a validated config to the numbers the core computes with (SI units only).

Three kinds of object, never mixed:

* :class:`System`: the limbs' geometry and masses, a pytree of arrays (traced under jit, so
  sweeps vmap over it);
* :class:`PlannerParams`: the layer's numeric limits and the disturbance motion, a pytree;
* :class:`PlannerConfig`: sizes and modes, frozen and hashable (static under jit).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal, NamedTuple

import jax.numpy as jnp
from jax import Array

from srl_jax.anthropometry import Body, body_from_table
from srl_jax.checks import check_dtype
from srl_jax.config import Config, ConfigError, LimbConfig, validated

__all__ = [
    "PlannerConfig",
    "PlannerParams",
    "System",
    "body_of",
    "build_analytic_system",
    "build_planner",
    "build_system",
    "compensating_in_moving",
    "mount_point",
    "moving",
    "t10_height",
]


class System(NamedTuple):
    """n hinged point-mass limbs worn on the trunk, in the body frame H (origin at T10).

    Attributes:
        pivot: (n, 3) hinge pivots p_i (m).
        axis: (n, 3) unit hinge axes u_i.
        zero_direction: (n, 3) unit directions d_i of the COM at theta = 0, d_i . u_i = 0.
        com_distance: (n,) pivot-to-COM distances l_i = c_i L_i (m).
        mass: (n,) limb masses m_i (kg).
        gravity: (3,) gravitational acceleration g in H (m/s^2).
    """

    pivot: Array
    axis: Array
    zero_direction: Array
    com_distance: Array
    mass: Array
    gravity: Array

    @property
    def n_limbs(self) -> int:
        """Number of limbs n."""
        return self.mass.shape[-1]


class PlannerParams(NamedTuple):
    """The numeric side of the compensation layer (SI units; traced, so sweepable).

    Attributes:
        alpha_max: () box on the compensating accelerations (rad/s^2).
        delta_max: () deviation band around the nominal trajectories (rad).
        dt: () control period (s).
        rate_threshold: () nominal |M| rise rate that activates ``rate`` mode (N m/s).
        sampler_std: () std of the Gaussian samplers as a fraction of alpha_max.
        sampler_temperature: () MPPI temperature lambda (N m).
        refine_learning_rate: () learning rate of the refinement optimiser.
        disturbance_target: () final angle of the disturbing limb (rad).
        disturbance_duration: () time it takes to get there from rest (s).
        objective: the numbers of the objective's terms
            (:class:`srl_jax.objective.Objective`); None: |M| about T10.
    """

    alpha_max: Array
    delta_max: Array
    dt: Array
    rate_threshold: Array
    sampler_std: Array
    sampler_temperature: Array
    refine_learning_rate: Array
    disturbance_target: Array
    disturbance_duration: Array
    objective: Any = None


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """The static side of the layer: sizes and modes (hashable; static under jit).

    Attributes:
        n_candidates: candidates scored per control step, N.
        horizon: control periods each candidate is held and scored over, H.
        n_steps: control steps per episode.
        feasibility: ``braking`` (band + stopping condition) or ``paper`` (band only).
        activation: ``always`` or ``rate``.
        compensating: indices of the limbs the layer may change.
        disturbing: index of the limb whose sudden motion is compensated.
        fixed: indices of joints that hold their nominal (at rest at 0).
        passive: indices of limbs that move on their nominal (constant velocity from the
            scenario's state) and that the layer does not change. A :class:`Scenario`
            holds the state of the *moving* limbs, :func:`moving` (compensating and
            passive, in limb order).
        sampler: ``uniform`` (the paper), ``mppi`` or ``cem``.
        cem_iterations: CEM rounds per step (the N candidates are split between them).
        cem_elite_fraction: CEM's elite fraction of a round.
        refine_steps: projected optax steps after sampling (0: off).
        refine_optimizer: ``sgd``, ``adam`` or ``rmsprop``.
        kind: the planner, a name of :data:`srl_jax.planners.PLANNERS` (``held``: the
            paper's; ``rh_*``: receding horizon, whose window is ``horizon`` periods).
        knot_periods: control periods between a receding plan's knots.
        interpolation: how a receding plan's knots are interpolated (``zoh``, ``linear``,
            ``cubic``).
        probe_fraction: a receding planner's probe plans, fraction of alpha_max (0: none).
        objective: the kinds of the objective's terms, in config order
            (:mod:`srl_jax.objective`); empty: |M| about T10, the paper's.
        mjx_scoring: how an MJX model scores candidates (:mod:`srl_jax.mjx_scoring`):
            ``quadratic`` (the held planner: a few inverse-dynamics calls a step; receding
            planners: a :class:`~srl_jax.mjx_scoring.WindowModel` per episode to search on)
            or ``exact`` (one per candidate or plan period, the reference).
    """

    n_candidates: int = 3000
    horizon: int = 1
    n_steps: int = 250
    feasibility: Literal["braking", "paper"] = "braking"
    activation: Literal["always", "rate"] = "always"
    compensating: tuple[int, ...] = (0, 2, 3)
    disturbing: int = 1
    fixed: tuple[int, ...] = ()
    passive: tuple[int, ...] = ()
    sampler: Literal["uniform", "mppi", "cem"] = "uniform"
    cem_iterations: int = 5
    cem_elite_fraction: float = 0.1
    refine_steps: int = 0
    refine_optimizer: str = "adam"
    kind: str = "held"
    knot_periods: int = 10
    interpolation: Literal["zoh", "linear", "cubic"] = "zoh"
    probe_fraction: float = 0.0
    objective: tuple[str, ...] = ()
    mjx_scoring: Literal["quadratic", "exact"] = "quadratic"


def moving(config: PlannerConfig) -> tuple[int, ...]:
    """The limbs a :class:`~srl_jax.rollout.Scenario` describes: compensating and passive.

    In limb order; without passive limbs, ``config.compensating`` as it is.
    """
    return (
        tuple(sorted(config.compensating + config.passive))
        if config.passive
        else config.compensating
    )


def compensating_in_moving(config: PlannerConfig) -> tuple[int, ...]:
    """Where the compensating limbs sit among :func:`moving`'s (positions in a Scenario)."""
    limbs = moving(config)
    return tuple(limbs.index(i) for i in config.compensating)


def body_of(config: Config) -> Body:
    """The human body of a config: its table row with the config's overrides applied."""
    return body_from_table(config.human.percentile)._replace(**config.human.overrides)


def t10_height(config: Config, body: Body | None = None) -> float:
    """Height of T10 above the floor (m): explicit, or fraction x stature, rounded.

    ``body``: the wearer (default: the config's, :func:`body_of`).
    """
    human = config.human
    if human.t10_height_m is not None:
        return human.t10_height_m
    estimate = human.t10_height_fraction * (body or body_of(config)).stature
    step = human.t10_height_rounding_m
    return round(estimate / step) * step if step > 0 else estimate


def mount_point(body: Body, mount: str, t10_height: float, harness_offset: float) -> tuple:
    """Pivot of a named mount in H (SPEC section 4): shoulders or iliac crests, behind T10."""
    level, side = mount.split("_")
    if level == "upper":
        height, breadth = body.acromial_height, body.biacromial_breadth
    else:
        height, breadth = body.iliocristale_height, body.hip_breadth
    sign = -1.0 if side == "right" else 1.0
    return (-harness_offset, sign * breadth / 2.0, height - t10_height)


def _limb_numbers(limb: LimbConfig, body: Body, t10: float, offset: float) -> dict:
    pivot = limb.pivot_m or mount_point(body, limb.mount, t10, offset)
    length = body.thumb_tip_reach if limb.length == "thumb_tip_reach" else limb.length
    mass = limb.mass_kg if limb.mass_kg is not None else limb.mass_percent_bm / 100 * body.body_mass
    return dict(
        pivot=pivot,
        axis=limb.axis,
        zero_direction=limb.zero_direction,
        com_distance=limb.com_fraction * length,
        mass=mass,
    )


def build_system(config: Config, *, dtype=None):
    """The system of a config, for its backend.

    ``backend: analytic`` gives the :class:`System` pytree (SI units); ``backend: mjx`` the
    :class:`~srl_jax.mjx_backend.MjxSystem` of the same system's MJCF.

    Args:
        config: a validated config (see :func:`srl_jax.load_config`), or its path.
        dtype: array dtype; default JAX's default float (float32, or float64 with x64).
    """
    config, dtype = validated(config), check_dtype(dtype)
    if config.model is not None:
        return _mjcf_system(config)
    system = build_analytic_system(config, dtype=dtype)
    if config.backend == "mjx":
        from srl_jax.mjx_backend import mjx_system

        return mjx_system(system)
    return system


def mjcf_path(config: Config):
    """The path of a config's model file (relative to the config file's folder)."""
    from srl_jax.models import model_path

    return model_path(config)


_WARNED: set[tuple[str, float]] = set()


def _mjcf_system(config: Config):
    import warnings

    from srl_jax.checks import SuspiciousValueWarning
    from srl_jax.mjx_backend import mjx_system_from_model
    from srl_jax.models import ModelError, compiled_model, inertia_warnings

    path = mjcf_path(config)
    try:
        model, sensors = compiled_model(config)
        system = mjx_system_from_model(model, sensors)
    except (ModelError, ValueError) as error:
        raise ConfigError(f"{config.source}: model: {path}: {error}") from None
    stamp = (str(path.resolve()), path.stat().st_mtime)
    if stamp not in _WARNED:  # once per model file (as it is now)
        _WARNED.add(stamp)
        for line in inertia_warnings(model):
            warnings.warn(f"{path}: {line}", SuspiciousValueWarning, stacklevel=3)
    if list(system.joint_names) != config.limb_names:
        raise ConfigError(
            f"{config.source}: joints: names {config.limb_names} are not allowed; allowed: "
            f"the model's joints in qpos order, {list(system.joint_names)}"
        )
    return system


def build_analytic_system(config: Config, *, dtype=None, body: Body | None = None) -> System:
    """The closed-form :class:`System` pytree of a config, whatever its backend.

    ``body``: the wearer, in place of the config's (a population sweep's subject).
    """
    if config.model is not None:
        raise ConfigError(
            f"{config.source}: model: an MJCF model has no closed form; "
            "allowed: a config with 'limbs'"
        )
    body = body or body_of(config)
    t10 = t10_height(config, body)
    rows = [_limb_numbers(limb, body, t10, config.human.harness_offset_m) for limb in config.limbs]
    for name, row in zip((limb.name for limb in config.limbs), rows, strict=True):
        if not all(math.isfinite(x) for x in (*row["pivot"], row["mass"], row["com_distance"])):
            raise ConfigError(f"{config.source}: limbs[{name}]: derived geometry is not finite")
    stack = {key: jnp.asarray([row[key] for row in rows], dtype=dtype) for key in rows[0]}
    return System(**stack, gravity=jnp.asarray(config.gravity_m_s2, dtype=dtype))


def build_planner(
    config: Config, *, dtype=None, body: Body | None = None
) -> tuple[PlannerConfig, PlannerParams]:
    """The static :class:`PlannerConfig` and numeric :class:`PlannerParams` of a config.

    ``body``: the wearer whose anthropometry the objective's terms use (default: the
    config's).
    """
    from srl_jax.objective import build_objective

    config, dtype = validated(config), check_dtype(dtype)
    p = config.planner
    horizon, knot_periods = p.horizon, 10
    if p.kind != "held":
        horizon = max(1, round(p.plan.horizon_s / p.control_period_s))
        knot_periods = max(1, round(p.plan.knot_period_s / p.control_period_s))
    static = PlannerConfig(
        n_candidates=p.n_candidates,
        horizon=horizon,
        n_steps=p.n_steps,
        feasibility=p.feasibility,
        activation=p.activation,
        compensating=config.compensating_limbs,
        disturbing=config.disturbing_limb,
        fixed=config.fixed_limbs,
        passive=config.passive_limbs,
        sampler=p.sampler.kind,
        cem_iterations=p.sampler.cem_iterations,
        cem_elite_fraction=p.sampler.cem_elite_fraction,
        refine_steps=p.refine.steps,
        refine_optimizer=p.refine.optimizer,
        kind=p.kind,
        knot_periods=knot_periods,
        interpolation=p.plan.interpolation,
        probe_fraction=p.plan.probe_fraction,
        objective=tuple(t.kind for t in config.objective.terms) if config.objective else (),
        mjx_scoring=p.mjx_scoring,
    )
    alpha_max, delta_max = p.alpha_max_deg_s2, p.delta_max_deg
    joints = config.joint_list
    if any(j.alpha_max_deg_s2 is not None or j.delta_max_deg is not None for j in joints):
        # Per-joint limits of an MJCF model: (c,) arrays, compensating joints in order.
        comp = [joints[i] for i in config.compensating_limbs]
        alpha_max = [j.alpha_max_deg_s2 or p.alpha_max_deg_s2 for j in comp]
        delta_max = [j.delta_max_deg or p.delta_max_deg for j in comp]
    params = PlannerParams(
        alpha_max=jnp.deg2rad(jnp.asarray(alpha_max, dtype=dtype)),
        delta_max=jnp.deg2rad(jnp.asarray(delta_max, dtype=dtype)),
        dt=jnp.asarray(p.control_period_s, dtype=dtype),
        rate_threshold=jnp.asarray(p.rate_threshold_nm_s, dtype=dtype),
        sampler_std=jnp.asarray(p.sampler.std_fraction, dtype=dtype),
        sampler_temperature=jnp.asarray(p.sampler.temperature_nm, dtype=dtype),
        refine_learning_rate=jnp.asarray(p.refine.learning_rate, dtype=dtype),
        disturbance_target=jnp.asarray(math.radians(config.disturbance.target_deg), dtype=dtype),
        disturbance_duration=jnp.asarray(config.disturbance.duration_s, dtype=dtype),
        objective=build_objective(config, body=body, dtype=dtype),
    )
    return static, params

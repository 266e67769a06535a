"""From a validated config to the numbers the core computes with (SI units only).

Three kinds of object, never mixed:

* :class:`System`: the limbs' geometry and masses, a pytree of arrays (traced under jit, so
  sweeps vmap over it);
* :class:`PlannerParams`: the layer's numeric limits and the disturbance motion, a pytree;
* :class:`PlannerConfig`: sizes and modes, frozen and hashable (static under jit).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax.numpy as jnp

from srl_jax.core.checks import ModelError, SuspiciousValueWarning, check_dtype
from srl_jax.core.types import LoadSchedule, PlannerConfig, PlannerParams, System
from srl_jax.physics.mjcf import to_mjcf
from srl_jax.physics.mjx_backend import mjx_system, mjx_system_from_model
from srl_jax.physics.trunk import TrunkSchedule
from srl_jax.setup.anthropometry import Body, body_from_table
from srl_jax.setup.balance import body_model
from srl_jax.setup.config import Config, ConfigError, LimbConfig, validated
from srl_jax.setup.models import compiled_model, inertia_warnings, model_path
from srl_jax.setup.motion_file import motion_path, read_motion_file
from srl_jax.setup.sections import BalanceConfig
from srl_jax.task.objective import TERMS, Objective

__all__ = [
    "Built",
    "build",
    "body_of",
    "build_objective",
    "build_analytic_system",
    "build_loads",
    "build_planner",
    "build_system",
    "build_trunk",
    "build_valid",
    "l5s1_height",
    "mount_point",
    "t10_height",
    "trunk_pivot",
]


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
    :class:`~srl_jax.physics.mjx_backend.MjxSystem` of the same system's MJCF.

    Args:
        config: a validated config (see :func:`srl_jax.load_config`), or its path.
        dtype: array dtype; default JAX's default float (float32, or float64 with x64).
    """
    return _system_of(validated(config), check_dtype(dtype))


def _system_of(config: Config, dtype):
    if config.model is not None:
        return _mjcf_system(config)
    system = build_analytic_system(config, dtype=dtype)
    if config.backend == "mjx":
        body = body_of(config)
        pivot = None if config.wearer.motion is None else trunk_pivot(config, body)
        return mjx_system(system, _load_sites(config, body), trunk_pivot=pivot)
    return system


def _loads_of(config: Config):
    """Every payload, then every contact: (section, index, entry)."""
    return [("payloads", i, x) for i, x in enumerate(config.payloads)] + [
        ("contacts", i, x) for i, x in enumerate(config.contacts)
    ]


def _load_sites(config: Config, body: Body) -> tuple[tuple[int, float], ...]:
    """(limb, distance from its pivot) of each load of a config with ``limbs``.

    Raises:
        ConfigError: a point beyond the limb (past its length).
    """
    names = config.limb_names
    out = []
    for section, i, load in _loads_of(config):
        limb = config.limbs[names.index(load.limb)]
        length = body.thumb_tip_reach if limb.length == "thumb_tip_reach" else limb.length
        if load.at != "tip" and load.at > length:
            raise ConfigError(
                f"{config.source}: {section}[{i}].at: value {load.at:g} is beyond the limb; "
                f"allowed: 'tip' or 0 to {length:g} m (limb {load.limb!r}'s length)"
            )
        out.append((names.index(load.limb), length if load.at == "tip" else float(load.at)))
    return tuple(out)


def _model_places(config: Config, model) -> list[tuple[int, int]]:
    """(site, body) of each load of an MJCF config, in its compiled model.

    Raises:
        ConfigError: a site the model lacks, or one its limb's joint does not move.
    """
    import mujoco

    names = config.limb_names
    out = []
    for section, i, load in _loads_of(config):
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, load.at)
        if site < 0:
            sites = [model.site(k).name for k in range(model.nsite)]
            raise ConfigError(
                f"{config.source}: {section}[{i}].at: site {load.at!r} is not in the model; "
                f"allowed: {sites}"
            )
        body = int(model.site_bodyid[site])
        joint_body = int(model.jnt_bodyid[names.index(load.limb)])
        chain = body
        while chain not in (0, joint_body):
            chain = int(model.body_parentid[chain])
        if chain != joint_body:
            raise ConfigError(
                f"{config.source}: {section}[{i}].at: site {load.at!r} is not moved by "
                f"joint {load.limb!r}; allowed: a site on that joint's body or below it"
            )
        out.append((site, body))
    return out


def build_loads(config: Config, *, dtype=None, body: Body | None = None) -> LoadSchedule | None:
    """The :class:`~srl_jax.core.types.LoadSchedule` of a config's payloads and contacts.

    None without any. Payloads first, then contacts, in config order. ``body``: the wearer
    (a tip's distance is the limb's length, the thumb-tip reach by default).
    """
    config = validated(config)
    return _loads_schedule(config, check_dtype(dtype), body)


def _loads_schedule(config: Config, dtype, body: Body | None) -> LoadSchedule | None:
    loads = _loads_of(config)
    if not loads:
        return None
    names = config.limb_names
    if config.model is not None:
        model, _ = compiled_model(config, _model_pivot(config))
        places = _model_places(config, model)
        distance = [0.0] * len(loads)
    else:
        import mujoco

        body = body or body_of(config)
        sites = _load_sites(config, body)
        distance = [d for _, d in sites]
        places = [(-1, -1)] * len(loads)
        if config.backend == "mjx":
            xml = to_mjcf(build_analytic_system(config, body=body), load_sites=sites)
            model = mujoco.MjModel.from_xml_string(xml)
            places = []
            for j in range(len(loads)):
                site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"load{j}")
                places.append((site, int(model.site_bodyid[site])))
    mass, force, start, end, ramp, frame = [], [], [], [], [], []
    for section, _, load in loads:
        if section == "payloads":
            mass.append(load.mass_kg)
            force.append((0.0, 0.0, 0.0))
            start.append(load.pick_s)
            end.append(math.inf if load.place_s is None else load.place_s)
            ramp.append(0.0)
            frame.append("world")
        else:
            mass.append(0.0)
            force.append(load.force_n)
            start.append(load.start_s)
            end.append(load.end_s)
            ramp.append(load.ramp_s)
            frame.append(load.frame)

    def array(x):
        return jnp.asarray(x, dtype=dtype)

    return LoadSchedule(
        mass=array(mass),
        force=array(force).reshape(len(loads), 3),
        distance=array(distance),
        start=array(start),
        end=array(end),
        ramp=array(ramp),
        limb=tuple(names.index(load.limb) for _, _, load in loads),
        site=tuple(s for s, _ in places),
        body=tuple(b for _, b in places),
        frame=tuple(frame),
        known=tuple(bool(load.known) for _, _, load in loads),
    )


def mjcf_path(config: Config):
    """The path of a config's model file (relative to the config file's folder)."""
    return model_path(config)


_WARNED: set[tuple[str, float]] = set()


def _mjcf_system(config: Config):
    import warnings

    path = mjcf_path(config)
    try:
        model, sensors = compiled_model(config, _model_pivot(config))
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
    return _planner_of(validated(config), check_dtype(dtype), body)


def _planner_of(config: Config, dtype, body: Body | None) -> tuple[PlannerConfig, PlannerParams]:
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
        peak_guard=p.plan.peak_guard,
        peak_ratchet=p.plan.peak_ratchet,
        sensed_guard=p.plan.sensed_guard,
        first_steps=p.plan.first_steps,
        first_solver=p.plan.first_solver,
        first_polish=p.plan.first_polish,
        first_linesearch=p.plan.first_linesearch,
        objective=tuple(t.kind for t in config.objective.terms) if config.objective else (),
        mjx_scoring=p.mjx_scoring,
        disturbance_future=config.wearer.sensing.disturbance_future,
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
        loads=_loads_schedule(config, dtype, body),
        trunk=_trunk_schedule(config, dtype, body),
        balance=_body_model(config, dtype, body),
    )
    return static, params


def _model_pivot(config: Config):
    """The trunk's pivot for a config's MJCF model, where the trunk moves (None: still)."""
    return None if config.wearer.motion is None else trunk_pivot(config)


def trunk_pivot(config: Config, body: Body | None = None) -> tuple[float, float, float]:
    """The point of H (m) the wearer's trunk turns about: ``pivot_m``, or L5/S1."""
    motion = config.wearer.motion
    if motion is not None and motion.pivot_m is not None:
        return tuple(motion.pivot_m)
    body = body or body_of(config)
    return (0.0, 0.0, l5s1_height(config, body) - t10_height(config, body))


def smoothed(x, sigma: float):
    """The samples x (K, ...) smoothed along their first axis by a Gaussian of ``sigma`` samples.

    Zero phase, the ends padded with their values; ``sigma`` 0 returns x. A recorded
    motion's rates and accelerations are central differences of it: without smoothing, a
    reading's jitter of e on a period dt becomes accelerations of order e / dt^2.
    """
    import numpy as np

    if sigma <= 0:
        return x
    half = int(math.ceil(4 * sigma))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    k /= k.sum()
    padded = np.concatenate([np.repeat(x[:1], half, 0), x, np.repeat(x[-1:], half, 0)])
    return np.stack([np.convolve(padded[:, i], k, mode="valid") for i in range(x.shape[1])], -1)


def _trunk_schedule(config: Config, dtype, body: Body | None) -> TrunkSchedule | None:
    """The :class:`~srl_jax.physics.trunk.TrunkSchedule` of ``wearer`` (None: still)."""
    import jax
    import numpy as np

    motion, sensing = config.wearer.motion, config.wearer.sensing
    if motion is None:
        return None
    dt = config.planner.control_period_s

    def array(x):
        return jnp.asarray(x, dtype=dtype)

    table = np.zeros((0, 3, 3))
    if motion.kind == "recorded":
        try:
            t, angles = read_motion_file(motion_path(config), config.planner)
        except ValueError as error:
            raise ConfigError(f"{config.source}: wearer.motion.file: {error}") from None
        grid = np.arange(0.0, t[-1] + 0.5 * dt, dt)
        angle = np.stack([np.interp(grid, t, angles[:, i]) for i in range(3)], -1)
        angle = smoothed(angle, motion.smoothing_s / dt)
        rate = np.gradient(angle, dt, axis=0)
        table = np.stack([angle, rate, np.gradient(rate, dt, axis=0)], -1)
    return TrunkSchedule(
        target=array(np.deg2rad([motion.flexion_deg, motion.lateral_deg, motion.axial_deg])),
        start=array(motion.start_s),
        duration=array(motion.duration_s),
        hold=array(motion.hold_s),
        amplitude=array(np.deg2rad(motion.amplitude_deg)),
        period=array(motion.period_s),
        table=array(table),
        table_dt=array(dt),
        pivot=array(trunk_pivot(config, body)),
        estimate=array(np.zeros((0, 3, 2))),
        estimate_lag=array(0.0),
        rate_time=array(sensing.rate_time_s),
        rate_std=array(math.radians(sensing.rate_std_deg_s)),
        noise=array(np.deg2rad([sensing.noise_deg, sensing.noise_deg_s])),
        latency=jnp.asarray(sensing.latency_steps, jnp.int32),
        key=jax.random.PRNGKey(sensing.seed),
        kind=motion.kind,
        future=sensing.future,
        postures=array(
            np.asarray(
                [[*np.deg2rad(p.angles_deg), p.duration_s] for p in sensing.hedge_postures],
                float,
            ).reshape(-1, 4)
        ),
        hedge=sensing.hedge,
        hedge_stride=sensing.hedge_stride,
    )


def _body_model(config: Config, dtype, body: Body | None):
    """The wearer's :class:`~srl_jax.physics.balance.BodyModel` (None: not reported)."""
    wearer = config.wearer
    body_term = config.objective is not None and any(
        TERMS[t.kind].body or TERMS[t.kind].balance for t in config.objective.terms
    )
    if wearer.motion is None and wearer.balance is None and not body_term:
        return None
    balance = wearer.balance or BalanceConfig()
    body = body or body_of(config)
    return body_model(
        body,
        t10_height(config, body),
        trunk_pivot(config, body),
        stance_width=balance.stance_width_m,
        foot_length=balance.foot_length_m,
        margin_threshold=balance.margin_threshold_m,
        dtype=dtype,
    )


def build_trunk(config: Config, *, dtype=None, body: Body | None = None) -> TrunkSchedule | None:
    """The :class:`~srl_jax.physics.trunk.TrunkSchedule` of a config's ``wearer`` (None: still).

    ``body``: the wearer (L5/S1, the default pivot).
    """
    return _trunk_schedule(validated(config), check_dtype(dtype), body)


def l5s1_height(config, body=None) -> float:
    """Height of L5/S1 above the floor (m): explicit, or iliocristale height minus a level."""
    human = config.human
    if human.l5s1_height_m is not None:
        return human.l5s1_height_m
    return (body or body_of(config)).iliocristale_height - human.l5s1_below_iliac_crest_m


def build_objective(config, *, body=None, dtype=None) -> Objective | None:
    """The :class:`Objective` of a config (None without an ``objective``).

    ``body``: the wearer (default: the config's), whose L5/S1, T10 height and weight the
    terms use.
    """
    if config.objective is None:
        return None

    body = body or body_of(config)
    t10 = t10_height(config, body)
    weights, axes, points, jerk, balance = [], [], [], 0.0, []
    for term in config.objective.terms:
        if TERMS[term.kind].balance:
            balance.append(term.weight)
            continue
        if TERMS[term.kind].to_term is None:  # the jerk
            jerk = term.weight
            continue
        default = {
            "t10": (0.0, 0.0, 0.0),
            "l5s1": (0.0, 0.0, l5s1_height(config, body) - t10),
            "floor": (0.0, 0.0, -t10),
        }.get(TERMS[term.kind].point)
        weights.append(term.weight)
        axes.append(term.axis_weights or (1.0, 1.0, 1.0))
        points.append(term.point_m or default)
    g = sum(x * x for x in config.gravity_m_s2) ** 0.5

    def array(x, shape):
        return jnp.asarray(x, dtype).reshape(shape)

    return Objective(
        weight=array(weights, (len(weights),)),
        axis_weights=array(axes, (len(axes), 3)),
        point=array(points, (len(points), 3)),
        body_weight=array(body.body_mass * g, ()),
        jerk_weight=array(jerk, ()),
        balance_weight=array(balance, (len(balance),)),
    )


class Built(NamedTuple):
    """The numeric side of a config: everything the layers below ``setup`` compute with.

    Attributes:
        static: the :class:`~srl_jax.core.types.PlannerConfig` (hashable, static under jit).
        params: the :class:`~srl_jax.core.types.PlannerParams` pytree (traced).
        system: the limbs, a :class:`~srl_jax.core.types.System` or an MJX system.
    """

    static: PlannerConfig
    params: PlannerParams
    system: Any


def build(config: Config, *, dtype=None, body: Body | None = None) -> Built:
    """A config made numbers, validated once: its planner's two parts and its system.

    :func:`build_planner` and :func:`build_system` in one.

    Args:
        config: a config (:func:`srl_jax.load_config`), or its path; validated here.
        dtype: array dtype; default JAX's default float.
        body: the wearer whose anthropometry the objective's terms use (default: the
            config's).
    """
    return build_valid(validated(config), dtype=check_dtype(dtype), body=body)


def build_valid(config: Config, *, dtype, body: Body | None = None) -> Built:
    """:func:`build` of a config its caller has validated already (no second validation).

    For the public entry points of the layers above, which validate their config once.
    """
    static, params = _planner_of(config, dtype, body)
    return Built(static, params, _system_of(config, dtype))

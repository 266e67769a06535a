"""Every pytree and static spec the core computes with (SI units only).

Three kinds of object, never mixed:

* :class:`System`: the limbs' geometry and masses, a pytree of arrays (traced under jit, so
  sweeps vmap over it);
* :class:`PlannerParams`: the layer's numeric limits and the disturbance motion, a pytree;
* :class:`PlannerConfig`: sizes and modes, frozen and hashable (static under jit);

and the states and series that pass between the layers: :class:`Nominal`,
:class:`LayerState`, :class:`StepInfo`, :class:`Scenario` and :class:`Result`. Loads in the
limbs' hands (payloads, forces from the surroundings) are a :class:`LoadSchedule` in the
parameters and, at given times, :class:`PointLoads` in the nominal.

This module imports jax and numpy only.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

__all__ = [
    "LayerState",
    "LoadSchedule",
    "Nominal",
    "PlannerConfig",
    "PlannerParams",
    "PointLoads",
    "Result",
    "Scenario",
    "StepInfo",
    "System",
    "compensating_in_moving",
    "is_analytic",
    "moving",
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
            (:class:`srl_jax.task.objective.Objective`); None: |M| about T10.
        loads: the payloads and contact forces and when they act (:class:`LoadSchedule`);
            None: nothing in the limbs' hands, as the paper.
        trunk: how the wearer's trunk moves and what the planner senses of it
            (:class:`srl_jax.physics.trunk.TrunkSchedule`); None: still, as the paper.
        balance: the wearer's segments and base of support
            (:class:`srl_jax.physics.balance.BodyModel`), for the balance series; None: not
            reported.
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
    loads: Any = None
    trunk: Any = None
    balance: Any = None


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
        peak_guard: a receding planner keeps every plan's predicted |M| at or below the
            uncompensated episode's peak (:mod:`srl_jax.task.window`).
        peak_ratchet: with ``peak_guard``, also at or below the previous step's plan's
            predicted peak (:mod:`srl_jax.planners.receding`).
        sensed_guard: with ``peak_guard``, a future the planner does not know keeps the
            guard, on the uncompensated twin's peak as sensed
            (:func:`srl_jax.control.rollout.sensed_peak`); False: off there.
        first_steps: a receding planner's first plan, descended this many steps from
            every start before the first step (:mod:`srl_jax.planners.receding`; 0: off).
        first_solver: the first plan's descent, ``adam`` or ``lbfgs``.
        first_polish: L-BFGS iterations from the first plan's best descents (0: none).
        first_linesearch: those L-BFGS iterations' line search, ``zoom`` or ``backtracking``.
        objective: the kinds of the objective's terms, in config order
            (:mod:`srl_jax.task.objective`); empty: |M| about T10, the paper's.
        mjx_scoring: how an MJX model scores candidates (:mod:`srl_jax.physics.mjx_scoring`):
            ``quadratic`` (the held planner: a few inverse-dynamics calls a step; receding
            planners: a :class:`~srl_jax.physics.mjx_scoring.WindowModel` per episode to search on)
            or ``exact`` (one per candidate or plan period, the reference).
        disturbance_future: ``known`` (the disturbing limb's motion is known in advance,
            the paper's) or ``predicted`` (seen only as it happens, as when the wearer
            teleoperates it: a planner at t_k takes it at its state at t_k, going on at
            that rate; :func:`srl_jax.control.rollout.paper_nominal`).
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
    peak_guard: bool = False
    peak_ratchet: bool = False
    sensed_guard: bool = False
    first_steps: int = 0
    first_solver: Literal["adam", "lbfgs"] = "adam"
    first_polish: int = 0
    first_linesearch: Literal["zoom", "backtracking"] = "zoom"
    objective: tuple[str, ...] = ()
    mjx_scoring: Literal["quadratic", "exact"] = "quadratic"
    disturbance_future: Literal["known", "predicted"] = "known"


def moving(config: PlannerConfig) -> tuple[int, ...]:
    """The limbs a :class:`~srl_jax.core.types.Scenario` describes: compensating and passive.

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


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["mass", "force", "distance", "trunk"],
    meta_fields=["limb", "site", "body", "frame"],
)
@dataclasses.dataclass(frozen=True)
class PointLoads:
    """Loads at points of the limbs at some instants: payloads held and forces pushing.

    Load j sits on limb (joint) ``limb[j]``: in the closed form at ``distance[j]`` from the
    pivot along the limb's COM line (pivot to tip), on an MJX model at site ``site[j]``
    (of body ``body[j]``). It carries a point mass ``mass`` (a payload held rigidly there:
    it adds m (g - a) at the point, a the point's acceleration) and a force ``force`` from
    the surroundings on the limb, given in the world (``frame[j] == "world"``: H's axes
    when the trunk is upright) or in the limb's frame at the point (``"limb"``: x along the
    limb from pivot to tip, y the direction of increasing angle, z the hinge axis; on an
    MJX model the site's frame). Both reach the trunk through the limb.

    ``trunk``: the wearer's trunk in motion at the same instants
    (:class:`srl_jax.physics.trunk.TrunkState`), or None (still, as the paper's): the
    inertial load of a moving frame, on the limbs and on these points alike. Loads with
    L = 0 and a trunk are the trunk's motion alone.

    Attributes:
        mass: (..., L) payload masses (kg; 0 where none is held).
        force: (..., L, 3) forces on the limbs (N; 0 where none acts).
        distance: (..., L) each point's distance from its limb's pivot (m; closed form).
        trunk: the trunk's :class:`~srl_jax.physics.trunk.TrunkState` ((..., 3) values),
            or None.
        limb, site, body, frame: each load's place (static; ``site`` and ``body`` are -1
            in the closed form).
    """

    mass: Array
    force: Array
    distance: Array
    trunk: Any = None
    limb: tuple[int, ...] = ()
    site: tuple[int, ...] = ()
    body: tuple[int, ...] = ()
    frame: tuple[str, ...] = ()

    @property
    def n_loads(self) -> int:
        """Number of loads L."""
        return len(self.limb)


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["mass", "force", "distance", "start", "end", "ramp"],
    meta_fields=["limb", "site", "body", "frame", "known"],
)
@dataclasses.dataclass(frozen=True)
class LoadSchedule:
    """When each load acts, and how much (the numbers traced, so sweepable).

    Load j acts over [``start[j]``, ``end[j]``) (``end`` inf: to the episode's end), at
    full strength but for a smooth rise over ``ramp[j]`` after ``start`` and the same fall
    before ``end`` (0: a step, as a payload picked up). ``known[j]`` (static): whether the
    planner sees it in advance (part of the robot's own task) or only when it happens.
    The places are :class:`PointLoads`'.

    Attributes:
        mass: (L,) payload masses (kg).
        force: (L, 3) forces (N).
        distance: (L,) each point's distance from its limb's pivot (m; closed form).
        start, end, ramp: (L,) times (s).
    """

    mass: Array
    force: Array
    distance: Array
    start: Array
    end: Array
    ramp: Array
    limb: tuple[int, ...] = ()
    site: tuple[int, ...] = ()
    body: tuple[int, ...] = ()
    frame: tuple[str, ...] = ()
    known: tuple[bool, ...] = ()

    @property
    def n_loads(self) -> int:
        """Number of loads L."""
        return len(self.limb)


class Nominal(NamedTuple):
    """The planned motion of every limb at t_k + j dt, j = 0..H: arrays (H + 1, n).

    For the limbs the layer does not change this is their actual motion. ``load``: the
    :class:`PointLoads` at the same rows ((H + 1, L) values) as the planner expects them,
    with the trunk's motion if it moves (``load.trunk``), or None (nothing held, a still
    trunk).
    """

    theta: Array
    omega: Array
    alpha: Array
    load: Any = None


class LayerState(NamedTuple):
    """What the layer carries between steps.

    Attributes:
        key: PRNG key, split at the top of every step.
        previous: (c,) the previous step's choice (candidate 1).
        plan: the planner's own state (``()`` for the paper's; a receding plan's knots).
    """

    key: Array
    previous: Array
    plan: Any = ()


class StepInfo(NamedTuple):
    """What a step reports besides its choice.

    Attributes:
        cost: () horizon-mean |M| of the choice (N m; +inf for a fallback).
        n_feasible: () number of feasible candidates.
        active: () whether the layer optimised (False: nominal or return-to-nominal).
        fallback: () whether no candidate was feasible and the limbs braked.
        invalid: () whether the measured state or the nominal was not finite (NaN, inf):
            the step then returns the nominal acceleration (0 where that is not finite
            either) and keeps the layer's state, so it never returns a non-finite value.
    """

    cost: Array
    n_feasible: Array
    active: Array
    fallback: Array
    invalid: Array = False


class Scenario(NamedTuple):
    """One episode's initial conditions (SI units).

    The arrays hold one value per *moving* limb (:func:`srl_jax.core.types.moving`: the
    compensating limbs and the passive ones, in limb order; without passive limbs, the
    compensating limbs). A passive limb follows its nominal from ``theta0``/``omega0``.

    Attributes:
        theta0: (m,) nominal initial angles of the moving limbs (rad).
        omega0: (m,) nominal (constant) rates of the moving limbs (rad/s).
        compensate: () whether the layer runs.
        theta_start: (m,) actual initial angles (usually ``theta0``; a passive limb's is
            not used).
        omega_start: (m,) actual initial rates (usually ``omega0``).
    """

    theta0: Array
    omega0: Array
    compensate: Array
    theta_start: Array
    omega_start: Array

    @classmethod
    def on_nominal(cls, theta0, omega0, compensate=True, dtype=None) -> Scenario:
        """A scenario whose limbs start on their nominal trajectories."""
        theta0 = jnp.asarray(theta0, dtype=dtype)
        omega0 = jnp.asarray(omega0, dtype=dtype)
        return cls(theta0, omega0, jnp.asarray(compensate), theta0, omega0)


class Result(NamedTuple):
    """An episode's time series (k = 0..n_steps-1); angles in rad, moments in N m.

    Attributes:
        t: (T,) times t_k (s).
        theta, omega, alpha: (T, n) every limb's state and applied acceleration.
        theta_nominal: (T, n) the nominal angles (the disturbance follows its own motion).
        moment: (T, 3) M(t_k) in H.
        moment_norm: (T,) |M(t_k)|.
        moment_norm_off: (T,) |M(t_k)| of the uncompensated twin: the same start, the
            compensating limbs keeping their nominal acceleration
            (:func:`uncompensated`), for comparison (e.g. :func:`srl_jax.plot`).
        cost: (T,) the layer's horizon-mean |M| of each choice (+inf where it did not choose).
        n_feasible: (T,) feasible candidates per step.
        active: (T,) whether the layer optimised.
        fallback: (T,) whether it had to brake.
        compensating: (n,) which limbs the layer may change (the others follow their
            nominal motion).
        trunk: (T, 3) the wearer's trunk angles (flexion, lateral, axial; rad) where it
            moves (:mod:`srl_jax.physics.trunk`), else None.
        com_support: (T,) the whole body's centre of mass from the support's centre,
            horizontally (m; :mod:`srl_jax.physics.balance`), where the balance is reported.
        margin: (T,) the margin of stability (m; Hof et al. 2005).
        lumbar_total: (T,) |the moment at L5/S1 of the wearer's upper body and the robot|
            (N m).
    """

    t: Array
    theta: Array
    omega: Array
    alpha: Array
    theta_nominal: Array
    moment: Array
    moment_norm: Array
    moment_norm_off: Array
    cost: Array
    n_feasible: Array
    active: Array
    fallback: Array
    compensating: Array
    trunk: Array | None = None
    com_support: Array | None = None
    margin: Array | None = None
    lumbar_total: Array | None = None

    def to_xarray(self, config=None):
        """This episode as a labelled :class:`xarray.Dataset` (dims step, limb, axis).

        Angles in degrees, units and descriptions in attrs; give the config for the limb
        names and roles (see :func:`srl_jax.io.results.result_dataset`).
        """
        # The two upward imports of the package (import-linter's ignore_imports): a
        # convenience method of the core's Result that calls the io layer at call time.
        from srl_jax.io.results import result_dataset

        return result_dataset(self, config)

    def plot(self, config=None, **kwargs):
        """Draw the episode (:func:`srl_jax.plot`); returns the figure.

        The |M| profile with and without compensation, and the compensating limbs' angles
        in their bands.
        """
        from srl_jax.io.figures import plot

        return plot(self, config, **kwargs)


def is_analytic(system) -> bool:
    """Whether ``system`` is the closed-form :class:`System` (else an MJX backend's).

    The package itself asks ``srl_jax.physics.backend.backend_of(system)``; this stays for
    callers that only need the type.
    """
    return isinstance(system, System)

r"""The task: the cost and the constraints of the compensating limbs' motion (hydrax's ``Task``).

One :class:`Task` serves every consumer: the held planner's step (:mod:`srl_jax.task.step`),
a receding plan's window (:mod:`srl_jax.task.window`) and the offline optimum
(:mod:`srl_jax.control.offline`). A planner maps its decision (one held acceleration, a
plan's knots, the whole sequence) to the compensating limbs' states and asks the task what
they cost and whether they are allowed. The task is built over R rows of the nominal motion
of every limb (the window of a step, or the whole episode) by :func:`make_task`.

**The stage cost** of a state x_k (every limb's angle, rate and acceleration at t_k) is

    l(x_k) = sum_t |K_t (M, F)(x_k)|          (the objective's wrench terms), or |M(x_k)|,

plus, with a ``jerk`` term, w |alpha_k - alpha_{k-1}| / dt, and with balance terms their
weighted values at x_k (:meth:`Task.balance_at`; :mod:`srl_jax.task.objective`).
:meth:`Task.series` evaluates it at full states, as an episode reports it. The planners
evaluate it many times a step with only the compensating limbs' state changing:
:meth:`Task.squares` does that with the other limbs' part computed once (on the analytic
backend the compensating limbs' :class:`~srl_jax.physics.dynamics.MomentBasis` per term;
on an MJX model inverse dynamics of the whole model).

**The constraints**, the same for every consumer:

* the box |alpha| <= alpha_max and the band |theta - theta_nom| <= delta_max, with the
  braking condition (:mod:`srl_jax.physics.feasibility`);
* on an MJX model, each compensating joint's range (a second band about the range's fixed
  middle, :meth:`Task.range_band`) and each joint's actuator limit on its inverse-dynamics
  force (:meth:`Task.excess`).

Each consumer states them in the form its search needs: the held step as the exact box of
one held acceleration, the window as a safety filter of a plan, the optimum as inequalities
of an augmented Lagrangian.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from srl_jax.core.fusion import kept_cotangent
from srl_jax.core.types import Nominal, PlannerConfig, PlannerParams, System
from srl_jax.physics.backend import backend_of, system_moment
from srl_jax.physics.dynamics import (
    MomentBasis,
    force_at_t10,
    moment_about_t10,
    moment_basis,
    moment_components,
    wrench_basis,
)
from srl_jax.physics.loads import (
    load_wrench,
    point_wrench,
    select_loads,
    stacked_basis,
    take_rows,
    trunk_extra,
    trunk_features,
)
from srl_jax.physics.mjx_backend import mjx_outputs, mjx_wrench
from srl_jax.physics.mjx_scoring import (
    actuator_limits,
    has_ranges,
    range_band,
    select_outputs,
    torque_excess,
    wrench_size,
)
from srl_jax.physics.trunk import frame_motion
from srl_jax.task.objective import (
    balance_terms,
    has_balance_terms,
    has_body_terms,
    jerk_term,
    objective_terms_at,
    term_bases,
    term_maps,
    term_offsets,
    term_vectors,
)

__all__ = ["Task", "fixed_moment", "make_task", "select_limbs", "term_models"]


def select_limbs(system: System, index: tuple[int, ...]) -> System:
    """The sub-system of the limbs at ``index`` (gravity kept)."""
    idx = jnp.asarray(index)
    return system._replace(
        pivot=system.pivot[idx],
        axis=system.axis[idx],
        zero_direction=system.zero_direction[idx],
        com_distance=system.com_distance[idx],
        mass=system.mass[idx],
    )


def _others(config: PlannerConfig, n: int) -> tuple[int, ...]:
    return tuple(i for i in range(n) if i not in config.compensating)


def fixed_moment(config: PlannerConfig, system: System, nominal: Nominal) -> Array:
    """(R, 3) moment of the limbs the layer does not change, at the nominal's rows."""
    others = _others(config, system.n_limbs)
    if not others:
        return jnp.zeros(nominal.theta.shape[:1] + (3,), nominal.theta.dtype)
    sub = select_limbs(system, others)
    idx = jnp.asarray(others)
    return moment_about_t10(
        sub,
        nominal.theta[:, idx],
        nominal.omega[:, idx],
        nominal.alpha[:, idx],
        select_loads(nominal.load, others),
    )


def _fixed_wrench(config: PlannerConfig, system: System, nominal: Nominal) -> Array:
    """(R, 6) wrench (M, F) of the limbs the layer does not change, at the nominal's rows."""
    others = _others(config, system.n_limbs)
    if not others:
        return jnp.zeros(nominal.theta.shape[:1] + (6,), nominal.theta.dtype)
    sub, idx = select_limbs(system, others), jnp.asarray(others)
    state = (nominal.theta[:, idx], nominal.omega[:, idx], nominal.alpha[:, idx])
    load = select_loads(nominal.load, others)
    return jnp.concatenate(
        [moment_about_t10(sub, *state, load), force_at_t10(sub, *state, load)], -1
    )


def term_models(
    config: PlannerConfig, system: System, params: PlannerParams, nominal: Nominal, offsets=None
) -> list[tuple[Array, MomentBasis]]:
    """Each wrench term of the objective as (fixed (R, 3), :class:`MomentBasis`).

    Analytic backend only: the term's value at a state is |fixed[row] + basis(state)| with
    the compensating limbs' features in the basis. Without an objective: the moment about
    T10 (:func:`fixed_moment`, :func:`~srl_jax.physics.dynamics.moment_basis`).
    ``offsets``: (W, R, 3) what the wearer's upper body adds to each term
    (:func:`~srl_jax.task.objective.term_offsets`), or None.
    """
    if not config.objective:
        return [
            (
                fixed_moment(config, system, nominal),
                moment_basis(select_limbs(system, config.compensating)),
            )
        ]

    maps = term_maps(config.objective, params.objective, system)
    fixed = _fixed_wrench(config, system, nominal)
    bases = term_bases(maps, wrench_basis(select_limbs(system, config.compensating)))
    parts = [fixed @ k.T for k in maps]
    if offsets is not None:
        parts = [part + offset for part, offset in zip(parts, offsets, strict=True)]
    return list(zip(parts, bases, strict=True))


class RowBlocks(NamedTuple):
    """The rows a plan's P values are scored at, on several trunks' futures.

    The expected future's P rows, then each of ``hedges`` futures' every ``stride``-th
    (:func:`~srl_jax.task.window.window_task`'s ``futures`` and ``stride``): K = P + hedges
    n rows, n = ceil(P / stride).
    """

    periods: int
    hedges: int
    stride: int

    def every(self, x: Array, axis: int = -1) -> Array:
        """(..., P) -> (..., n): every ``stride``-th row (a slice)."""
        return jax.lax.slice_in_dim(x, 0, None, self.stride, axis)

    def __call__(self, x: Array, axis: int = -1) -> Array:
        """(..., P) -> (..., K): the value at every scored row."""
        return jnp.concatenate([x] + [self.every(x, axis)] * self.hedges, axis)

    def at(self, x: Array) -> tuple[Array, Array]:
        """(P,) -> each block's rows: (P,), and (1, n) for every hedge alike."""
        return x, self.every(x)[None]

    def blocks(self, x: Array) -> tuple[Array, Array]:
        """(K,) -> each block's rows: (P,) and (hedges, n)."""
        return x[: self.periods], x[self.periods :].reshape(self.hedges, -1)


def _limb_major_square(
    fixed, basis, theta, omega, alpha, extra=None, lanes=None, spread=None
) -> Array:
    """|fixed + basis(state)|^2 (K,) from limb-major states (c, K) each; ``fixed`` (K, 3).

    The terms of :func:`~srl_jax.physics.dynamics.moment_components`, summed limb by limb
    (contiguous rows: fast forward and backward, the receding window's gradient steps). The
    same sum as the row-major form in another order: the two agree to round-off
    (``tests/test_objective.py``), and each consumer keeps its order so that its results
    stay as they were to the bit (a receding planner's Adam steps amplify round-off).
    ``extra`` (K, 3): what point loads on the compensating limbs add, or None. ``lanes``:
    a moving trunk's per-row part of the term (:func:`_frame_lanes`), or None; its
    features share the limb's cos and sin, and its lanes of c and s carry the still
    basis's coefficients of c and s. ``spread``: a :class:`RowBlocks`, where the states
    (c, P) are given once for K rows of several trunks (``fixed``, ``extra`` and ``lanes``
    have K rows): what does not depend on the trunk is computed once, and each block of
    rows is summed apart (slices of the states, no per-feature concatenation).
    """
    if spread is None:
        at = blocks = lambda x: (x,)  # noqa: E731
    else:
        at, blocks = spread.at, spread.blocks

    def plus(part, x):  # each block's part + x's
        return [p + y for p, y in zip(part, x, strict=True)]

    parts = [list(blocks(fixed[:, k] + basis.constant[k])) for k in range(3)]
    if extra is not None:
        parts = [plus(part, blocks(extra[:, k])) for k, part in enumerate(parts)]
    if lanes is not None:
        rows, lanes = lanes
        parts = [plus(part, blocks(rows[k])) for k, part in enumerate(parts)]
    for i in range(theta.shape[0]):
        th, om, al = theta[i], omega[i], alpha[i]
        c, s, w2 = jnp.cos(th), jnp.sin(th), om**2
        features = (c, s, -al * s - w2 * c, al * c - w2 * s, al)
        if lanes is None:
            for k in range(3):
                still = sum(x * basis.basis[i, f, k] for f, x in enumerate(features))
                parts[k] = plus(parts[k], at(still))
            continue
        cc, cs = c * c, c * s
        moving = [at(x) for x in (c, s, cc, cs, om * s, om * c, om * cs, om * cc, om)]
        for k in range(3):
            still = at(sum(x * basis.basis[i, f, k] for f, x in enumerate(features) if f >= 2))
            lane = [blocks(lanes[f][i, k]) for f in range(len(moving))]
            parts[k] = [
                p + still[b] + sum(x[b] * lane[f][b] for f, x in enumerate(moving))
                for b, p in enumerate(parts[k])
            ]
    parts = kept_cotangent(parts)  # the gradient's components once (core.fusion)
    squares = [sum(part[b] ** 2 for part in parts) for b in range(len(parts[0]))]
    return jnp.concatenate([x.ravel() for x in squares]) if spread is not None else squares[0]


def _frame_lanes(features, maps: tuple, outputs: int, bases) -> tuple:
    """Each term's part of a moving trunk, per row, for the limb-major :func:`_limb_major_square`.

    From :func:`~srl_jax.physics.loads.trunk_features`, each feature's (moment, force)
    mapped by the term's map (3, 6) of the wrench, limb-major with the rows last, so that
    the receding window takes them row by row as contiguous lanes (no per-plan transpose
    or matrix product). With c^2 + s^2 = 1 the eleven features are nine and a per-row
    constant: x_cc c^2 + x_ss s^2 = (x_cc - x_ss) c^2 + x_ss, and w s^2 = w - w c^2, so
    the features are (c, s, c^2, c s, w s, w c, w c s, w c^2, w). The lanes of c and s
    also carry the term's still basis's (``bases``) coefficients of c and s.

    Returns:
        Per term: (the per-row constant (3, R), the nine features' lanes (c, 3, R) each).
    """

    def lane(moment, force, k):  # (R, c, 3) each -> (c, 3, R)
        columns = [moment[..., o] for o in range(3)]
        if outputs == 6 and force is not None:
            columns += [force[..., o] for o in range(3)]
        return sum(x.T[:, None, :] * k[None, :, o, None] for o, x in enumerate(columns))

    out = []
    for k, basis in zip(maps, bases, strict=True):
        x = [None] + [lane(mo, fo, k) for mo, fo in features[1:]]  # x[f], f = 1..10
        still = basis.basis[:, :2, :, None]  # (c, 2, 3, 1): the still coefficients of c, s
        lanes = (
            x[1] + still[:, 0],
            x[2] + still[:, 1],
            x[3] - x[5],
            x[4],
            x[6],
            x[7],
            x[8],
            x[9] - x[10],
            x[10],
        )
        out.append((jnp.sum(x[5], 0), lanes))
    return tuple(out)


class Task(NamedTuple):
    """The cost and the constraints along R rows of the nominal (build with :func:`make_task`).

    Attributes:
        config: the static sizes and modes (``compensating``, ``objective``, ...).
        system: the limbs (either backend).
        params: limits, period and the objective's numbers.
        nominal: every limb's nominal motion at the task's R rows.
        terms: analytic backend: each wrench term's (fixed (R, 3), basis), the limbs the
            layer does not change evaluated once; None on an MJX model.
        loaded: analytic backend with loads on compensating limbs or a moving trunk: (the
            compensating limbs' system, their :class:`~srl_jax.core.types.PointLoads` at the
            R rows, each term's map of the wrench (3, 6), the moving frame's
            :class:`~srl_jax.physics.loads.TrunkBasis` or None, and that basis per term
            as lanes, limb-major (:func:`_frame_lanes`), or None); None otherwise.
        offsets: (W, R, 3) what the wearer's upper body adds to each wrench term's vector
            at the rows (an objective with ``lumbar_total``); None otherwise.
    """

    config: Any
    system: Any
    params: Any
    nominal: Nominal
    terms: tuple | None = None
    loaded: tuple | None = None
    offsets: Array | None = None

    @property
    def has_jerk(self) -> bool:
        """Whether the objective has a jerk term (static)."""
        return "jerk" in self.config.objective

    @property
    def has_balance(self) -> bool:
        """Whether the objective has a balance term (``com_support``, ``margin``; static)."""
        return has_balance_terms(self.config.objective)

    def balance_at(self, rows, theta: Array, omega: Array) -> Array:
        """The balance terms' sum (K,) at the nominal rows (K,), compensating states (K, c).

        The other limbs on their nominal, the loads and the trunk at the rows
        (:func:`~srl_jax.task.objective.balance_terms`); 0 without a balance term.
        """
        if not self.has_balance:
            return jnp.zeros(theta.shape[:1], theta.dtype)
        zero = jnp.zeros_like(theta)
        full_theta, full_omega, _ = self._full(rows, theta, omega, zero)
        values = balance_terms(
            self.config.objective,
            self.params.objective,
            self.system,
            self.params.balance,
            full_theta,
            full_omega,
            take_rows(self.nominal.load, rows),
        )
        return jnp.sum(values, -1)

    @property
    def limited(self) -> bool:
        """Whether a joint of the model has an actuator limit (static; never analytic)."""
        return self.terms is None and any(math.isfinite(x) for x in self.system.torque_limit)

    @property
    def ranged(self) -> bool:
        """Whether a compensating joint has a range (static; never analytic)."""
        return self.terms is None and has_ranges(self.system, self.config)

    def squares(
        self, rows, theta, omega, alpha, limb_axis: int = -1, spread=None
    ) -> tuple[Array, ...]:
        """Each wrench term's square |K_t (M, F)|^2 (K,) at the nominal rows (K,).

        The compensating limbs are at the given states, (K, c) each (``limb_axis=-1``) or
        limb-major (c, K) (``limb_axis=0``: contiguous rows, fast forward and backward);
        the other limbs are on their nominal. Without an objective: ``(|M|^2,)``.
        ``spread``: the states are given at P rows for the K ``rows`` of several trunks'
        futures (:func:`srl_jax.task.window.hedged_window`), and ``spread`` maps a value
        (..., P) to its (..., K) rows; in closed form, limb-major, what the trunk does not
        change is computed once.
        """
        if spread is not None:

            def repeat(x: Array) -> Array:  # the states at the K rows
                return spread(x) if limb_axis == 0 else spread(x.T).T

            if self.terms is None or limb_axis != 0:
                theta, omega, alpha = repeat(theta), repeat(omega), repeat(alpha)
                return self.squares(rows, theta, omega, alpha, limb_axis)
        if self.terms is not None:
            if limb_axis == 0:
                states = (theta, omega, alpha)
                if spread is not None and self.loaded is not None and self.loaded[1].n_loads:
                    states = tuple(repeat(x) for x in states)
                extras = self._load_terms(rows, *states, limb_axis, with_frame=False)
                lanes = self.loaded[4] if self.loaded is not None else None
                if lanes is None:
                    lanes = (None,) * len(self.terms)
                else:
                    lanes = jax.tree.map(lambda x: jnp.take(x, rows, axis=-1), lanes)
                return tuple(
                    _limb_major_square(fixed[rows], basis, theta, omega, alpha, extra, lane, spread)
                    for (fixed, basis), extra, lane in zip(self.terms, extras, lanes, strict=True)
                )
            extras = self._load_terms(rows, theta, omega, alpha, limb_axis)
            out = []
            for (fixed_all, basis), extra in zip(self.terms, extras, strict=True):
                parts = moment_components(basis, theta, omega, alpha)
                fixed = fixed_all[rows]
                if extra is not None:
                    fixed = fixed + extra
                out.append(sum((fixed[:, k] + part) ** 2 for k, part in enumerate(parts)))
            return tuple(out)
        if limb_axis == 0:
            theta, omega, alpha = theta.T, omega.T, alpha.T
        wrench = mjx_wrench(
            self.system, *self._full(rows, theta, omega, alpha), take_rows(self.nominal.load, rows)
        )
        return self.wrench_squares(wrench, rows)

    def _load_terms(self, rows, theta, omega, alpha, limb_axis, with_frame=True) -> tuple:
        """Each term's part (K, 3) from loads on the compensating limbs (or Nones).

        ``with_frame``: with the moving trunk's part (False: the caller adds it, as the
        limb-major :meth:`squares` does from its lanes).
        """
        if self.loaded is None:
            return (None,) * len(self.terms)
        sub, load, maps, basis, _ = self.loaded
        if limb_axis == 0:
            theta, omega, alpha = theta.T, omega.T, alpha.T
        if basis is None:
            wrench = load_wrench(sub, take_rows(load, rows), theta, omega, alpha)
            return tuple(wrench @ k.T for k in maps)
        # The moving frame's part by its basis (its constant is in the terms' fixed part),
        # and the point loads' (if any).
        outputs = 6 if self.config.objective else 3
        wrench = None
        if with_frame:
            wrench = trunk_extra(basis, rows, theta, omega, outputs, constant=False)
        if load.n_loads:
            point = point_wrench(sub, take_rows(load, rows), theta, omega, alpha)[..., :outputs]
            wrench = point if wrench is None else wrench + point
        if wrench is None:
            return (None,) * len(self.terms)
        return tuple(wrench @ k[:, :outputs].T for k in maps)

    def norm_at(self, rows, theta, omega, alpha) -> Array:
        """The stage cost's wrench part (K,) at the nominal rows, compensating states (K, c).

        sum_t |K_t (M, F)|, or |M| about T10 without an objective.
        """
        if self.terms is not None:
            values = [jnp.sqrt(x) for x in self.squares(rows, theta, omega, alpha)]
            return functools.reduce(operator.add, values)
        wrench = mjx_wrench(
            self.system, *self._full(rows, theta, omega, alpha), take_rows(self.nominal.load, rows)
        )
        return self.wrench_norm(wrench, rows)

    def _full(self, rows, theta, omega, alpha) -> tuple[Array, Array, Array]:
        """Every limb's state at the rows, the compensating limbs' replaced."""
        comp = jnp.asarray(self.config.compensating)
        return tuple(
            x[rows].at[:, comp].set(y)
            for x, y in zip(self.nominal[:3], (theta, omega, alpha), strict=True)
        )

    def wrench_norm(self, wrench: Array, rows=None) -> Array:
        """(...) the stage cost's wrench part of wrenches (..., 3 or 6) at the nominal's rows.

        ``rows`` (the wrenches' last batch axis): where the wearer's upper body's part of a
        ``lumbar_total`` term is taken (:attr:`offsets`); needed only with one.
        """
        if not self.config.objective:
            return jnp.linalg.norm(wrench[..., :3], axis=-1)
        vectors = self._vectors(wrench, rows)
        return jnp.sum(jnp.linalg.norm(vectors, axis=-1), -1)

    def _vectors(self, wrench: Array, rows) -> Array:
        vectors = term_vectors(self.config.objective, self.params.objective, self.system, wrench)
        if self.offsets is not None:
            vectors = vectors + jnp.moveaxis(self.offsets[:, rows], 0, -2)
        return vectors

    def wrench_squares(self, wrench: Array, rows=None) -> tuple[Array, ...]:
        """Each wrench term's square (...) of wrenches (..., 3 or 6).

        ``rows``: as :meth:`wrench_norm`'s.
        """
        if not self.config.objective:
            return (jnp.sum(wrench[..., :3] ** 2, axis=-1),)
        vectors = self._vectors(wrench, rows)
        squares = jnp.sum(vectors**2, axis=-1)
        return tuple(jnp.moveaxis(squares, -1, 0))

    def jerk(self, alpha: Array, previous: Array) -> Array:
        """The jerk term (...) of accelerations (..., c) after ``previous`` (..., c)."""
        return jerk_term(self.params.objective, alpha, previous, self.params.dt)

    def series(self, theta: Array, omega: Array, alpha: Array) -> Array:
        """The stage cost (T,) along full states (T, n) of consecutive control steps.

        The jerk term (if any) takes the acceleration before the first step as 0 (the
        nominal's), as an episode reports it. The states are the task's first T rows' (the
        loads in the limbs' hands are those rows').
        """
        load = self._first_rows_load(theta.shape[0])
        if not self.config.objective:
            return jnp.linalg.norm(system_moment(self.system, theta, omega, alpha, load), axis=-1)
        terms = objective_terms_at(self.config, self.system, self.params, theta, omega, alpha, load)
        return functools.reduce(operator.add, terms.values())

    def _first_rows_load(self, n_rows: int):
        """The loads at the task's first ``n_rows`` rows (None without loads)."""
        return take_rows(self.nominal.load, slice(0, n_rows))

    def trunk_parts(self) -> tuple:
        """What of the Task the trunk's motion changes (:meth:`with_trunk_parts` puts it back).

        Each term's fixed part, the compensating limbs' loads with the moving frame's
        basis and lanes (analytic backend), the wearer's offsets and the nominal's loads
        (which carry the trunk). The rest (the limbs' bases, the systems, the maps) is the
        same whatever the trunk does, so a Task per trunk future shares it
        (:func:`srl_jax.task.window.hedged_window`).
        """
        fixed = None if self.terms is None else tuple(f for f, _ in self.terms)
        loaded = None if self.loaded is None else tuple(self.loaded[i] for i in (1, 3, 4))
        return fixed, loaded, self.offsets, self.nominal.load

    def with_trunk_parts(self, parts: tuple) -> Task:
        """The Task with :meth:`trunk_parts` replaced by ``parts`` (another trunk's)."""
        fixed, loaded, offsets, load = parts
        terms = self.terms
        if fixed is not None:
            terms = tuple((f, basis) for f, (_, basis) in zip(fixed, terms, strict=True))
        if loaded is not None:
            sub, _, maps, _, _ = self.loaded
            loaded = (sub, loaded[0], maps, loaded[1], loaded[2])
        return self._replace(
            terms=terms,
            loaded=loaded,
            offsets=offsets,
            nominal=self.nominal._replace(load=load),
        )

    def limits(self, dtype) -> Array:
        """(m,) the actuator force limits of the joints with one, in order (m = 0: none)."""
        if self.terms is not None:
            return jnp.zeros((0,), dtype)
        return actuator_limits(self.system, dtype)

    def excess(self, forces: Array) -> Array:
        """() the largest |force| / limit - 1 of the limited joints' forces (..., m)."""
        return torque_excess(forces, self.limits(forces.dtype))

    def joint_forces(self, theta: Array, omega: Array, alpha: Array) -> Array:
        """(T, m) the actuators' forces of the joints with a limit, full states (T, n).

        The states are the task's first T rows' (as :meth:`series`).
        """
        load = self._first_rows_load(theta.shape[0])
        outputs = mjx_outputs(self.system, theta, omega, alpha, load)
        out = select_outputs(self.config, self.system, outputs)
        return out[..., wrench_size(self.config) :]

    def range_band(self, dtype) -> tuple[Array, Array]:
        """(middle, half-width) (c,) of each compensating joint's range (MJX models)."""
        return range_band(self.system, self.config, dtype)


def make_task(config: PlannerConfig, system, params: PlannerParams, nominal: Nominal) -> Task:
    """The :class:`Task` along ``nominal``'s rows (every limb's motion, R rows).

    The backend is the system's (:func:`~srl_jax.physics.backend.backend_of`): in closed
    form the limbs the layer does not change are evaluated here, once.
    """
    terms, loaded, offsets = None, None, None
    if has_body_terms(config.objective):
        trunk = None if nominal.load is None else nominal.load.trunk
        offsets = term_offsets(
            config.objective,
            params.objective,
            system,
            params.balance,
            trunk,
            nominal.theta.shape[0],
        )
    if backend_of(system).closed_form:
        terms = tuple(term_models(config, system, params, nominal, offsets))
        load = select_loads(nominal.load, config.compensating)
        if load is not None:
            sub = select_limbs(system, config.compensating)
            frame = lanes = None
            if config.objective:
                maps = tuple(term_maps(config.objective, params.objective, system))
            else:
                maps = (jnp.eye(3, 6, dtype=nominal.theta.dtype),)
            if load.trunk is not None:  # the frame's matrices and basis once for the rows
                load = dataclasses.replace(load, trunk=frame_motion(load.trunk, system.gravity))
                features = trunk_features(sub, load.trunk)
                frame = stacked_basis(features)  # the row-major path's (the held step)
                constant = jnp.sum(jnp.concatenate(features[0], -1), 1)  # (R, 6)
                terms = tuple(
                    (fixed + constant @ k.T, basis)
                    for (fixed, basis), k in zip(terms, maps, strict=True)
                )
                outputs = 6 if config.objective else 3
                lanes = _frame_lanes(features, maps, outputs, [b for _, b in terms])
            loaded = (sub, load, maps, frame, lanes)
    return Task(config, system, params, nominal, terms, loaded, offsets)

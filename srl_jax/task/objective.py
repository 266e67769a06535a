r"""What the layer minimises: |M| about T10 (the paper), or a weighted sum of terms.

Every term but the jerk is the norm of a linear function of the wrench (M, F) the limbs
apply to the wearer at T10 (:func:`srl_jax.physics.dynamics.system_wrench`):

* ``t10_moment``: |A M|, the moment about T10 (N m);
* ``l5s1_moment``, ``moment``: |A (M - P x F)|, the moment about the point P (L5/S1, or
  any point of H; N m);
* ``cop_shift``: |A s| with s = (M_O,y, -M_O,x, 0) / W, the shift of the centre of
  pressure under the feet (m). M_O = M - O x F is the moment about O, the point of the floor
  below T10 (the ankles' vertical), and W the weight the feet carry statically, the
  wearer's and the limbs' (a rigid wearer standing still on flat ground, his own centre of
  mass over O; see docs/model.md);
* ``lumbar_total``: |A (M - P x F + B)|, the moment about L5/S1 (P) of everything above it:
  the robot's, and B = sum_j (r_j - P) x m_j g_eff(r_j) of the wearer's upper body
  (:mod:`srl_jax.physics.balance`; in a moving trunk's frame), a part no choice of the
  planner changes but which sets where the minimum is (N m);
* ``jerk``: |alpha_k - alpha_{k-1}| / dt over the compensating limbs (rad/s^3), the
  acceleration before the episode being 0 (the nominal's);
* ``com_support``: the horizontal distance of the whole body's centre of mass (the
  wearer's, the limbs', the payloads') from the centre of the base of support (m);
* ``margin``: how far the margin of stability (Hof et al. 2005) falls short of the
  wearer's ``margin_threshold_m``, max(0, threshold - margin) (m): 0 while the
  extrapolated centre of mass keeps that far inside the feet.

The last two are balance terms (:func:`balance_terms`, :mod:`srl_jax.physics.balance`):
functions of every limb's angle and rate and of the wearer's body, not of the wrench.

A = diag(axis weights). The objective of a state is sum_t w_t term_t: each term is
K_t (M, F) with K_t a (3, 6) matrix (:func:`term_maps`), so on the analytic backend every
term is a :class:`~srl_jax.physics.dynamics.MomentBasis` of its own and the candidates of a step
cost one such evaluation per term. Without an ``objective`` in the config the layer
computes |M| about T10 by the paper's code path, to the bit.

The static side (the kinds, in config order) is :attr:`srl_jax.PlannerConfig.objective`;
the numbers (weights, points, the wearer's weight) are an :class:`Objective` in
:attr:`srl_jax.PlannerParams.objective`, traced, so a population sweep gives each wearer
his own.
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Callable
from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from srl_jax.physics.backend import backend_of, system_wrench
from srl_jax.physics.balance import com_motion, support_figures
from srl_jax.physics.dynamics import MomentBasis
from srl_jax.physics.kinematics import safe_norm
from srl_jax.physics.loads import loads_at, with_trunk
from srl_jax.physics.trunk import frame_gravity, trunk_at

__all__ = [
    "KINDS",
    "TERMS",
    "Objective",
    "TermKind",
    "jerk_term",
    "objective_series",
    "objective_terms",
    "objective_terms_at",
    "balance_kinds",
    "balance_terms",
    "has_balance_terms",
    "has_body_terms",
    "safe_norm",
    "term_bases",
    "term_maps",
    "term_offsets",
    "term_vectors",
    "wrench_kinds",
]


class TermKind(NamedTuple):
    """What one kind of objective term is (an entry of :data:`TERMS`).

    Attributes:
        unit: the term's unit.
        point: the point its moment is taken about by default: ``t10`` (the origin of H),
            ``l5s1`` (L5/S1, from the wearer's body), ``floor`` (the floor below T10) or
            ``given`` (the config's ``point_m``, required); None for the jerk, which is not
            a function of the wrench.
        to_term: ``(about, objective, system) -> (3, 6)``, the term's linear map of the
            wrench from ``about`` = [I, -[P]x] (the moment about the point P, M - P x F),
            before the weights; None for the jerk.
        body: whether the wearer's upper body's moment about P adds to the term's vector
            (:func:`term_offsets`; it needs the wearer's body, ``params.balance``).
        balance: whether the term is a balance term (:func:`balance_terms`: of the
            states and the wearer's body, ``params.balance``, not of the wrench).
    """

    unit: str
    point: str | None
    to_term: Callable[..., Array] | None
    body: bool = False
    balance: bool = False


def _moment_about(about: Array, objective, system) -> Array:
    """The moment about the term's point itself."""
    return about


def _cop_shift(about: Array, objective, system) -> Array:
    """S = (M_O,y, -M_O,x, 0) / W: the centre of pressure's shift (m)."""
    to_shift = jnp.asarray([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], about.dtype)
    return to_shift @ about / support_weight(objective, system)


TERMS: dict[str, TermKind] = {
    "t10_moment": TermKind("N m", "t10", _moment_about),
    "l5s1_moment": TermKind("N m", "l5s1", _moment_about),
    "moment": TermKind("N m", "given", _moment_about),
    "cop_shift": TermKind("m", "floor", _cop_shift),
    "lumbar_total": TermKind("N m", "l5s1", _moment_about, body=True),
    "jerk": TermKind("rad/s^3", None, None),
    "com_support": TermKind("m", None, None, balance=True),
    "margin": TermKind("m", None, None, balance=True),
}
"""The objective's term kinds: a new wrench term is one entry here (and its test against
MuJoCo's sensors in ``tests/test_objective.py``); the config schema, the default points
(:func:`srl_jax.setup.build.build_objective`) and the reports read it. A new balance term
is an entry with ``balance=True`` and its value in :func:`balance_terms`."""

KINDS = tuple(TERMS)
"""The objective's term kinds."""

UNITS = {kind: term.unit for kind, term in TERMS.items()}


class Objective(NamedTuple):
    """The numbers of an objective (SI units; a pytree, traced).

    Attributes:
        weight: (T,) the weights of the wrench terms (every kind but ``jerk``).
        axis_weights: (T, 3) their axis weights.
        point: (T, 3) the point each term's moment is taken about, in H (m): the origin
            for ``t10_moment``, L5/S1, the given point, the floor below T10.
        body_weight: () the wearer's weight BM |g| (N).
        jerk_weight: () the jerk term's weight (0 without one).
        balance_weight: (B,) the balance terms' weights (``com_support``, ``margin``), in
            config order; None: none.
    """

    weight: Array
    axis_weights: Array
    point: Array
    body_weight: Array
    jerk_weight: Array
    balance_weight: Array | None = None


def wrench_kinds(kinds: tuple[str, ...]) -> tuple[str, ...]:
    """The kinds of the wrench terms (all but ``jerk`` and the balance terms), in order."""
    return tuple(k for k in kinds if TERMS[k].to_term is not None)


def balance_kinds(kinds: tuple[str, ...]) -> tuple[str, ...]:
    """The kinds of the balance terms (``com_support``, ``margin``), in order."""
    return tuple(k for k in kinds if TERMS[k].balance)


def has_balance_terms(kinds: tuple[str, ...]) -> bool:
    """Whether the objective has a balance term (static; it needs ``params.balance``)."""
    return bool(balance_kinds(kinds))


def balance_terms(
    kinds: tuple[str, ...], objective: Objective, system, body, theta, omega, load=None
) -> Array:
    """(..., B) each balance term's weighted value at full states (..., n).

    ``com_support``: w |x_com - x_support| (horizontal, m); ``margin``: w max(0,
    threshold - margin of stability) (m). ``body`` the wearer's
    :class:`~srl_jax.physics.balance.BodyModel`, ``load`` the loads and trunk at the states
    (:func:`srl_jax.physics.balance.com_motion`: the wearer's segments, the limbs, the
    payloads; the upper body turning with the trunk).
    """
    g = backend_of(system).gravity(system).astype(theta.dtype)
    com, vcom = com_motion(system, body, theta, omega, load)
    com_support, margin = support_figures(body, g, com, vcom)
    value = {
        "com_support": com_support,
        "margin": jnp.maximum(body.margin_threshold - margin, 0.0),
    }
    out = jnp.stack([value[k] for k in balance_kinds(kinds)], -1)
    return out * objective.balance_weight


def _skew(p: Array) -> Array:
    """[p]x, so that [p]x f = p x f."""
    z = jnp.zeros_like(p[0])
    return jnp.stack(
        [
            jnp.stack([z, -p[2], p[1]]),
            jnp.stack([p[2], z, -p[0]]),
            jnp.stack([-p[1], p[0], z]),
        ]
    )


def support_weight(objective: Objective, system) -> Array:
    """The weight the feet carry statically (N): the wearer's and the limbs'."""
    backend = backend_of(system)
    mass, g = backend.total_mass(system), backend.gravity(system)
    return objective.body_weight + mass * jnp.linalg.norm(g).astype(objective.body_weight.dtype)


def term_maps(kinds: tuple[str, ...], objective: Objective, system) -> Array:
    """(T, 3, 6) K_t, each wrench term's linear map of (M, F), weights included."""
    rows = []
    dtype = objective.weight.dtype
    eye = jnp.eye(3, dtype=dtype)
    for t, kind in enumerate(wrench_kinds(kinds)):
        about = jnp.concatenate([eye, -_skew(objective.point[t])], axis=1)  # M - P x F
        about = TERMS[kind].to_term(about, objective, system)
        scale = objective.weight[t] * objective.axis_weights[t]
        rows.append(scale[:, None] * about)
    return jnp.stack(rows)


def term_vectors(kinds: tuple[str, ...], objective: Objective, system, wrench: Array) -> Array:
    """(..., T, 3) each wrench term's vector K_t (M, F) of wrenches (..., 6), weighted.

    The term's value is its norm.
    """
    return jnp.einsum("tij,...j->...ti", term_maps(kinds, objective, system), wrench)


def has_body_terms(kinds: tuple[str, ...]) -> bool:
    """Whether a term adds the wearer's own upper body (``lumbar_total``; static)."""
    return any(TERMS[k].body for k in kinds)


def term_offsets(kinds: tuple[str, ...], objective: Objective, system, body, trunk, rows: int):
    """(W, R, 3) what the wearer's upper body adds to each wrench term's vector at R rows.

    A_t w_t sum_j (r_j - P_t) x m_j g_eff(r_j) for a ``body`` term (P_t its point), 0 for
    the others; ``body`` the :class:`~srl_jax.physics.balance.BodyModel`, ``trunk`` the
    trunk's :class:`~srl_jax.physics.trunk.TrunkState` at the rows (None: still, g).
    """
    g = backend_of(system).gravity(system).astype(objective.weight.dtype)
    points = body.upper_point
    if trunk is None:
        geff = jnp.broadcast_to(g, (rows,) + points.shape)
    else:
        geff = frame_gravity(
            trunk, g, jnp.broadcast_to(points, (rows,) + points.shape), 0.0 * points
        )
    out = []
    for t, kind in enumerate(wrench_kinds(kinds)):
        if not TERMS[kind].body:
            out.append(jnp.zeros((rows, 3), geff.dtype))
            continue
        arm = points - objective.point[t]
        moment = jnp.sum(jnp.cross(arm, body.upper_mass[:, None] * geff), -2)
        out.append(objective.weight[t] * objective.axis_weights[t] * moment)
    return jnp.stack(out)


def term_bases(maps: Array, basis: MomentBasis) -> list[MomentBasis]:
    """Each term's :class:`MomentBasis` (3 columns) from a wrench basis (6 columns)."""
    return [MomentBasis(constant=k @ basis.constant, basis=basis.basis @ k.T) for k in maps]


def jerk_term(objective: Objective, alpha: Array, previous: Array, dt: Array) -> Array:
    """The weighted jerk term (...): w |alpha - previous| / dt over the last axis."""
    return objective.jerk_weight * safe_norm(alpha - previous) / dt


def objective_terms(config, system, params, result) -> dict[str, Array]:
    """Each weighted term's series (T,) over an episode's :class:`~srl_jax.Result`.

    Keys are the kinds (``t10_moment``, ...; a second term of a kind is ``kind_2``), so
    the objective of step k is their sum. Without an objective: ``{"t10_moment": |M|}``.
    """
    if not config.objective:
        return {"t10_moment": result.moment_norm}
    # The loads and the trunk as they were (the episode's truth, not a planner's view);
    # only where there are some (a result without times, as a test's stand-in, needs none).
    load = None
    if params.loads is not None or params.trunk is not None:
        load = with_trunk(
            None if params.loads is None else loads_at(params.loads, result.t),
            trunk_at(params.trunk, result.t),
        )
    return objective_terms_at(
        config, system, params, result.theta, result.omega, result.alpha, load
    )


def objective_terms_at(config, system, params, theta, omega, alpha, load=None) -> dict[str, Array]:
    """:func:`objective_terms` of full states (T, n) of consecutive steps (an objective's).

    The jerk term takes the acceleration before the first step as 0 (the nominal's).
    ``load``: the loads in the limbs' hands at the T steps, or None.
    """
    obj = params.objective
    wrench = system_wrench(system, theta, omega, alpha, load)
    vectors = term_vectors(config.objective, obj, system, wrench)
    if has_body_terms(config.objective):  # the wearer's upper body, at the same rows
        trunk = None if load is None else load.trunk
        offsets = term_offsets(config.objective, obj, system, params.balance, trunk, theta.shape[0])
        vectors = vectors + jnp.moveaxis(offsets, 0, -2)
    values = safe_norm(vectors)
    balance = None
    if has_balance_terms(config.objective):
        balance = balance_terms(config.objective, obj, system, params.balance, theta, omega, load)
    out, wrench_index, balance_index = {}, 0, 0
    for kind in config.objective:
        name = kind
        n = 2
        while name in out:
            name, n = f"{kind}_{n}", n + 1
        if kind == "jerk":
            comp = jnp.asarray(config.compensating)
            alpha_c = alpha[..., comp]
            previous = jnp.concatenate(
                [jnp.zeros_like(alpha_c[..., :1, :]), alpha_c[..., :-1, :]], -2
            )
            out[name] = jerk_term(obj, alpha_c, previous, params.dt)
        elif TERMS[kind].balance:
            out[name] = balance[..., balance_index]
            balance_index += 1
        else:
            out[name] = values[..., wrench_index]
            wrench_index += 1
    return out


def objective_series(config, system, params, result) -> Array:
    """The objective of every step (T,) of an episode: |M| without an ``objective``."""
    if not config.objective:
        return result.moment_norm
    return functools.reduce(operator.add, objective_terms(config, system, params, result).values())

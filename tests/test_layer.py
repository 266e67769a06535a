"""The compensation layer and whole episodes (SPEC sections 5-7)."""

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import spec_moment
from hypothesis import event, given
from hypothesis import strategies as st

import srl_jax
from srl_jax.app.experiments import BAND_TOLERANCE
from srl_jax.physics.feasibility import band_ok, braking_ok, feasible_interval, predict

DELTA = math.radians(20.0)
A_MAX = math.radians(20.0)


@pytest.mark.parametrize(("on", "off"), [("1-1", "1-2"), ("2-1", "2-2")])
def test_compensation_lowers_max_and_mean_inside_the_band(paper_config, on, off):
    comp = srl_jax.simulate(paper_config, on, seed=0)
    ref = srl_jax.simulate(paper_config, off, seed=0)
    assert float(comp.moment_norm.max()) < 0.95 * float(ref.moment_norm.max())
    assert float(comp.moment_norm.mean()) < 0.9 * float(ref.moment_norm.mean())
    dev = np.abs(np.asarray(comp.theta - comp.theta_nominal))
    assert dev.max() <= DELTA + BAND_TOLERANCE
    assert dev[:, 1].max() == 0.0  # the disturbance is never changed
    assert comp.moment_norm.shape == (250,)
    assert comp.theta.shape == comp.theta_nominal.shape == comp.alpha.shape == (250, 4)


@pytest.mark.parametrize("case", ["1-2", "2-2"])
def test_uncompensated_cases_equal_the_spec_formulas(paper_config, case):
    result = srl_jax.simulate(paper_config, case, dtype=jnp.float64)
    spec = paper_config.cases[case]
    th0, om0 = np.radians(spec.theta0_deg), np.radians(spec.omega0_deg_s)
    m, l = 0.10 * 84.6, 0.5 * 0.811
    pivot = np.array(
        [
            [-0.13, -0.2075, 0.209],
            [-0.13, 0.2075, 0.209],
            [-0.13, -0.172, -0.169],
            [-0.13, 0.172, -0.169],
        ]
    )
    u, d = np.tile([0.0, 1, 0], (4, 1)), np.tile([0.0, 0, -1], (4, 1))
    a_d = 2 * (np.pi / 2) / 2.5**2
    expect = []
    for k in range(250):
        t = k * 0.01
        theta = np.array(
            [th0[0] + om0[0] * t, 0.5 * a_d * t**2, th0[1] + om0[1] * t, th0[2] + om0[2] * t]
        )
        omega = np.array([om0[0], a_d * t, om0[1], om0[2]])
        alpha = np.array([0.0, a_d, 0.0, 0.0])
        expect.append(
            np.linalg.norm(
                spec_moment(pivot, u, d, [l] * 4, [m] * 4, [0, 0, -9.81], theta, omega, alpha)
            )
        )
    np.testing.assert_allclose(np.asarray(result.moment_norm), expect, rtol=1e-9)


def test_same_seed_same_result_other_seed_other_choice(paper_config):
    a = srl_jax.simulate(paper_config, "2-1", seed=3)
    b = srl_jax.simulate(paper_config, "2-1", seed=3)
    c = srl_jax.simulate(paper_config, "2-1", seed=4)
    np.testing.assert_array_equal(np.asarray(a.alpha), np.asarray(b.alpha))
    assert not np.array_equal(np.asarray(a.alpha), np.asarray(c.alpha))


def test_second_call_does_not_recompile(paper_config):
    srl_jax.simulate(paper_config, "1-1", seed=0)
    before = srl_jax.episode._cache_size()
    srl_jax.simulate(paper_config, "2-1", seed=1)
    srl_jax.simulate(paper_config, theta0=[0.1, 0.2, 0.3], omega0=[0.0, 0.1, 0.0], seed=2)
    # The default dtype named is the default: one compilation (float64 here, conftest).
    srl_jax.simulate(paper_config, "2-1", dtype=jnp.float64)
    srl_jax.simulate(paper_config, "2-1", dtype=np.float64)
    assert srl_jax.episode._cache_size() == before


def test_explicit_initial_state_equals_named_case(paper_config):
    spec = paper_config.cases["2-1"]
    named = srl_jax.simulate(paper_config, "2-1", seed=0)
    explicit = srl_jax.simulate(
        paper_config,
        theta0=np.radians(spec.theta0_deg),
        omega0=np.radians(spec.omega0_deg_s),
        compensate=True,
        seed=0,
    )
    np.testing.assert_array_equal(np.asarray(named.moment_norm), np.asarray(explicit.moment_norm))


def _step(static, system, params, theta, omega, previous, key, nominal_alpha=0.0):
    """One layer step of the paper system with constant-velocity nominals through (0, 0)."""
    comp = jnp.asarray(static.compensating)
    tau = params.dt * jnp.arange(static.horizon + 1)
    nominal = srl_jax.Nominal(
        theta=jnp.zeros((static.horizon + 1, 4)),
        omega=jnp.zeros((static.horizon + 1, 4)),
        alpha=jnp.zeros((static.horizon + 1, 4)).at[:, comp].set(nominal_alpha),
    )
    del tau
    state = srl_jax.LayerState(key=key, previous=previous)
    return _layer_step(static, system, params, state, theta, omega, nominal)


# Compiled once per planner config, as a rollout runs it (op by op, each step compiled some
# 160 small kernels; tests/test_faults.py keeps a step op by op).
_layer_step = jax.jit(srl_jax.layer_step, static_argnums=0)


def test_candidates_zero_and_one_are_nominal_and_previous(paper64):
    # With two candidates the layer picks whichever of the nominal (0) and the previous
    # choice has the lower |M| one period ahead, computed here from the SPEC formulas in
    # NumPy (helpers.spec_moment), not from the layer's own costs.
    static, system, params = paper64
    two = dataclasses.replace(static, n_candidates=2)
    theta, omega = jnp.asarray([0.1, -0.15, 0.05]), jnp.asarray([0.05, 0.0, -0.05])
    dt = float(params.dt)
    geometry = [np.asarray(x, float) for x in system[:-1]] + [np.asarray(system.gravity)]
    pivot, u, d, l, m, g = geometry
    winners = []
    for previous in (jnp.asarray([0.3, -0.3, 0.3]), jnp.asarray([-0.3, 0.3, -0.3])):
        alpha, _, info = _step(two, system, params, theta, omega, previous, jax.random.key(0))
        norms = []
        for cand in (np.zeros(3), np.asarray(previous)):
            th1 = np.asarray(theta) + np.asarray(omega) * dt + 0.5 * cand * dt**2
            om1 = np.asarray(omega) + cand * dt
            full = lambda x: np.insert(x, 1, 0.0)  # noqa: E731 - limb #2 (index 1) rests
            norms.append(
                np.linalg.norm(spec_moment(pivot, u, d, l, m, g, full(th1), full(om1), full(cand)))
            )
        assert int(info.n_feasible) == 2
        expected = np.zeros(3) if norms[0] <= norms[1] else np.asarray(previous)
        np.testing.assert_array_equal(np.asarray(alpha), expected)
        assert float(info.cost) == pytest.approx(min(norms), rel=1e-12)
        winners.append(int(np.argmin(norms)))
    assert sorted(winners) == [0, 1]  # each candidate wins once: both branches are checked


def test_the_choice_is_the_argmin_over_feasible_candidates(paper64):
    static, system, params = paper64
    theta = jnp.asarray([DELTA * 0.5, 0.1, -DELTA * 0.5])
    omega = jnp.asarray([0.05, 0.0, -0.05])
    alpha, _, info = _step(static, system, params, theta, omega, jnp.zeros(3), jax.random.key(5))
    assert bool(info.active) and not bool(info.fallback)
    assert int(info.n_feasible) > 100
    # A denser brute-force grid over the box cannot beat the sampled choice by much.
    grid = jnp.stack(jnp.meshgrid(*[jnp.linspace(-A_MAX, A_MAX, 41)] * 3), -1).reshape(-1, 3)
    dt = float(params.dt)
    th1, om1 = theta + omega * dt + 0.5 * grid * dt**2, omega + grid * dt
    ok = jnp.all(band_ok(th1, DELTA) & braking_ok(th1, om1, A_MAX, DELTA), axis=1)

    def with_disturbance_at_rest(comp_part):  # limbs (0, 2, 3) compensate, #2 (index 1) rests
        return jnp.insert(comp_part, 1, 0.0, axis=1)

    norms = srl_jax.moment_norm(
        system,
        with_disturbance_at_rest(th1),
        with_disturbance_at_rest(om1),
        with_disturbance_at_rest(grid),
    )
    best_grid = float(jnp.where(ok, norms, jnp.inf).min())
    # Random search in 3-D finds the best of a 68,921-point grid to within 1 %.
    assert float(info.cost) <= best_grid * (1 + 1e-2)
    assert bool(jnp.all(jnp.abs(alpha) <= A_MAX))
    # Its reported cost is |M| one period ahead under the chosen accelerations.
    a1 = alpha[None]
    th, om = theta + omega * dt + 0.5 * a1 * dt**2, omega + a1 * dt
    again = srl_jax.moment_norm(
        system,
        with_disturbance_at_rest(th),
        with_disturbance_at_rest(om),
        with_disturbance_at_rest(a1),
    )
    np.testing.assert_allclose(float(info.cost), float(again[0]), rtol=1e-12)


# States that make the constraints bind by construction (a uniform draw over the band
# almost always gives the whole box): at rest on the band's edge, on the braking curve
# (stopping exactly at the edge), beyond it (cannot stop inside: an empty interval under
# the braking rule), and inside.
STATE_KINDS = ("edge", "braking", "beyond", "interior")


def _bound_state(kind, u, sign):
    room = lambda dev: math.sqrt(2 * A_MAX * max(DELTA - abs(dev), 0.0))  # noqa: E731
    if kind == "edge":
        dev = sign * DELTA * (1.0 - 1e-6 * u)
        return dev, 0.0
    dev = sign * DELTA * (0.2 + 0.75 * u)
    if kind == "braking":  # from 99.9 % to 99.99 % of the curve's rate (on it: round-off)
        return dev, sign * room(dev) * (0.999 + 0.0009 * u)
    if kind == "beyond":
        return dev, sign * room(dev) * (1.05 + u)
    return 0.5 * dev, -0.3 * sign * room(dev)


@pytest.mark.parametrize("braking", [True, False])
@pytest.mark.parametrize("kind", STATE_KINDS)
@given(st.floats(0.0, 1.0), st.sampled_from([-1.0, 1.0]), st.integers(1, 5))
def test_feasible_interval_is_exact(kind, braking, u, sign, horizon):
    # Find [lo, hi] for a state drawn to make the rules bind, and check the conditions
    # just inside and just outside its ends.
    dt = 0.01
    tau = dt * jnp.arange(1, horizon + 1, dtype=jnp.float64)
    dev0, v0 = _bound_state(kind, u, sign)
    dev, v = jnp.asarray([dev0]), jnp.asarray([v0])
    th_free, om_free = predict(dev, v, jnp.zeros(1), tau)
    lo, hi = feasible_interval(th_free, om_free[-1], tau, A_MAX, DELTA, braking=braking)

    def feasible(a):
        th, om = predict(dev, v, jnp.asarray([a]), tau)
        ok = bool(jnp.all(band_ok(th, DELTA))) and abs(a) <= A_MAX
        return ok and (not braking or bool(jnp.all(braking_ok(th[-1], om[-1], A_MAX, DELTA))))

    lo, hi = float(lo[0]), float(hi[0])
    event(f"{kind}, braking={braking}: {'empty' if lo > hi else 'interval'}")
    # The drawn kind really binds: the band or the braking condition cuts the box, or,
    # beyond the braking curve, nothing is feasible.
    if kind == "edge" or (kind == "braking" and braking):
        assert lo <= hi and hi - lo < 2 * A_MAX - 1e-6, (kind, lo, hi)
    if kind == "beyond" and braking:
        assert lo > hi, (lo, hi)
    eps = 1e-9
    if lo <= hi:
        for a in (lo + eps, hi - eps, 0.5 * (lo + hi)):
            assert feasible(a), (lo, hi, a)
    for a in (lo - 1e-6, hi + 1e-6):
        if abs(a) <= A_MAX:
            assert not feasible(a), (lo, hi, a)


@functools.partial(jax.jit, static_argnums=0)
def _scores_and_rules(static, system, params, dev, v, alpha):
    """The layer's scores of candidates ``alpha`` from (dev, v) on nominals at rest, and
    the SPEC's conditions at every predicted state: feasible, the smallest margin to a
    boundary, in the box (compiled once per planner config; op by op, some 250 kernels)."""
    zeros = jnp.zeros((static.horizon + 1, 4))
    nominal = srl_jax.Nominal(theta=zeros, omega=zeros, alpha=zeros)
    scores = srl_jax.score_candidates(static, system, params, dev, v, nominal, alpha)
    tau = params.dt * jnp.arange(1, static.horizon + 1)
    th, om = jax.vmap(lambda a: predict(dev, v, a, tau))(alpha)  # (m, H, c)
    in_box = jnp.all(jnp.abs(alpha) <= A_MAX, axis=1)
    band = jnp.all(band_ok(th, DELTA), axis=(1, 2)) & in_box
    stop = jnp.all(braking_ok(th[:, -1], om[:, -1], A_MAX, DELTA), axis=1)
    expected = band & stop if static.feasibility == "braking" else band
    # Candidates within round-off of a boundary may go either way.
    margin = jnp.minimum(
        jnp.min(DELTA - jnp.abs(th), axis=(1, 2)), jnp.min(A_MAX - jnp.abs(alpha), axis=1)
    )
    if static.feasibility == "braking":
        stop_gap = DELTA - jnp.abs(th[:, -1] + om[:, -1] * jnp.abs(om[:, -1]) / (2 * A_MAX))
        margin = jnp.minimum(margin, jnp.min(stop_gap, axis=1))
    return scores, expected, margin, in_box


@pytest.mark.parametrize("rule", ["braking", "paper"])
@pytest.mark.parametrize("first", ["edge", "braking"])
@given(
    st.lists(st.sampled_from(STATE_KINDS), min_size=2, max_size=2),
    st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3),
    st.lists(st.sampled_from([-1.0, 1.0]), min_size=3, max_size=3),
    st.integers(1, 4),
    st.integers(0, 2**31 - 1),
)
def test_scores_apply_the_band_and_braking_conditions(
    paper64, rule, first, others, us, signs, horizon, seed
):
    # The layer tests each candidate against the step's feasible box; that must be the
    # SPEC's conditions at every predicted state, candidate by candidate, on states where
    # those conditions decide (limbs on the edge, on the braking curve).
    static, system, params = paper64
    static = dataclasses.replace(static, horizon=horizon, feasibility=rule)
    # Limb 0's kind is fixed per run, so that every rule meets a binding limb each time.
    kinds = [first] + [k if k != "beyond" else "braking" for k in others]  # all can stop
    state = [_bound_state(k, u, sign) for k, u, sign in zip(kinds, us, signs, strict=True)]
    dev, v = jnp.asarray([x[0] for x in state]), jnp.asarray([x[1] for x in state])
    alpha = jax.random.uniform(jax.random.key(seed), (400, 3), jnp.float64, -1.1, 1.1) * A_MAX
    scores, expected, margin, in_box = _scores_and_rules(static, system, params, dev, v, alpha)
    scores, expected, margin, in_box = (np.asarray(x) for x in (scores, expected, margin, in_box))
    clear = np.abs(margin) > 1e-12
    np.testing.assert_array_equal(np.isfinite(scores)[clear], expected[clear])
    # The rules decided: some candidates inside the box were rejected by the band or the
    # braking condition.
    rejected_by_rules = int(np.sum((in_box & ~expected)[clear]))
    binding = "edge" in kinds or (rule == "braking" and "braking" in kinds)
    accepted = int(np.sum(expected))
    event(f"binding limbs {binding}, some accepted {accepted > 0}")
    if binding:
        assert rejected_by_rules > 0


def _edge_scenario(dev_frac, speed_frac, sign):
    """Start each compensating limb at a deviation whose stopping point is inside the band."""
    dev = np.asarray(dev_frac) * DELTA
    # Largest outward speed the braking condition allows from there: dev + v^2/(2a) = delta.
    room = np.maximum(DELTA - np.abs(dev) * np.sign(dev) * np.asarray(sign), 0.0)
    v = np.asarray(sign) * np.asarray(speed_frac) * np.sqrt(2 * A_MAX * room)
    return dev, v


@pytest.fixture(scope="module")
def short_episode(paper_config):
    static, params = srl_jax.build_planner(paper_config, dtype=jnp.float64)
    static = dataclasses.replace(static, n_candidates=256, n_steps=120)
    system = srl_jax.build_system(paper_config, dtype=jnp.float64)
    return static, system, params


@given(
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.lists(st.sampled_from([0.0, 0.5, 0.99, 1.0]), min_size=3, max_size=3),
    st.lists(st.sampled_from([-1.0, 1.0]), min_size=3, max_size=3),
    st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
    st.integers(0, 1000),
)
def test_braking_rule_never_leaves_the_band(short_episode, dev_frac, speed, sign, omega0, seed):
    static, system, params = short_episode
    dev, v = _edge_scenario(dev_frac, speed, sign)
    theta0 = jnp.asarray([0.3, -1.0, 0.2])
    om0 = jnp.asarray(omega0)
    scenario = srl_jax.Scenario(theta0, om0, jnp.asarray(True), theta0 + dev, om0 + v)
    result = srl_jax.episode(static, system, params, scenario, jax.random.key(seed))
    comp = list(static.compensating)
    devs = np.abs(np.asarray(result.theta - result.theta_nominal))[:, comp]
    assert devs.max() <= DELTA + BAND_TOLERANCE


def test_paper_rule_can_leave_the_band_where_braking_cannot(short_episode):
    # At the band's edge moving outward: the paper's rule (band only, one step ahead) lets
    # the limb run on until it is trapped; the braking rule starts stopping in time.
    static, system, params = short_episode
    theta0, om0 = jnp.asarray([0.3, -1.0, 0.2]), jnp.zeros(3)
    dev, v = _edge_scenario([0.9, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    fast = np.asarray(v) * 1.0
    start = srl_jax.Scenario(theta0, om0, jnp.asarray(True), theta0 + dev, om0 + fast)
    out = {}
    for mode in ("paper", "braking"):
        cfg = dataclasses.replace(static, feasibility=mode)
        r = srl_jax.episode(cfg, system, params, start, jax.random.key(0))
        out[mode] = np.abs(np.asarray(r.theta - r.theta_nominal))[:, 0].max()
    assert out["braking"] <= DELTA + BAND_TOLERANCE
    assert out["paper"] > DELTA + 1e-4


def test_rate_activation(paper_config):
    static, params = srl_jax.build_planner(paper_config, dtype=jnp.float64)
    system = srl_jax.build_system(paper_config, dtype=jnp.float64)
    rate = dataclasses.replace(static, activation="rate")
    scenario = srl_jax.Scenario.on_nominal(jnp.zeros(3), jnp.zeros(3), True, jnp.float64)
    key = jax.random.key(0)
    never = srl_jax.episode(
        rate, system, params._replace(rate_threshold=jnp.asarray(1e6)), scenario, key
    )
    off = srl_jax.episode(
        static, system, params, scenario._replace(compensate=jnp.asarray(False)), key
    )
    assert not bool(np.any(never.active))
    np.testing.assert_allclose(np.asarray(never.moment_norm), np.asarray(off.moment_norm))
    some = srl_jax.episode(
        rate, system, params._replace(rate_threshold=jnp.asarray(15.0)), scenario, key
    )
    active = np.asarray(some.active)
    assert 0 < active.sum() < 250
    assert float(some.moment_norm.mean()) < float(off.moment_norm.mean())
    devs = np.abs(np.asarray(some.theta - some.theta_nominal))
    assert devs.max() <= DELTA + BAND_TOLERANCE


def test_float32_and_float64_agree_on_the_paper_cases(paper_config):
    # Both precisions draw the same candidates (drawn in float32, then cast). The mean |M|
    # agrees to 1e-3; the compensated max is set by single fallback (braking) steps and is
    # ill-conditioned: in float64 a 1e-7 rad change of the start state moves it by as much
    # as float32 does (benchmarks/precision.py, docs/reliability.md).
    for case, max_tol in (("1-1", 5e-2), ("1-2", 1e-5), ("2-1", 5e-2), ("2-2", 1e-5)):
        a = srl_jax.simulate(paper_config, case, dtype=jnp.float32)
        b = srl_jax.simulate(paper_config, case, dtype=jnp.float64)
        assert a.moment_norm.dtype == jnp.float32 and b.moment_norm.dtype == jnp.float64
        na, nb = np.asarray(a.moment_norm, float), np.asarray(b.moment_norm)
        assert abs(na.mean() - nb.mean()) / nb.mean() < 1e-3
        assert abs(na.max() - nb.max()) / nb.max() < max_tol


def test_summarize_reports_spec_section_7_batched_or_not(paper_config):
    static, params = srl_jax.build_planner(paper_config)
    on = srl_jax.simulate(paper_config, "2-1")
    off = srl_jax.simulate(paper_config, "2-2")
    s = srl_jax.summarize(on, off, static.compensating, params.delta_max)
    norm, ref = np.asarray(on.moment_norm, float), np.asarray(off.moment_norm, float)
    dev = np.abs(np.asarray(on.theta - on.theta_nominal, float))[:, list(static.compensating)]
    np.testing.assert_allclose(float(s.max_moment), norm.max(), rtol=1e-6)
    np.testing.assert_allclose(float(s.mean_moment), norm.mean(), rtol=1e-6)
    np.testing.assert_allclose(float(s.max_moment_off), ref.max(), rtol=1e-6)
    np.testing.assert_allclose(float(s.mean_moment_off), ref.mean(), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(s.max_deviation), dev.max(axis=0), rtol=1e-6)
    assert int(s.steps_outside_band) == 0 and int(s.fallback_steps) == int(on.fallback.sum())
    # With a leading batch axis, each episode's figures are its own.
    both = jax.tree.map(lambda a, b: jnp.stack([a, b]), on, off)
    twice = jax.tree.map(lambda a: jnp.stack([a, a]), off)
    batched = srl_jax.summarize(both, twice, static.compensating, params.delta_max)
    np.testing.assert_allclose(np.asarray(batched.max_moment), [norm.max(), ref.max()], rtol=1e-6)
    assert np.asarray(batched.max_deviation).shape == (2, 3)

"""Receding-horizon planners: exact per-period feasibility, exact warm starts, the
registry, and never doing worse than no compensation."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import ROOT
from helpers import planner_section
from hypothesis import event, example, given, settings
from hypothesis import strategies as st

import srl_jax
from srl_jax.app.experiments import scenario_of
from srl_jax.control.rollout import uncompensated
from srl_jax.physics.feasibility import filter_plan, period_interval, stopping_point
from srl_jax.planners import PLANNERS, RECEDING
from srl_jax.planners.plans import INTERPOLATIONS, interpolation_matrix, n_knots, shift

DELTA = math.radians(20.0)
A_MAX = math.radians(20.0)
DT = 0.01


def _dense_extremes(dev, v, r, duration, n=2001):
    s = np.linspace(0.0, duration, n)
    path = dev + v * s + 0.5 * r * s**2
    return path.min(), path.max()


# States that make the constraints bind by construction: on and near the band's edge, on
# the braking curve (stopping point at the edge), and with the rate crossing zero inside
# the period (the parabola's peak).
binding_states = st.tuples(
    st.sampled_from(["edge", "braking", "peak", "interior"]),
    st.floats(0.0, 1.0),
    st.sampled_from([-1.0, 1.0]),
)


def _binding_state(kind, u, sign):
    if kind == "edge":  # at rest on or just inside the edge: the band binds
        dev = sign * DELTA * (1.0 - 1e-6 * u)
        v = 0.0
    elif kind == "braking":  # stops exactly at the edge: the braking condition binds
        dev = sign * DELTA * (0.2 + 0.8 * u)
        v = sign * math.sqrt(2 * A_MAX * (DELTA - abs(dev)))
    elif kind == "peak":
        # So close to the edge, so fast outwards, that the deviation peaks inside the
        # period: gap < v dt / 2 while the limb can still stop, v^2 <= 2 alpha_max gap.
        gap = 0.5 * A_MAX * DT**2 * (0.05 + 0.9 * u)
        slow, fast = 2 * gap / DT, math.sqrt(2 * A_MAX * gap)
        dev, v = sign * (DELTA - gap), sign * (slow + 0.5 * (fast - slow))
    else:
        dev = sign * DELTA * 0.8 * u
        v = -sign * 0.05 * u
    return dev, v


@given(binding_states)
def test_period_interval_is_exact(state):
    kind, u, sign = state
    dev, v = _binding_state(kind, u, sign)
    with jax.enable_x64(True):
        lo, hi = (float(x) for x in period_interval(dev, v, DT, -A_MAX, A_MAX, A_MAX, DELTA))
    event(f"state: {kind}, interval {'empty' if lo > hi else 'non-empty'}")
    if lo > hi:
        # Empty only from a state that cannot stop inside the band.
        assert abs(float(stopping_point(dev, v, A_MAX))) > DELTA - 1e-9
        return
    assert -A_MAX <= lo <= hi <= A_MAX
    for r in np.linspace(lo, hi, 7):
        low, high = _dense_extremes(dev, v, r, DT)
        assert -DELTA - 1e-12 <= low and high <= DELTA + 1e-12
        end_dev, end_v = dev + v * DT + 0.5 * r * DT**2, v + r * DT
        assert abs(float(stopping_point(end_dev, end_v, A_MAX))) <= DELTA + 1e-12
    # Just outside either end something binds: the box, the band inside the period, or
    # the braking condition at its end.
    for r, at_box in ((hi + 1e-6, hi >= A_MAX - 1e-12), (lo - 1e-6, lo <= -A_MAX + 1e-12)):
        if at_box:
            continue
        low, high = _dense_extremes(dev, v, r, DT, n=20001)
        end_dev, end_v = dev + v * DT + 0.5 * r * DT**2, v + r * DT
        outside = max(-low, high) > DELTA
        cannot_stop = abs(float(stopping_point(end_dev, end_v, A_MAX))) > DELTA
        assert outside or cannot_stop


def test_binding_states_occur():
    """The strategy above reaches every kind of binding constraint (not just the box)."""
    kinds = set()
    with jax.enable_x64(True):
        for kind in ("edge", "braking", "peak"):
            for sign in (-1.0, 1.0):
                dev, v = _binding_state(kind, 0.5, sign)
                lo, hi = (
                    float(x) for x in period_interval(dev, v, DT, -A_MAX, A_MAX, A_MAX, DELTA)
                )
                bound = hi if sign > 0 else lo
                if lo <= hi and abs(bound) < A_MAX:
                    kinds.add(kind)
                if kind == "peak":  # the rate really crosses zero inside the period
                    assert 0 < -v / bound < DT
    assert kinds == {"edge", "braking", "peak"}


# Compiled once, as the planners run it (op by op, its scan compiled anew at every call).
_filter = jax.jit(filter_plan)


@given(
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.integers(0, 2**31 - 1),
)
def test_filter_makes_any_plan_feasible_and_keeps_feasible_ones(dev_frac, v_frac, seed):
    dev0 = np.asarray(dev_frac) * DELTA * 0.99
    v0 = np.asarray(v_frac) * np.sqrt(2 * A_MAX * (DELTA - np.abs(dev0))) * 0.99
    raw = np.random.default_rng(seed).uniform(-3 * A_MAX, 3 * A_MAX, (60, 3))
    box = np.full((60, 3), A_MAX)
    with jax.enable_x64(True):
        r, dev, v, ok = (np.asarray(x) for x in _filter(dev0, v0, raw, DT, -box, box, A_MAX, DELTA))
        assert bool(ok)
        assert np.all(np.abs(r) <= A_MAX + 1e-12)
        for j in range(60):
            for i in range(3):
                low, high = _dense_extremes(dev[j, i], v[j, i], r[j, i], DT, n=201)
                assert -DELTA - 1e-12 <= low and high <= DELTA + 1e-12
        again = np.asarray(_filter(dev0, v0, r, DT, -box, box, A_MAX, DELTA)[0])
    np.testing.assert_allclose(again, r, rtol=0, atol=1e-12)


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_shift_keeps_the_trajectory(interpolation):
    periods, spacing = 37, 5
    k = n_knots(periods, spacing)
    z = np.random.default_rng(0).normal(size=(k, 2))
    phase = 0
    b = interpolation_matrix(periods, spacing, k, phase, interpolation)
    trajectory = b @ z
    for step in range(1, 12):
        z, phase = (np.asarray(x) for x in shift(jnp.asarray(z), jnp.asarray(phase), spacing))
        b = interpolation_matrix(periods, spacing, k, int(phase), interpolation)
        np.testing.assert_allclose((b @ z)[: periods - step], trajectory[step:], rtol=0, atol=1e-12)


def test_interpolations_pass_through_knots():
    periods, spacing = 30, 10
    k = n_knots(periods, spacing)
    z = np.arange(k, dtype=float)[:, None] ** 2
    for interpolation in INTERPOLATIONS:
        values = interpolation_matrix(periods, spacing, k, 0, interpolation) @ z
        np.testing.assert_allclose(values[::spacing, 0], z[1 : 1 + 3, 0])


def test_registry_is_what_the_config_accepts(paper_config):
    assert set(RECEDING) < set(PLANNERS) and "held" in PLANNERS
    data = paper_config.model_dump(exclude={"source"})
    data["planner"]["kind"] = "no_such_planner"
    with pytest.raises(srl_jax.ConfigError, match="planner.kind.*" + ", ".join(PLANNERS)):
        srl_jax.parse_config(data)


@pytest.fixture(scope="module")
def recommended():
    config = srl_jax.load_config(ROOT / "configs" / "recommended.yaml")
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    return config, static, params, srl_jax.build_system(config, dtype=jnp.float64)


@pytest.mark.parametrize("kind", RECEDING)
def test_every_receding_planner_stays_in_the_band(recommended, kind):
    config, static, params, system = recommended
    static = dataclasses.replace(static, kind=kind, horizon=50, n_steps=100)
    with jax.enable_x64(True):
        scenario = scenario_of(config, "2-1", dtype=jnp.float64)
        result = srl_jax.episode(static, system, params, scenario, jax.random.key(0))
        off = uncompensated(static, system, params, scenario)
    dev = np.abs(np.asarray(result.theta - result.theta_nominal))[:, list(static.compensating)]
    assert dev.max() <= DELTA + 1e-9
    assert int(np.sum(result.fallback)) == 0
    assert np.all(np.isfinite(np.asarray(result.alpha)))
    assert float(np.mean(result.moment_norm)) < float(np.mean(off.moment_norm))


start_states = st.tuples(
    st.floats(-180, 180),
    st.floats(-180, 180),
    st.floats(-180, 180),
    st.floats(-90, 90),
    st.floats(-90, 90),
    st.floats(-90, 90),
)
"""Start states (deg, deg/s) of the compensating limbs: any angle, rates up to 90 deg/s."""


def _never_worse(
    config, static, params, system, state, dtype=jnp.float64, rise=1e-3, note=event, of_first=False
):
    """With the window reaching the episode's end, the cost-to-go of the chosen plans can
    only fall (the shifted previous plan is always a candidate), so the closed loop's mean
    objective (|M|, or the config's) is at most the first plan's, at most the uncompensated
    episode's."""
    theta0, omega0 = np.radians(state[:3]), np.radians(state[3:])
    with jax.enable_x64(dtype == jnp.float64):
        scenario = scenario_of(config, theta0=theta0, omega0=omega0, dtype=dtype)
        result = srl_jax.episode(static, system, params, scenario, jax.random.key(0))
        off = uncompensated(static, system, params, scenario)
        norm = np.asarray(srl_jax.objective_series(static, system, params, result), float)
        norm_off = np.asarray(srl_jax.objective_series(static, system, params, off), float)
    on_mean, off_mean = norm.mean(), norm_off.mean()
    note(f"reduction {'> 10' if on_mean < 0.9 * off_mean else '<= 10'} %")
    assert on_mean <= off_mean * (1 + (1e-9 if dtype == jnp.float64 else 1e-5))
    # The chain itself: each step's chosen cost-to-go (a mean over the periods left) times
    # the periods left falls by at least the period's own cost, up to round-off amplified by
    # the safety filter, checked to ``rise`` relative. The filter is not Lipschitz where a
    # limb rides the braking curve near the band's edge (its bounds are square roots of the
    # distance left), and the planner measures the deviation through the angles (theta =
    # nominal + deviation, then theta - nominal), 1e-16 rad off the one its plan predicted.
    # The @examples below were found by CI runs with new examples; they rise by 2.0e-6 and
    # 3.0e-5, and from the predicted deviation itself the shifted plan costs the prediction
    # to 12 digits in both (benchmarks/cost_to_go.py, which also gives 60 random states'
    # largest rise).
    left = static.n_steps - np.arange(static.n_steps)
    to_go = np.asarray(result.cost, float) * left
    scale = to_go[0] if of_first else to_go[:-1]  # relative to the first cost-to-go, or each
    assert np.all(to_go[1:] <= to_go[:-1] - norm[:-1] + rise * scale)


@given(start_states)
@example((-33.0, -52.0, 21.0, -4.0, 7.5, 3.0))  # found by CI: the cost-to-go rose 2.0e-6
@example((-29.864301673556916, 0.0, -9.669347323052605, 0.0, -17.45671823802322, 4.53863551460509))
def test_recommended_planner_is_never_worse_than_no_compensation(recommended, state):
    _never_worse(*recommended, state)


@settings(max_examples=5, deadline=None)
@given(start_states)
def test_never_worse_with_an_objective(state):
    # configs/balance.yaml's objective (|M|, the moment about L5/S1, the CoP shift, the
    # jerk) and planner, its window to the end of a shorter episode.
    config = srl_jax.replace(
        srl_jax.load_config(ROOT / "configs" / "balance.yaml"),
        {"planner.n_steps": 60, "planner.plan.horizon_s": 0.6},
    )
    with jax.enable_x64(True):
        static, params, system = srl_jax.build(config, dtype=jnp.float64)
    _never_worse(config, static, params, system, state)


def test_same_seed_same_result_and_no_recompilation(recommended):
    config, static, params, system = recommended
    with jax.enable_x64(True):
        a = scenario_of(config, "2-1", dtype=jnp.float64)
        b = scenario_of(config, "1-1", dtype=jnp.float64)
        first = srl_jax.episode(static, system, params, a, jax.random.key(3))
        size = srl_jax.episode._cache_size()
        again = srl_jax.episode(static, system, params, a, jax.random.key(3))
        srl_jax.episode(static, system, params, b, jax.random.key(4))
        assert srl_jax.episode._cache_size() == size
    np.testing.assert_array_equal(np.asarray(first.alpha), np.asarray(again.alpha))


def test_probe_plans_are_every_direction_combination():
    from srl_jax.planners.receding import _probes

    z = jnp.zeros((5, 3))
    probes = np.asarray(_probes(z, jnp.asarray(2.0), 0.5))
    assert probes.shape == (8, 5, 3)
    assert {tuple(p[0]) for p in probes} == {
        (a, b, c) for a in (-1.0, 1.0) for b in (-1.0, 1.0) for c in (-1.0, 1.0)
    }
    assert np.all(probes == probes[:, :1])  # held over the whole window


def test_recommended_float32_agrees_with_float64_on_every_shipped_case():
    # The mean |M| agrees to 1e-3 on every case; the max of an uncompensated case to 1e-6.
    # The compensated max does not agree to 1e-3 and cannot (docs/reliability.md,
    # benchmarks/results/precision_recommended.log): in float64 alone a 1e-7 rad change of
    # the start state, float32's round-off on an angle, moves it by as much as float32 does
    # (the receding plans ride the band's edge and their search takes other branches), so
    # it is only checked against that measured spread.
    config = srl_jax.load_config(ROOT / "configs" / "recommended.yaml")
    for case, spec in config.cases.items():
        runs = [srl_jax.simulate(config, case, dtype=d) for d in (jnp.float32, jnp.float64)]
        norm32, norm64 = (np.asarray(r.moment_norm, float) for r in runs)
        assert norm32.mean() == pytest.approx(norm64.mean(), rel=1e-3), case
        assert norm32.max() == pytest.approx(norm64.max(), rel=3e-2 if spec.compensate else 1e-6)


# Two random starts (deg, deg/s) where the recommended planner's max |M| ends above the
# uncompensated episode's (found by drawing 250 starts as benchmarks/planners.py does).
@pytest.fixture(scope="module")
def recommended_mjx_float32():
    config = srl_jax.replace(
        srl_jax.load_config(ROOT / "configs" / "paper_mjx.yaml"),
        planner_section(ROOT / "configs" / "recommended.yaml"),
    )
    static, params = srl_jax.build_planner(config, dtype=jnp.float32)
    return config, static, params, srl_jax.build_system(config, dtype=jnp.float32)


@pytest.mark.slow
@settings(max_examples=4, deadline=None)
@given(start_states)
@example((36.745839723245226, -22.02574951146118, -42.1153699759733,
          7.940479612732432, -2.0582359695849526, 11.95757963852536))  # fmt: skip
def test_never_worse_on_mjx_in_float32(recommended_mjx_float32, state):
    # The recommended planner on the MJX backend in float32 (issue 30): never above the
    # uncompensated mean, and the chain of cost-to-go, with float32's round-off. Near the
    # episode's end a step's cost-to-go rises by up to 8.1e-4 of what was left (the issue's
    # trial saw 2.4e-3): the float32 round-off of the measured deviation through the
    # filter (the analytic backend shows the same, 4.4e-4; float64 MJX 7.7e-12), divided by
    # a remainder of a few periods' cost. Against the first step's cost-to-go the largest
    # rise over 24 starts (+-60 deg and +-20 deg/s, and any angle up to 90 deg/s) is
    # 1.0e-4 (python benchmarks/cost_to_go_float32.py, results/cost_to_go_float32.log).
    _never_worse(*recommended_mjx_float32, state, dtype=jnp.float32, rise=1e-3, of_first=True)


HARD_START = (
    -40.72175894698478, -44.982360420402976, 3.075542779470489,
    13.048933870846604, -17.526122585057088, -16.280320293510865,
)  # fmt: skip
"""benchmarks/first_plan.py's worst state of seed 1 without a first plan (deg, deg/s):
float32, 1.88 x the offline optimum's mean |M| (0.895 N m) without, 1.01 with 150 steps."""


def test_the_first_plan_finds_what_the_steps_miss(recommended):
    # plan.first_steps: the first plan descended through the safety filter from every start
    # the first step scores. On this start the steps alone end in the wrong basin; with the
    # first plan the chain of never-worse holds as before, and the mean |M| falls by half.
    config, static, params, system = recommended
    first = dataclasses.replace(static, first_steps=150)
    _never_worse(config, first, params, system, HARD_START, note=print)
    theta0, omega0 = np.radians(HARD_START[:3]), np.radians(HARD_START[3:])
    with jax.enable_x64(True):
        scenario = scenario_of(config, theta0=theta0, omega0=omega0, dtype=jnp.float64)
        without, with_first = (
            np.asarray(srl_jax.episode(s, system, params, scenario, jax.random.key(0)).moment_norm)
            for s in (static, first)
        )
    assert with_first.mean() < 0.6 * without.mean()


ADAM_MISS_START = (
    1.30666613598396, -77.28945159512106, -24.599226863337663,
    6.8122658695390825, 7.714489293408931, -13.450333821873283,
)  # fmt: skip
"""benchmarks/first_plan.py's worst state of seed 1 with 150 Adam steps for the first plan
(deg, deg/s; state 46): float64, mean |M| 4.04 N m without a first plan, 4.05 with those
steps, 3.88 with 30 L-BFGS iterations, 3.82 with the 150 Adam steps then 60 L-BFGS
iterations from their 3 best ends (``first_polish``), 3.83 with 30 L-BFGS iterations whose line
search backtracks (``first_linesearch: backtracking``)."""


@pytest.mark.slow
def test_the_first_plan_by_lbfgs_finds_what_adam_misses(recommended):
    # plan.first_solver: lbfgs, the first plan's descents by L-BFGS with a line search. On
    # this start 150 Adam steps end where the steps alone do; 30 L-BFGS iterations find a
    # plan 4 % lower, and the chain of never-worse holds from it. So do 60 L-BFGS
    # iterations from the best 3 of the Adam steps' ends (plan.first_polish), and 30 L-BFGS
    # iterations whose line search backtracks (plan.first_linesearch: backtracking).
    config, static, params, system = recommended
    adam = dataclasses.replace(static, first_steps=150)
    lbfgs = dataclasses.replace(static, first_steps=30, first_solver="lbfgs")
    polish = dataclasses.replace(adam, first_polish=60)
    backtracking = dataclasses.replace(lbfgs, first_linesearch="backtracking")
    _never_worse(config, lbfgs, params, system, ADAM_MISS_START, note=print)
    theta0, omega0 = np.radians(ADAM_MISS_START[:3]), np.radians(ADAM_MISS_START[3:])
    with jax.enable_x64(True):
        scenario = scenario_of(config, theta0=theta0, omega0=omega0, dtype=jnp.float64)
        without, by_adam, by_lbfgs, by_polish, by_backtracking = (
            np.asarray(srl_jax.episode(s, system, params, scenario, jax.random.key(0)).moment_norm)
            for s in (static, adam, lbfgs, polish, backtracking)
        )
    runs = (without, by_adam, by_lbfgs, by_polish, by_backtracking)
    means = ", ".join(f"{x.mean():.2f}" for x in runs)
    print(
        "mean |M| without a first plan, by Adam, by L-BFGS, by Adam then L-BFGS, by L-BFGS "
        f"backtracking: {means} N m"
    )
    assert by_adam.mean() > 0.995 * without.mean()  # the case for L-BFGS
    assert by_lbfgs.mean() < 0.97 * min(without.mean(), by_adam.mean())
    assert by_polish.mean() < 0.97 * min(without.mean(), by_adam.mean())
    assert by_backtracking.mean() < 0.97 * min(without.mean(), by_adam.mean())
    # The line search asked for: its first plan is not the zoom search's (3.83 against 3.88).
    assert abs(by_backtracking.mean() - by_lbfgs.mean()) > 1e-3 * by_lbfgs.mean()


PEAK_STARTS = [
    ((-36.79007424644317, -51.13855420160544, -48.86649976585882),
     (17.41497170688885, -5.394640076333772, -12.966493074246412)),
    ((-59.99983678491097, -82.74869898615859, -34.24182501561996),
     (-3.293853898340231, 4.062809249584699, 19.241224695641776)),
]  # fmt: skip


@pytest.mark.parametrize("start", PEAK_STARTS)
def test_peak_guard_keeps_max_below_uncompensated(recommended, start):
    # plan.peak_guard (the recommended config's default): every applied period's |M| at or
    # below the uncompensated episode's peak, by construction (the nominal continuation is
    # the uncompensated episode at step 0, the shifted plan keeps the bound after it);
    # without the guard these starts end above it.
    config, static, params, system = recommended
    assert static.peak_guard  # configs/recommended.yaml's default
    static, guarded = (dataclasses.replace(static, peak_guard=on) for on in (False, True))
    theta0, omega0 = (np.radians(x) for x in start)
    with jax.enable_x64(True):
        scenario = scenario_of(config, theta0=theta0, omega0=omega0, dtype=jnp.float64)
        off = np.asarray(uncompensated(static, system, params, scenario).moment_norm)
        free, kept = (
            np.asarray(srl_jax.episode(s, system, params, scenario, jax.random.key(0)).moment_norm)
            for s in (static, guarded)
        )
    assert free.max() > off.max() * (1 + 1e-6)  # the case for the guard
    assert kept.max() <= off.max() * (1 + 1e-9)
    assert kept.mean() <= off.mean()


def test_peak_ratchet_makes_the_max_well_conditioned(recommended):
    # plan.peak_ratchet: each step's plans keep |M| at or below the applied plan's own
    # predicted peak too (its shift keeps it). On case 2-1 (float64) a 1e-7 rad change of
    # the start moves the max by 5.7e-3 without it, as the search takes another branch,
    # and by 1.3e-5 with it (benchmarks/results/precision_trials.log); the never-worse
    # chain holds, and the max stays below the uncompensated peak.
    config, static, params, system = recommended
    ratchet = dataclasses.replace(static, peak_ratchet=True)
    case = config.cases["2-1"]
    start = (*case.theta0_deg, *case.omega0_deg_s)
    _never_worse(config, ratchet, params, system, start, note=print)
    theta0, omega0 = np.radians(case.theta0_deg), np.radians(case.omega0_deg_s)
    with jax.enable_x64(True):
        maxima = []
        for eps in (0.0, 1e-7, -1e-7):
            scenario = scenario_of(
                config, theta0=theta0, omega0=omega0, theta_start=theta0 + eps,
                omega_start=omega0, compensate=True, dtype=jnp.float64,
            )  # fmt: skip
            result = srl_jax.episode(ratchet, system, params, scenario, jax.random.key(0))
            maxima.append(float(np.asarray(result.moment_norm).max()))
        off = np.asarray(uncompensated(ratchet, system, params, scenario).moment_norm)
    assert max(abs(m / maxima[0] - 1) for m in maxima[1:]) < 1e-3
    assert maxima[0] <= off.max() * (1 + 1e-9)


@pytest.mark.parametrize(
    "config_name",
    ["recommended.yaml", "balance.yaml", pytest.param("bending.yaml", marks=pytest.mark.slow)],
)
def test_kept_cotangent_leaves_the_windows_gradient_as_it_was(config_name, monkeypatch):
    """``core.fusion.kept_cotangent`` on the terms' components moves where XLA computes
    the smooth cost's gradient, not its value: the window's gradient (float32, as the
    latency benchmarks run) equals the one without it, to the bit, with |M| alone, with
    an objective and on a moving trunk; a non-finite cotangent passes unchanged."""
    from srl_jax.control.rollout import paper_nominal
    from srl_jax.core.fusion import kept_cotangent
    from srl_jax.core.types import Scenario
    from srl_jax.task import task as task_module
    from srl_jax.task.task import make_task
    from srl_jax.task.window import window_task

    config = srl_jax.load_config(ROOT / "configs" / config_name)
    if config_name == "bending.yaml":
        config = srl_jax.replace(config, {"wearer.sensing.future": "known"})
    static, params, system = srl_jax.build(config, dtype=jnp.float32)
    comp = jnp.asarray(static.compensating)
    scenario = Scenario.on_nominal(
        jnp.radians(jnp.array([40.0, -70, -20])), jnp.radians(jnp.array([10.0, -10, 20]))
    )
    t = 0.5 + jnp.arange(static.horizon + 1, dtype=jnp.float32) * params.dt
    nominal = paper_nominal(static, params, scenario, t, seen_at=t[0])
    r = 0.3 * jnp.sin(jnp.arange(3 * static.horizon, dtype=jnp.float32)).reshape(-1, 3)

    def gradient(r):
        task = make_task(static, system, params, nominal)
        th, om = nominal.theta[0, comp] + 0.01, nominal.omega[0, comp] - 0.02
        window = window_task(task, th, om, jnp.asarray(200))
        return jax.grad(window.smooth_cost)(r)

    kept = np.asarray(jax.jit(lambda x: gradient(x))(r))  # a fresh trace each
    monkeypatch.setattr(task_module, "kept_cotangent", lambda x: x)
    plain = np.asarray(jax.jit(lambda x: gradient(x))(r))
    assert np.all(np.isfinite(plain)) and np.max(np.abs(plain)) > 0
    np.testing.assert_array_equal(kept, plain)

    ct = (jnp.array([jnp.nan, 1.0]), jnp.array([2.0, jnp.inf]))
    _, vjp = jax.vjp(kept_cotangent, (jnp.zeros(2), jnp.zeros(2)))
    for got, want in zip(vjp(ct)[0], ct, strict=True):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))

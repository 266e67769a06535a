"""Beyond random search: projection, refinement, MPPI, CEM and the offline optimum."""

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
import scipy.optimize
from conftest import ROOT
from hypothesis import given
from hypothesis import strategies as st
from jax.test_util import check_grads

import srl_jax
from srl_jax.app.experiments import BAND_TOLERANCE, scenario_of
from srl_jax.control.offline import OptimumSettings, deviation_of, evaluate_plan, solve_optimum
from srl_jax.physics.feasibility import feasible_interval, predict
from srl_jax.planners.refine import (
    backtracking_linesearch,
    bounded_zoom_linesearch,
    lbfgs,
    make_optimizer,
    refine,
)

DELTA = math.radians(20.0)
A_MAX = math.radians(20.0)

states = st.tuples(
    st.lists(st.floats(-0.999, 0.999), min_size=3, max_size=3),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.integers(1, 20),
)


def _state(dev_frac, v_frac):
    """A state inside the band whose stopping point is inside the band too."""
    dev = np.asarray(dev_frac) * DELTA
    room = DELTA - np.abs(dev)
    v = np.asarray(v_frac) * np.sqrt(2 * A_MAX * room) * 0.999
    return jnp.asarray(dev), jnp.asarray(v)


def _box(dev, v, horizon):
    tau = 0.01 * jnp.arange(1, horizon + 1, dtype=jnp.float64)
    th, om = predict(dev, v, jnp.zeros(3), tau)
    lo, hi = feasible_interval(th, om[-1], tau, A_MAX, DELTA, braking=True)
    return tau, lo, hi


def _feasible(dev, v, alpha, tau, slack=1e-12):
    th, om = predict(dev, v, alpha, tau)
    return (
        bool(jnp.all(jnp.abs(th) <= DELTA + slack))
        and bool(jnp.all(jnp.abs(alpha) <= A_MAX + slack))
        and bool(jnp.all(jnp.abs(th[-1] + om[-1] * jnp.abs(om[-1]) / (2 * A_MAX)) <= DELTA + slack))
    )


@given(states, st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
def test_projection_is_feasible_and_keeps_feasible_points(state, raw):
    dev, v = _state(*state[:2])
    tau, lo, hi = _box(dev, v, state[2])
    assert bool(jnp.all(lo <= hi))  # never empty inside the invariant set
    projected = optax.projections.projection_box(jnp.asarray(raw) * A_MAX, lo, hi)
    assert _feasible(dev, v, projected, tau)
    inside = 0.5 * (lo + hi)
    assert _feasible(dev, v, inside, tau)
    np.testing.assert_array_equal(
        np.asarray(optax.projections.projection_box(inside, lo, hi)), np.asarray(inside)
    )


def _cost_fn(system, static, params, theta, omega, horizon):
    static = dataclasses.replace(static, horizon=horizon)
    rest = jnp.zeros((horizon + 1, 4), theta.dtype)
    return srl_jax.step_problem(
        static, system, params, theta, omega, srl_jax.Nominal(rest, rest, rest)
    ).cost


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def _refined(static, name, horizon, system, params, theta, omega, incumbent, lo, hi):
    """One refinement, compiled once per (optimizer, horizon) instead of run eagerly."""
    cost = _cost_fn(system, static, params, theta, omega, horizon)
    best, best_cost = refine(cost, incumbent, lo, hi, make_optimizer(name, 0.05), 10)
    return best, best_cost, cost(incumbent), cost(best)


@given(
    states,
    st.sampled_from(["sgd", "adam", "rmsprop"]),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.sampled_from([1, 4, 20]),
)
def test_refinement_never_returns_a_worse_cost(paper64, state, name, start, horizon):
    static, system, params = paper64
    dev, v = _state(*state[:2])
    tau, lo, hi = _box(dev, v, horizon)
    theta = jnp.asarray([0.5, -1.0, 0.3]) + dev
    incumbent = optax.projections.projection_box(jnp.asarray(start) * A_MAX, lo, hi)
    best, best_cost, start_cost, cost_of_best = _refined(
        static, name, horizon, system, params, theta, v, incumbent, lo, hi
    )
    assert float(best_cost) <= float(start_cost) + 1e-12
    np.testing.assert_allclose(float(best_cost), float(cost_of_best), rtol=1e-12)
    assert _feasible(dev, v, best, tau)


def test_gradients_of_the_costs(paper64):
    static, system, params = paper64
    theta, omega = jnp.asarray([0.4, -1.2, 0.1]), jnp.asarray([0.1, -0.2, 0.3])
    for horizon in (1, 5):
        cost = jax.jit(_cost_fn(system, static, params, theta, omega, horizon))
        check_grads(cost, (jnp.asarray([0.1, -0.2, 0.05]),), order=2, modes=("fwd", "rev"))
    short = dataclasses.replace(static, n_steps=20)
    scenario = srl_jax.Scenario.on_nominal(theta, omega, True, jnp.float64)
    plan = jnp.full((20, 3), 0.05)
    check_grads(
        jax.jit(lambda a: jnp.mean(evaluate_plan(short, system, params, scenario, a).moment_norm)),
        (plan,),
        order=1,
        modes=("rev",),
    )
    check_grads(
        jax.jit(lambda th: srl_jax.moment_about_t10(system, th, jnp.ones(4), jnp.ones(4))),
        (jnp.asarray([0.1, 0.2, 0.3, 0.4]),),
        order=2,
    )


@pytest.fixture(scope="module")
def short(paper_config):
    static, params = srl_jax.build_planner(paper_config, dtype=jnp.float64)
    static = dataclasses.replace(static, n_candidates=256, n_steps=100)
    return static, srl_jax.build_system(paper_config, dtype=jnp.float64), params


@pytest.mark.parametrize(
    ("sampler", "horizon", "refine_steps"),
    [("mppi", 1, 0), ("cem", 1, 0), ("mppi", 5, 0), ("cem", 5, 0), ("uniform", 5, 5)],
)
@given(
    st.lists(st.floats(-0.99, 0.99), min_size=3, max_size=3),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.integers(0, 100),
)
def test_samplers_never_leave_the_band(
    short, sampler, horizon, refine_steps, dev_frac, v_frac, seed
):
    static, system, params = short
    static = dataclasses.replace(
        static, sampler=sampler, horizon=horizon, refine_steps=refine_steps
    )
    dev, v = _state(dev_frac, v_frac)
    theta0, omega0 = jnp.asarray([0.3, -1.0, 0.2]), jnp.asarray([0.1, -0.1, 0.2])
    scenario = srl_jax.Scenario(theta0, omega0, jnp.asarray(True), theta0 + dev, omega0 + v)
    result = srl_jax.episode(static, system, params, scenario, jax.random.key(seed))
    devs = np.abs(np.asarray(result.theta - result.theta_nominal))[:, list(static.compensating)]
    assert devs.max() <= DELTA + BAND_TOLERANCE


@pytest.mark.parametrize("sampler", ["mppi", "cem"])
def test_samplers_lower_the_moment_like_the_paper_planner(paper_config, sampler):
    static, params = srl_jax.build_planner(paper_config)
    system = srl_jax.build_system(paper_config)
    scenario = scenario_of(paper_config, "1-1")
    off = srl_jax.episode(
        static, system, params, scenario._replace(compensate=jnp.asarray(False)), jax.random.key(0)
    )
    on = srl_jax.episode(
        dataclasses.replace(static, sampler=sampler), system, params, scenario, jax.random.key(0)
    )
    assert float(on.moment_norm.mean()) < 0.7 * float(off.moment_norm.mean())


def test_refined_config_runs_and_is_no_worse_on_the_paper_cases():
    refined = srl_jax.load_config(ROOT / "configs" / "paper_refined.yaml")
    paper = srl_jax.load_config(ROOT / "configs" / "paper.yaml")
    assert refined.planner.refine.steps > 0 and paper.planner.refine.steps == 0
    for case in ("1-1", "2-1"):
        a = srl_jax.simulate(refined, case=case)
        b = srl_jax.simulate(paper, case=case)
        assert float(a.moment_norm.mean()) <= float(b.moment_norm.mean()) * (1 + 1e-3)
        dev = np.abs(np.asarray(a.theta - a.theta_nominal))
        assert dev.max() <= DELTA + BAND_TOLERANCE


@pytest.fixture(scope="module")
def optimum_100(paper_config):
    """Case 2-1 over 100 steps in a 5 deg band (so it binds), its offline optimum (float64)."""
    config = srl_jax.replace(paper_config, {"planner.n_steps": 100, "planner.delta_max_deg": 5})
    best = srl_jax.optimum(config, "2-1")
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    scenario = scenario_of(config, "2-1", dtype=jnp.float64)
    return config, best, (static, system, params, scenario)


def test_offline_optimum_is_feasible_and_locally_optimal(optimum_100):
    # Feasibility checked from the result's arrays (box, band, braking at the end), and
    # local optimality by perturbation: no feasible plan near the optimum, along random
    # directions or along the negative gradient, has a lower mean |M|.
    import srl_jax.control.offline as offline

    config, best, (static, system, params, scenario) = optimum_100
    comp, dt = list(static.compensating), float(params.dt)
    delta, slack = float(params.delta_max), offline.VIOLATION_TOLERANCE
    omega_c = np.asarray(scenario.omega0)  # the compensating limbs' nominal rates

    def margins(result, plan):
        """Box, band and end braking of a plan, from the result's arrays (NumPy)."""
        dev = np.asarray(result.theta - result.theta_nominal)[:, comp]
        rate = np.asarray(result.omega)[:, comp] - omega_c
        dev_end = dev[-1] + rate[-1] * dt + 0.5 * plan[-1] * dt**2
        v_end = rate[-1] + plan[-1] * dt
        stop = np.abs(dev_end + v_end * np.abs(v_end) / (2 * A_MAX))
        return np.abs(plan).max(), np.abs(dev).max(), stop.max()

    alpha = np.asarray(best.alpha)[:, comp]
    box, band, stop = margins(best, alpha)
    assert box <= A_MAX + slack and band <= delta + slack and stop <= delta + slack
    # The end braking condition (or the band) binds: the checks are not vacuous.
    assert max(stop, band) > delta - 1e-6

    cost = jax.jit(
        lambda a: jnp.mean(evaluate_plan(static, system, params, scenario, a).moment_norm)
    )
    optimum = float(cost(alpha))
    assert optimum == pytest.approx(float(np.mean(best.moment_norm)), rel=1e-12)
    gradient = np.asarray(jax.grad(cost)(jnp.asarray(alpha)))
    rng = np.random.default_rng(0)
    directions = [-gradient / np.abs(gradient).max()] + [
        rng.normal(size=alpha.shape) for _ in range(8)
    ]
    tried = 0
    for direction in directions:
        for step in (1e-2, 1e-3, 1e-4):
            plan = np.clip(alpha + step * A_MAX * direction, -A_MAX, A_MAX)
            result = evaluate_plan(static, system, params, scenario, jnp.asarray(plan))
            if max(margins(result, plan)[1:]) > delta:
                continue  # infeasible (band or end braking): not a competitor
            tried += 1
            assert float(cost(plan)) >= optimum * (1 - 1e-6), (step, float(cost(plan)), optimum)
    assert tried >= 10


@pytest.mark.slow
def test_offline_optimum_of_the_max_objective(optimum_100):
    # objective="max" minimises a smooth max of |M| (a log-sum-exp at 0.5 N m, computed
    # here in NumPy): each objective's optimum wins on its own objective.
    config, mean_best, _ = optimum_100
    best = srl_jax.optimum(config, "2-1", objective="max")

    def smooth_max(norm, tau=0.5):
        norm = np.asarray(norm, float)
        return tau * np.log(np.mean(np.exp((norm - norm.max()) / tau))) + norm.max()

    assert smooth_max(best.moment_norm) < smooth_max(mean_best.moment_norm)
    assert float(np.mean(mean_best.moment_norm)) < float(np.mean(best.moment_norm))
    off = srl_jax.simulate(config, "2-1", compensate=False)
    assert smooth_max(best.moment_norm) < smooth_max(off.moment_norm)
    dev = np.abs(np.asarray(best.theta - best.theta_nominal))
    assert dev.max() <= np.radians(5.0) + BAND_TOLERANCE


def test_offline_optimum_without_a_feasible_start_is_refused(paper_config, monkeypatch):
    import srl_jax.app.experiments as experiments
    import srl_jax.control.offline as offline

    config = srl_jax.replace(paper_config, {"planner.n_steps": 20})
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    scenario = scenario_of(config, "2-1", dtype=jnp.float64)
    # Two starts far outside the box and a solver with one step: neither gets feasible;
    # the least violating start is returned, with its violation (each start's own: that
    # start twice, one compiled program for the three).
    starts = jnp.stack([jnp.full((20, 3), 3.0, jnp.float64), jnp.full((20, 3), 30.0, jnp.float64)])
    settings = OptimumSettings(outer=1, inner=1)

    def violation_of(starts):
        return float(
            offline.optimise_episode(static, system, params, scenario, starts, settings)[2]
        )

    each = [violation_of(jnp.stack([s, s])) for s in starts]
    assert min(each) > offline.VIOLATION_TOLERANCE and max(each) > min(each)
    assert violation_of(starts) == min(each)
    # srl_jax.optimum says so rather than return an infeasible plan (with the same
    # one-step solver, and every plan counted infeasible).
    one_step = functools.partial(OptimumSettings, **settings._asdict())
    monkeypatch.setattr(experiments, "OptimumSettings", one_step)
    monkeypatch.setattr(offline, "VIOLATION_TOLERANCE", -1.0)
    with pytest.raises(RuntimeError, match="did not converge to a feasible plan"):
        srl_jax.optimum(config, "2-1")


def test_offline_optimum_agrees_with_slsqp_on_a_short_episode(paper64):
    # A 30-step episode of case 2-1's initial state: the augmented Lagrangian and SciPy's
    # SLSQP (box bounds, the band as linear inequalities, no terminal braking) agree.
    static, system, params = paper64
    static = dataclasses.replace(static, n_steps=30)
    theta0 = jnp.radians(jnp.asarray([40.0, -70.0, -20.0]))
    omega0 = jnp.radians(jnp.asarray([10.0, -10.0, 20.0]))
    scenario = srl_jax.Scenario.on_nominal(theta0, omega0, True, jnp.float64)
    # A tighter band so that it binds within 30 steps.
    params = params._replace(delta_max=jnp.asarray(math.radians(0.5)))
    settings = OptimumSettings(terminal_braking=False)
    plan, value, violation = solve_optimum(
        static, settings, system, params, scenario, jnp.zeros((30, 3))
    )
    assert float(violation) < 1e-9

    def objective(x):
        return jnp.mean(
            evaluate_plan(static, system, params, scenario, x.reshape(30, 3)).moment_norm
        )

    f = jax.jit(jax.value_and_grad(objective))
    A = np.asarray(
        jax.jacfwd(
            lambda x: deviation_of(x.reshape(30, 3), jnp.zeros(3), jnp.zeros(3), params.dt)[0][
                1:
            ].ravel()
        )(jnp.zeros(90))
    )
    d, a = float(params.delta_max), float(params.alpha_max)
    ref = scipy.optimize.minimize(
        lambda x: tuple(np.asarray(v) for v in f(jnp.asarray(x))),
        np.zeros(90),
        jac=True,
        method="SLSQP",
        bounds=[(-a, a)] * 90,
        constraints=[
            {"type": "ineq", "fun": lambda x: d - A @ x, "jac": lambda x: -A},
            {"type": "ineq", "fun": lambda x: d + A @ x, "jac": lambda x: A},
        ],
        options={"maxiter": 500, "ftol": 1e-12},
    )
    assert ref.success, ref.message
    # The augmented Lagrangian is a reference to within a few 1e-4 (a local method on a
    # non-convex problem, stopped after a fixed number of iterations).
    assert abs(float(value) - ref.fun) / ref.fun < 5e-4
    binding = np.abs(A @ ref.x) > d - 1e-6
    assert binding.any()  # the band really constrains this problem


@pytest.mark.parametrize("shape", [(2998, 3), (7,), (5, 2, 3)])
def test_candidate_draws_are_jax_random_bit_for_bit(shape):
    # srl_jax unrolls JAX's threefry for speed on the CPU; the draws must stay JAX's own.
    from srl_jax.planners.samplers import _unit_uniform, standard_normal

    keys = (jax.random.key(0), jax.random.key(12345), jax.random.PRNGKey(7))
    for key in keys + (jax.random.key(3, impl="rbg"),):
        ours = jax.jit(_unit_uniform, static_argnums=1)(key, shape)
        theirs = jax.random.uniform(key, shape, jnp.float32, -1.0, 1.0)
        np.testing.assert_array_equal(np.asarray(ours), np.asarray(theirs))
        ours = jax.jit(standard_normal, static_argnums=1)(key, shape)
        theirs = jax.random.normal(key, shape, jnp.float32)
        np.testing.assert_array_equal(np.asarray(ours), np.asarray(theirs))


@pytest.mark.parametrize("name", ["sgd", "adam", "rmsprop"])
def test_a_refined_step_is_never_worse_than_the_same_step_unrefined(paper64, name):
    # Same key, same candidates: refinement starts from the sampled choice and keeps the
    # best iterate, so each step's cost can only fall (checked over steps of an episode's
    # states, on and off the band's edge).
    static, system, params = paper64
    plain = dataclasses.replace(static, n_candidates=64)
    refined = dataclasses.replace(plain, refine_steps=5, refine_optimizer=name)
    step = jax.jit(srl_jax.layer_step, static_argnums=0)
    rng = np.random.default_rng(4)
    zeros = jnp.zeros((2, 4))
    nominal = srl_jax.Nominal(zeros, zeros, zeros)
    improved = 0
    for k in range(12):
        dev, v = _state(rng.uniform(-0.99, 0.99, 3), rng.uniform(-1, 1, 3))
        state = srl_jax.LayerState(jax.random.key(k), jnp.zeros(3))
        _, _, a = step(plain, system, params, state, dev, v, nominal)
        _, _, b = step(refined, system, params, state, dev, v, nominal)
        assert float(b.cost) <= float(a.cost) + 1e-12, k
        improved += float(b.cost) < float(a.cost) - 1e-9
    assert improved > 0  # refinement did something


def _lbfgs_run(optimizer, f, x0, iterations):
    """``iterations`` L-BFGS steps on f from each row of x0 (vmapped, as the first plan's
    starts are): the iterates and each step's line-search steps."""
    value_and_grad = optax.value_and_grad_from_state(f)

    def run(x):
        def body(carry, _):
            x, state = carry
            value, grad = value_and_grad(x, state=state)
            updates, state = optimizer.update(grad, state, x, value=value, grad=grad, value_fn=f)
            x = optax.apply_updates(x, updates)
            return (x, state), (x, optax.tree.get(state, "num_linesearch_steps"))

        return jax.lax.scan(body, (x, optimizer.init(x)), None, length=iterations)[1]

    return jax.jit(jax.vmap(run))(x0)


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_the_bounded_zoom_search_is_optaxs_own_where_its_loop_ends(dtype):
    # srl_jax.planners.refine.lbfgs (the offline optimum's and the first plan's L-BFGS) is
    # optax.lbfgs with the zoom search's loop also stopped by its count: on an
    # ill-conditioned convex function (curvatures 1 to 1000, a quartic, a coupling) from 8
    # starts, vmapped, every search takes as many steps as optax's and every iterate is
    # optax's to rounding. (To the bit on this project's AVX2 machine; compiled for SSE4.2,
    # the float32 iterates are up to 7e-6 apart: XLA compiles the two programs otherwise.)
    w = jnp.asarray([1.0, 10.0, 100.0, 1e3, 3.0, 30.0], dtype)

    def f(x):
        return jnp.sum(w * x**2) + 0.25 * jnp.sum(x**4) + jnp.sum((x[1:] - x[:-1]) ** 2)

    # float32 with jax_enable_x64 off: on, optax's own search takes float64 trial points
    # (the test below), so it would not be a float32 reference.
    with jax.enable_x64(dtype == jnp.float64):
        x0 = jax.random.uniform(jax.random.key(3), (8, 6), dtype, -2.0, 2.0)
        ours, our_steps = _lbfgs_run(lbfgs(), f, x0, 25)
        theirs, their_steps = _lbfgs_run(optax.lbfgs(), f, x0, 25)
    np.testing.assert_array_equal(np.asarray(our_steps), np.asarray(their_steps))
    tol = 1e-4 if dtype == jnp.float32 else 1e-12
    np.testing.assert_allclose(np.asarray(ours), np.asarray(theirs), rtol=0, atol=tol)
    assert int(jnp.max(our_steps)) >= 3


@pytest.mark.parametrize("search", ["zoom", "backtracking"])
def test_a_float32_lbfgs_stays_in_float32_with_x64_on(search):
    # With jax_enable_x64 on (this suite's setting), optax's own searches leave a float32
    # iterate's precision: the zoom search's trial points are float64 (its initial step
    # size is a float64 scalar), and the backtracking search's gradient of the accepted
    # point is refused (a float64 cotangent for a float32 cost). A float32 first plan
    # by L-BFGS failed so in a float32 window's filter. srl_jax's searches keep it.
    seen = set()
    w = jnp.asarray([1.0, 10.0, 100.0], jnp.float32)

    def f(x):
        seen.add(x.dtype)
        return jnp.sum(w * x**2) + 0.25 * jnp.sum(x**4)

    x0 = jnp.asarray([[1.0, -0.5, 0.2], [-1.5, 0.3, 0.7]], jnp.float32)
    optimizer = lbfgs() if search == "zoom" else lbfgs(backtracking_linesearch(15))
    x, steps = _lbfgs_run(optimizer, f, x0, 10)
    assert seen == {jnp.dtype(jnp.float32)}
    assert x.dtype == jnp.float32
    assert bool(jnp.all(jax.vmap(f)(x[:, -1]) < 1e-2 * jax.vmap(f)(x0)))
    assert int(jnp.max(steps)) >= 1


def test_a_zoom_search_whose_own_loop_goes_on_stops_at_its_count():
    # The float32 defect the bound guards against (docs/planners.md, "By L-BFGS"): optax's
    # loop not failed at its last step. Emulated by a cap of optax's own far beyond the
    # bound, on a quadratic so steep that 5 trial points from a unit step find no point that
    # meets both conditions (optax's loop ends at 19): the search stops at 5, and the value
    # and gradient it hands on are f's at the step it takes.
    def f(x):
        return 0.5 * jnp.sum(jnp.asarray([1e6, 1.0, 1e3]) * x**2)

    def search(f, x, steps, own_cap=10**6):
        value, grad = jax.value_and_grad(f)(x)
        ls = bounded_zoom_linesearch(steps, _own_cap=own_cap)
        return ls.update(-grad, ls.init(x), x, value=value, grad=grad, value_fn=f)

    x = jnp.asarray([1.0, -1.0, 0.5], jnp.float64)
    assert int(search(f, x, 100)[1].info.num_linesearch_steps) == 19
    updates, state = search(f, x, 5)
    assert int(state.info.num_linesearch_steps) == 5
    np.testing.assert_allclose(float(state.value), float(f(x + updates)), rtol=1e-12)
    np.testing.assert_allclose(state.grad, jax.grad(f)(x + updates), rtol=1e-12)

    # Where a trial point had sufficient decrease, a search stopped by the count takes the
    # best such point, as optax's failed search does, not its last trial point: on |x|
    # (smoothed) from 0.3, stopped after 3 steps, optax's own failed search and the bound's
    # take the same step (the 3rd trial point is another).
    def g(x):
        return jnp.sum(jnp.sqrt(x**2 + 1e-10))

    x = jnp.asarray([0.3], jnp.float64)
    bounded, at_bound = search(g, x, 3)
    failed, at_failed = search(g, x, 3, own_cap=3)
    np.testing.assert_array_equal(bounded, failed)
    assert float(at_bound.value) < 0.5 * float(g(x))

"""Does the recommended planner's cost-to-go fall step by step? (float64; issue 18's finding)

    python benchmarks/cost_to_go.py [--states 60]   # output: benchmarks/results/cost_to_go.log

With the receding window reaching the episode's end, each step's chosen cost-to-go (the
mean |M| over the periods left, times their number) should fall by at least the period's
own |M|, since the shifted previous plan is always a candidate. For random start states
(drawn with NumPy seed 11: angles in +-60 deg, rates in +-20 deg/s) and for the states CI
runs found, this prints the largest relative rise of that chain over the episode, and the
steps where it exceeds 1e-7.

Then the cause, at each found state's worst step k -> k + 1, replaying the episode's steps
(``layer_step``, as the rollout): how far the deviation the planner measures at k + 1
(from the limbs' angles, nominal + deviation) is from the one step k's plan predicted
(the safety filter's own), what the shifted plan costs as the planner scores it and from
the predicted deviation directly, and what step k predicted.
"""

from __future__ import annotations

import argparse

import jax

jax.config.update("jax_enable_x64", True)  # an edge: this script only

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.app.experiments import scenario_of  # noqa: E402

FOUND = (
    (-33.0, -52.0, 21.0, -4.0, 7.5, 3.0),
    (-29.864301673556916, 0.0, -9.669347323052605, 0.0, -17.45671823802322, 4.53863551460509),
)
"""Start states (theta0 deg, omega0 deg/s) of limbs #1, #3, #4 that CI runs found."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=60)
    args = parser.parse_args()
    config = srl_jax.load_config("configs/recommended.yaml")
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    run = jax.jit(lambda sc: srl_jax.rollout(static, system, params, sc, jax.random.key(0)))
    left = static.n_steps - np.arange(static.n_steps)

    def scenario(state):
        return scenario_of(
            config, theta0=np.radians(state[:3]), omega0=np.radians(state[3:]), dtype=jnp.float64
        )

    def rises(state):
        result = run(scenario(state))
        to_go = np.asarray(result.cost) * left
        norm = np.asarray(result.moment_norm)
        return (to_go[1:] - (to_go[:-1] - norm[:-1])) / to_go[:-1]

    rng = np.random.default_rng(11)
    worst = []
    for _ in range(args.states):
        state = np.concatenate([rng.uniform(-60, 60, 3), rng.uniform(-20, 20, 3)])
        worst.append(rises(state).max())
    worst = np.asarray(worst)
    print(
        f"{args.states} random states: largest relative rise {worst.max():.2e}; states above "
        f"1e-7: {int((worst > 1e-7).sum())}, above 1e-6: {int((worst > 1e-6).sum())}"
    )
    for state in FOUND:
        found = rises(state)
        steps = np.flatnonzero(found > 1e-7)
        print(
            f"found state {state}: largest relative rise {found.max():.2e} at steps "
            f"{steps.tolist()} (step k -> k + 1)"
        )
        cause(static, system, params, scenario(state))


def cause(static, system, params, scenario) -> None:
    """Step by step: the shifted plan from the measured and from the predicted state."""
    from srl_jax.control.layer import init_layer, layer_step
    from srl_jax.control.rollout import paper_nominal, start_deviation, uncompensated_peak
    from srl_jax.physics.backend import system_moment
    from srl_jax.physics.feasibility import filter_plan
    from srl_jax.planners.plans import interpolation_tables, n_knots, shift
    from srl_jax.task.task import make_task
    from srl_jax.task.window import window_task

    comp, periods, dt = jnp.asarray(static.compensating), static.horizon, params.dt
    rows = jnp.arange(periods + 1, dtype=jnp.float64)
    spacing = static.knot_periods
    b_table = jnp.asarray(
        interpolation_tables(periods, spacing, n_knots(periods, spacing), static.interpolation)[0]
    )

    def at(step):
        return paper_nominal(static, params, scenario, (step + rows) * dt)

    peak = uncompensated_peak(static, system, params, scenario) if static.peak_guard else None

    @jax.jit
    def advance(step, dev, rate, layer):  # the rollout's step
        nominal = at(step)
        alpha, layer, info = layer_step(
            static,
            system,
            params,
            layer,
            nominal.theta[0, comp] + dev,
            nominal.omega[0, comp] + rate,
            nominal,
            scenario.compensate,
            static.n_steps - step,
            peak=peak,
        )
        extra = alpha - nominal.alpha[0, comp]
        return ((dev + rate * dt + 0.5 * extra * dt**2, rate + extra * dt), layer, info), alpha

    @jax.jit
    def plan_from(step, dev, rate, layer, knots, phase):
        """The plan's cost as the planner scores it from the limbs' angles (nominal +
        deviation), the same cost from the deviation itself (no round trip: the filter's
        plan, then |M| by ``system_moment``), the next state the planner's filter predicts,
        and the deviation the planner measures."""
        nominal = at(step)
        theta, omega = nominal.theta[0, comp] + dev, nominal.omega[0, comp] + rate
        task = window_task(
            make_task(static, system, params, nominal),
            theta,
            omega,
            static.n_steps - step,
            layer.previous,
            peak=peak,
        )
        raw = b_table[phase] @ knots
        a_max, alpha_nom = params.alpha_max, nominal.alpha[:periods, comp]
        box = (-a_max - alpha_nom, a_max - alpha_nom)
        r, dev_j, rate_j, _ = filter_plan(dev, rate, raw, dt, *box, a_max, params.delta_max)
        q, v, a = (
            x[:periods].at[:, comp].add(y)
            for x, y in zip(nominal[:3], (dev_j, rate_j, r), strict=True)
        )
        norm = jnp.linalg.norm(jax.vmap(lambda *x: system_moment(system, *x))(q, v, a), axis=-1)
        weight = jnp.arange(periods) < static.n_steps - step
        direct = jnp.sum(jnp.where(weight, norm, 0.0)) / jnp.sum(weight)
        measured = (theta - nominal.theta[0, comp], omega - nominal.omega[0, comp])
        _, dev_j, rate_j, _ = filter_plan(*measured, raw, dt, *box, a_max, params.delta_max)
        return task.evaluate(raw).cost, direct, (dev_j[1], rate_j[1]), measured

    def norm_of(step, dev, rate, alpha):  # |M| of the period, as the rollout reports it
        nominal = at(step)
        q = nominal.theta[0].at[comp].add(dev)
        v = nominal.omega[0].at[comp].add(rate)
        return float(
            jnp.linalg.norm(system_moment(system, q, v, nominal.alpha[0].at[comp].set(alpha)))
        )

    state = start_deviation(static, scenario)
    layer = init_layer(
        jax.random.key(0), len(static.compensating), jnp.float64, config=static, params=params
    )
    worst = (-np.inf,)
    for step in range(static.n_steps - 1):
        k = jnp.float64(step)
        (new_state, new_layer, info), alpha = advance(k, *state, layer)
        left = static.n_steps - step
        expected = (float(info.cost) * left - norm_of(k, *state, alpha)) / (left - 1)
        predicted = plan_from(k, *state, layer, new_layer.plan.knots, new_layer.plan.phase)[2]
        knots, phase = shift(new_layer.plan.knots, new_layer.plan.phase, spacing)
        from_measured, _, _, measured = plan_from(k + 1, *new_state, new_layer, knots, phase)
        from_predicted = plan_from(k + 1, *predicted, new_layer, knots, phase)[1]
        rise = (float(from_measured) - expected) / expected
        if rise > worst[0]:
            gap = max(float(jnp.abs(m - p).max()) for m, p in zip(measured, predicted, strict=True))
            worst = (rise, step, gap, float(from_measured), float(from_predicted), expected)
        state, layer = new_state, new_layer
    rise, step, gap, from_measured, from_predicted, expected = worst
    print(
        f"  replayed step by step, worst step {step} -> {step + 1} (the shifted plan "
        f"{rise:.1e} above step {step}'s prediction): measured state - predicted: {gap:.1e} "
        f"(rad, rad/s); the shifted plan costs {from_measured:.12f} as the planner scores it "
        f"from the measured state, {from_predicted:.12f} from the predicted deviation (no "
        f"round trip through the angles); step {step}'s plan: {expected:.12f}"
    )


if __name__ == "__main__":
    main()

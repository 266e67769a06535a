"""Does the recommended planner's cost-to-go fall step by step? (float64; issue 18's finding)

    python benchmarks/cost_to_go.py [--states 60]   # output: benchmarks/results/cost_to_go.log

With the receding window reaching the episode's end, each step's chosen cost-to-go (the
mean |M| over the periods left, times their number) should fall by at least the period's
own |M|, since the shifted previous plan is always a candidate. For random start states
(drawn with NumPy seed 11: angles in +-60 deg, rates in +-20 deg/s) and for the state a CI
run found, this prints the largest relative rise of that chain over the episode, and the
steps where it exceeds 1e-7.
"""

from __future__ import annotations

import argparse

import jax

jax.config.update("jax_enable_x64", True)  # an edge: this script only

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.experiments import scenario_of  # noqa: E402

FOUND = (-33.0, -52.0, 21.0, -4.0, 7.5, 3.0)
"""The start state (theta0 deg, omega0 deg/s) of limbs #1, #3, #4 that a CI run found."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=60)
    args = parser.parse_args()
    config = srl_jax.load_config("configs/recommended.yaml")
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    run = jax.jit(lambda sc: srl_jax.rollout(static, system, params, sc, jax.random.key(0)))
    left = static.n_steps - np.arange(static.n_steps)

    def rises(state):
        scenario = scenario_of(
            config, theta0=np.radians(state[:3]), omega0=np.radians(state[3:]), dtype=jnp.float64
        )
        result = run(scenario)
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
    found = rises(FOUND)
    steps = np.flatnonzero(found > 1e-7)
    print(
        f"found state {FOUND}: largest relative rise {found.max():.2e} at steps "
        f"{steps.tolist()} (step k -> k + 1)"
    )


if __name__ == "__main__":
    main()

"""What the first plan costs one episode before its first step, on one CPU core (issue 27).

    python benchmarks/first_plan_latency.py [--states 6] [--repeats 2] \
        > benchmarks/results/first_plan_latency.log

benchmarks/first_plan.py times its first plans as one vmapped call over 52 episodes on two
cores, where each batch waits for its slowest episode. A controller solves one episode's
first plan at a time. Here configs/recommended.yaml (float32) runs single episodes, one
jitted call each, pinned to one core, from the first ``--states`` random start states of
benchmarks/planners.py's seed 0 and the paper's case 2-1: without a first plan, with 150
Adam steps (``plan.first_steps: 150``), with 60 L-BFGS iterations (``first_solver:
lbfgs``), and with the Adam steps then 60 L-BFGS iterations from their 3 best ends
(``first_polish: 60``), and with 30 and 60 L-BFGS iterations whose line search
backtracks (``first_linesearch: backtracking``). Each start's episode is timed
``--repeats`` times after compiling, the variants in turn within a repeat (so that a spell
of contention falls on all alike), and its fastest time kept. Printed per variant over the
starts: the median and the worst episode, and the median of what the first plan adds to
the same start's episode without it.
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__":  # pinned before JAX starts (it sizes its thread pool)
    os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:1])

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from planners import random_states, scenarios  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.control.rollout import rollout  # noqa: E402

CONFIG = ROOT / "configs" / "recommended.yaml"
VARIANTS = {
    "no first plan": {},
    "150 Adam steps": {"planner.plan.first_steps": 150},
    "60 L-BFGS iterations": {
        "planner.plan.first_steps": 60,
        "planner.plan.first_solver": "lbfgs",
    },
    "150 Adam, then 60 L-BFGS from the best 3": {
        "planner.plan.first_steps": 150,
        "planner.plan.first_polish": 60,
    },
    "30 L-BFGS iterations, backtracking": {
        "planner.plan.first_steps": 30,
        "planner.plan.first_solver": "lbfgs",
        "planner.plan.first_linesearch": "backtracking",
    },
    "60 L-BFGS iterations, backtracking": {
        "planner.plan.first_steps": 60,
        "planner.plan.first_solver": "lbfgs",
        "planner.plan.first_linesearch": "backtracking",
    },
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=6, help="random start states (seed 0)")
    parser.add_argument("--repeats", type=int, default=2, help="timed runs of each episode")
    args = parser.parse_args()
    base = srl_jax.load_config(CONFIG)
    theta, omega = random_states(args.states, 0)
    batch = scenarios(base, theta, omega, jnp.float32)
    starts = [jax.tree.map(lambda x, i=i: x[i], batch) for i in range(args.states)]
    starts.append(jax.tree.map(lambda x: x[-1], batch))  # case 2-1
    key = jax.random.key(0)
    episodes = {}
    for name, updates in VARIANTS.items():
        config = srl_jax.replace(base, updates)
        static, params = srl_jax.build_planner(config)
        system = srl_jax.build_system(config)
        fn = jax.jit(lambda s, st=static, sy=system, p=params: rollout(st, sy, p, s, key))
        episodes[name] = fn.lower(starts[0]).compile()
    seconds = {name: np.full((args.repeats, len(starts)), np.inf) for name in VARIANTS}
    for r in range(args.repeats):
        for i, scenario in enumerate(starts):
            for name, compiled in episodes.items():
                t0 = time.perf_counter()
                jax.block_until_ready(compiled(scenario).moment_norm)
                seconds[name][r, i] = time.perf_counter() - t0
    best = {name: s.min(0) for name, s in seconds.items()}
    base_s = best["no first plan"]
    print(
        f"one episode at a time on one core ({platform.processor() or platform.machine()}, "
        f"jax {jax.__version__}), configs/recommended.yaml, float32; {args.states} random "
        f"states of seed 0 + case 2-1, the fastest of {args.repeats} runs of each"
    )
    print(f"{'first plan':<42} {'median s':>9} {'worst s':>8} {'added s (median)':>17}")
    for name, s in best.items():
        added = np.median(s - base_s)
        print(f"{name:<42} {np.median(s):>9.3f} {s.max():>8.3f} {added:>17.3f}")


if __name__ == "__main__":
    main()

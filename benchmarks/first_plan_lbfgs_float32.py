"""A float32 L-BFGS first plan that did not finish under optax's own zoom loop (issue 27).

    python benchmarks/first_plan_lbfgs_float32.py [--steps 40 42 43] [--timeout 120] \
        [--optax-loop] [--float64] >> benchmarks/results/first_plan_lbfgs_float32.log

configs/recommended.yaml in float32 with ``plan.first_solver: lbfgs`` (optax's L-BFGS with
its zoom line search, the ten starts of the first plan vmapped) from the first state of
benchmarks/planners.py's ``random_states(2, 0)``. One episode per ``--steps`` value
(``plan.first_steps``), each in its own process pinned to one core, compiled, then timed
once; a process that has not finished within ``--timeout`` seconds is killed and reported
so. The line search is srl_jax's (:func:`srl_jax.planners.refine.bounded_zoom_linesearch`,
optax's with its loop also stopped by its count); ``--optax-loop`` puts back
``optax.lbfgs()``'s own, under which the 43rd iteration's search never ends
(docs/planners.md, "By L-BFGS"). ``--float64``: the same episodes in float64.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

EPISODE = """
import os, sys, time
os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:1])
sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r})
import jax
if {float64}:
    jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
from planners import random_states, scenarios
import srl_jax
from srl_jax.control.rollout import rollout
if {optax_loop}:
    import optax
    import srl_jax.planners.receding as receding
    receding._lbfgs = lambda linesearch: optax.lbfgs()
base = srl_jax.load_config({config!r})
theta, omega = random_states(2, 0)
dtype = jnp.float64 if {float64} else jnp.float32
scenario = jax.tree.map(lambda x: x[0], scenarios(base, theta, omega, dtype))
config = srl_jax.replace(
    base, {{"planner.plan.first_steps": {steps}, "planner.plan.first_solver": "lbfgs"}}
)
static, params = srl_jax.build_planner(config)
system = srl_jax.build_system(config)
episode = jax.jit(lambda s: rollout(static, system, params, s, jax.random.key(0)))
compiled = episode.lower(scenario).compile()
start = time.perf_counter()
result = compiled(scenario)
jax.block_until_ready(result.moment_norm)
print(time.perf_counter() - start, float(jnp.mean(result.moment_norm)))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, nargs="+", default=[40, 42, 43])
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per episode")
    parser.add_argument("--float64", action="store_true")
    parser.add_argument("--optax-loop", action="store_true", help="optax.lbfgs()'s own search")
    args = parser.parse_args()
    flags = " ".join(f"{k} {v}" for k, v in (("--steps", " ".join(map(str, args.steps))),
                                             ("--timeout", f"{args.timeout:g}")))  # fmt: skip
    print(f"# python benchmarks/first_plan_lbfgs_float32.py {flags}"
          + (" --float64" if args.float64 else "")
          + (" --optax-loop" if args.optax_loop else ""))  # fmt: skip
    precision = "float64" if args.float64 else "float32"
    search = "optax.lbfgs()'s own zoom loop" if args.optax_loop else "the bounded zoom loop"
    print(
        f"configs/recommended.yaml, {precision}, plan.first_solver lbfgs ({search}), "
        f"random_states(2, 0)[0] of benchmarks/planners.py; one episode a process on one core, "
        f"timed after compiling"
    )
    print(f"{'first_steps':>11} {'episode s':>10} {'mean |M| N m':>13}")
    for steps in args.steps:
        code = EPISODE.format(
            root=str(ROOT), bench=str(ROOT / "benchmarks"), float64=args.float64,
            config=str(ROOT / "configs" / "recommended.yaml"), steps=steps,
            optax_loop=args.optax_loop,
        )  # fmt: skip
        begun = time.perf_counter()
        try:
            out = subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True,
                timeout=args.timeout, env=dict(os.environ, PYTHONWARNINGS="ignore"),
            )  # fmt: skip
        except subprocess.TimeoutExpired:
            waited = time.perf_counter() - begun
            print(f"{steps:>11d} {'-':>10} {'-':>13}  not finished within {waited:.0f} s "
                  "(compile included), killed")  # fmt: skip
            continue
        if out.returncode != 0:
            raise SystemExit(out.stderr[-2000:])
        seconds, mean = (float(x) for x in out.stdout.split()[-2:])
        print(f"{steps:>11d} {seconds:>10.2f} {mean:>13.4f}")


if __name__ == "__main__":
    main()

"""Receding-horizon planners on the MJX backend: the window's model against inverse dynamics.

    python benchmarks/receding_mjx.py [--horizons 0.5 2.5] [--repeats 3] [--out FILE]

On the paper system (case 2-1), the recommended planner (configs/recommended.yaml:
``rh_hybrid``, 8 plans a step, cubic knots every 0.1 s, probes, 3 Adam steps) at each
horizon, run three ways in one process:

* ``analytic``: the closed-form moment (configs/recommended.yaml as it is);
* ``mjx quadratic``: configs/paper_mjx.yaml's MJX model with the window's model
  (``mjx_scoring: quadratic``, the default: fitted once per episode, the search and the
  gradient steps on it, the plans that may be applied scored by inverse dynamics);
* ``mjx exact``: every plan and gradient step by inverse dynamics.

For each: the episode's wall time (median of --repeats after a warm-up call that
compiles), and its mean |M| against the episode with the layer off. Printed as a table; the
numbers go to --out as JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import jax
import numpy as np

import srl_jax

ROOT = Path(__file__).resolve().parents[1]


def _configs(horizon: float):
    recommended = srl_jax.load_config(ROOT / "configs" / "recommended.yaml")
    analytic = srl_jax.replace(recommended, {"planner.plan.horizon_s": horizon})
    mjx = srl_jax.load_config(ROOT / "configs" / "paper_mjx.yaml")
    # The recommended planner on the MJX model: its planner block, the model's system.
    planner = analytic.planner.model_dump()
    quadratic = srl_jax.replace(mjx, {"planner": planner})
    exact = srl_jax.replace(quadratic, {"planner.mjx_scoring": "exact"})
    return {"analytic": analytic, "mjx quadratic": quadratic, "mjx exact": exact}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", type=float, nargs="+", default=[0.5, 2.5])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--out", default=str(ROOT / "benchmarks" / "results" / "receding_mjx_cpu.json")
    )
    args = parser.parse_args()
    rows = []
    for horizon in args.horizons:
        for name, config in _configs(horizon).items():

            def run(config=config):
                result = srl_jax.simulate(config, "2-1")
                jax.block_until_ready(result.moment_norm)
                return result

            start = time.perf_counter()
            result = run()
            first = time.perf_counter() - start
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                run()
                times.append(time.perf_counter() - start)
            rows.append(
                dict(
                    horizon_s=horizon,
                    backend=name,
                    first_call_s=first,
                    episode_s=float(np.median(times)),
                    mean_moment=float(result.moment_norm.mean()),
                    mean_moment_off=float(result.moment_norm_off.mean()),
                )
            )
            print(f"horizon {horizon} s, {name}: {rows[-1]['episode_s']:.3f} s", flush=True)
    print()
    print(
        "| horizon | backend | episode (s) | x analytic | first call, with compile (s) "
        "| mean M (N m) | off (N m) |"
    )
    print("| ---: | --- | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        base = next(
            x["episode_s"]
            for x in rows
            if x["horizon_s"] == r["horizon_s"] and x["backend"] == "analytic"
        )
        print(
            f"| {r['horizon_s']:g} s | {r['backend']} | {r['episode_s']:.3f} | "
            f"{r['episode_s'] / base:.1f} | {r['first_call_s']:.1f} | "
            f"{r['mean_moment']:.4f} | {r['mean_moment_off']:.4f} |"
        )
    meta = dict(
        repeats=args.repeats,
        jax=jax.__version__,
        device=str(jax.devices()[0]),
        host=platform.node(),
    )
    Path(args.out).write_text(json.dumps(dict(meta=meta, rows=rows), indent=2) + "\n")


if __name__ == "__main__":
    main()

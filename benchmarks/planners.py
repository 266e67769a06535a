"""Planner comparison (issue 3): random search, + refinement, MPPI and CEM at horizons 1, 5
and 20, against the offline optimum, on cases 1-1 and 2-1 of configs/paper.yaml.

    python benchmarks/planners.py [--repeats 200] [--out benchmarks/results/planners.json]

For each planner and horizon: mean and max |M| of one episode (seed 0, float32) and the
median wall time of one jit-compiled control step (3,000 candidate evaluations; refinement
adds its gradient steps), measured over ``--repeats`` calls after warm-up, blocking on the
outputs. The last lines printed are the table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import srl_jax
from srl_jax.experiments import scenario_of
from srl_jax.rollout import paper_nominal

ROOT = Path(__file__).resolve().parents[1]
PLANNERS = {
    "random (paper)": dict(sampler="uniform"),
    "random + refine (adam)": dict(sampler="uniform", refine_steps=10, refine_optimizer="adam"),
    "random + refine (sgd)": dict(sampler="uniform", refine_steps=10, refine_optimizer="sgd"),
    "random + refine (rmsprop)": dict(
        sampler="uniform", refine_steps=10, refine_optimizer="rmsprop"
    ),
    "mppi": dict(sampler="mppi"),
    "cem": dict(sampler="cem"),
}
OPTIMIZER_ROWS_AT_H1_ONLY = ("random + refine (sgd)", "random + refine (rmsprop)")


def step_time(static, system, params, scenario, state_from, repeats: int) -> float:
    """Median seconds of one jitted control step, from the state at step 100."""
    comp = jnp.asarray(static.compensating)
    k = 100
    t_k = k * params.dt
    j = jnp.arange(static.horizon + 1, dtype=params.dt.dtype)
    nominal = paper_nominal(static, params, scenario, t_k + j * params.dt)
    theta = state_from.theta[k, comp]
    omega = state_from.omega[k, comp]
    state = srl_jax.LayerState(key=jax.random.key(1), previous=state_from.alpha[k - 1, comp])
    step = jax.jit(lambda s, th, om: srl_jax.layer_step(static, system, params, s, th, om, nominal))
    jax.block_until_ready(step(state, theta, omega))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        alpha, state, _ = step(state, theta, omega)
        jax.block_until_ready(alpha)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "planners.json"))
    args = parser.parse_args()

    config = srl_jax.load_config(ROOT / "configs" / "paper.yaml")
    base, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    rows = []
    for case in ("1-1", "2-1"):
        scenario = scenario_of(config, case)
        best = srl_jax.optimum(config, case)  # float64, two starts
        norm = np.asarray(best.moment_norm)
        rows.append(
            dict(
                case=case,
                planner="offline optimum",
                horizon="all",
                mean=float(norm.mean()),
                max=float(norm.max()),
                step_ms=None,
            )
        )
        for name, overrides in PLANNERS.items():
            for horizon in (1, 5, 20):
                if name in OPTIMIZER_ROWS_AT_H1_ONLY and horizon != 1:
                    continue
                static = dataclasses.replace(base, horizon=horizon, **overrides)
                result = srl_jax.episode(static, system, params, scenario, jax.random.key(0))
                norm = np.asarray(result.moment_norm)
                dev = np.abs(np.asarray(result.theta - result.theta_nominal))
                rows.append(
                    dict(
                        case=case,
                        planner=name,
                        horizon=horizon,
                        mean=float(norm.mean()),
                        max=float(norm.max()),
                        max_dev_deg=float(np.degrees(dev.max())),
                        step_ms=1e3
                        * step_time(static, system, params, scenario, result, args.repeats),
                    )
                )
                print(f"{case} {name} H={horizon}: mean {norm.mean():.3f}", flush=True)

    for row in rows:
        ref = next(r for r in rows if r["case"] == row["case"] and r["horizon"] == "all")
        paper = next(
            r
            for r in rows
            if r["case"] == row["case"] and r["horizon"] == 1 and r["planner"] == "random (paper)"
        )
        row["gap_percent"] = 100.0 * (row["mean"] / ref["mean"] - 1.0)
        row["time_vs_paper"] = None if row["step_ms"] is None else row["step_ms"] / paper["step_ms"]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(
        device=str(jax.devices()[0]),
        cpu=platform.processor() or platform.machine(),
        jax=jax.__version__,
        repeats=args.repeats,
    )
    out.write_text(json.dumps(dict(meta=meta, rows=rows), indent=2) + "\n")

    print(f"\nplanners on {meta['device']} ({meta['cpu']}), jax {meta['jax']}, float32, seed 0")
    print(
        f"{'case':<5} {'planner':<27} {'H':>4} {'mean|M|':>9} {'max|M|':>9} "
        f"{'gap %':>7} {'ms/step':>9} {'x paper':>8}"
    )
    for r in rows:
        ms = "" if r["step_ms"] is None else f"{r['step_ms']:.3f}"
        ratio = "" if r["time_vs_paper"] is None else f"{r['time_vs_paper']:.2f}"
        print(
            f"{r['case']:<5} {r['planner']:<27} {r['horizon']!s:>4} {r['mean']:>9.3f} "
            f"{r['max']:>9.3f} {r['gap_percent']:>7.2f} {ms:>9} {ratio:>8}"
        )


if __name__ == "__main__":
    main()

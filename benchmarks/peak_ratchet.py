"""The peak ratchet (``plan.peak_ratchet``) on random states: its cost and its precision.

    python benchmarks/peak_ratchet.py [--random 40] [--seed 0]
        # output: benchmarks/results/peak_ratchet.{json,log}

configs/recommended.yaml (the peak guard on) with and without ``planner.plan.peak_ratchet``,
on --random starts drawn as benchmarks/planners.py and peak_guard.py draw them (angles of
limbs #1, #3, #4 in [-60, 60], [-90, 30], [-60, 60] deg, rates in +-20 deg/s). For each start
and each planner: max and mean |M| in float64; the same figures when the start moves by
1e-7 rad (float64); and in float32. Printed: the mean |M|'s cost of the ratchet, and for
each planner how far the max and the mean move (median, 90th percentile, worst; relative)
under the 1e-7 rad change and in float32, and the starts within 1e-3.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # an edge: this script only

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.app.experiments import scenario_of  # noqa: E402
from srl_jax.control.rollout import uncompensated  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from peak_guard import _starts  # noqa: E402

PLANNERS = ("guard", "ratchet")
MOVE = 1e-7  # rad
TARGET = 1e-3


def _episode(config, dtype, theta0, omega0, start_shift=0.0):
    static, params, system = srl_jax.build(config, dtype=dtype)
    scenario = scenario_of(
        config,
        theta0=theta0,
        omega0=omega0,
        theta_start=theta0 + start_shift,
        omega_start=omega0,
        compensate=True,
        dtype=dtype,
    )
    with jax.enable_x64(dtype == jnp.float64):
        result = srl_jax.episode(static, system, params, scenario, jax.random.key(0))
    norm = np.asarray(result.moment_norm, float)
    return float(norm.max()), float(norm.mean())


def _spread(values) -> str:
    v = np.asarray(values)
    return (
        f"{np.median(v):8.1e} {np.percentile(v, 90):8.1e} {v.max():8.1e}"
        f" {int(np.sum(v <= TARGET)):3d}/{v.size}"
    )


def print_table(rows: list[dict]) -> None:
    cost = np.asarray([r["ratchet"]["mean"] / r["guard"]["mean"] - 1 for r in rows])
    maxes = np.asarray([r["ratchet"]["max"] / r["guard"]["max"] - 1 for r in rows])
    above = sum(r[p]["max"] > r["max_off"] * (1 + 1e-9) for r in rows for p in PLANNERS)
    print(f"{len(rows)} random starts, configs/recommended.yaml (peak guard on), float64")
    print(
        f"the ratchet's mean |M| against the guard alone: median {100 * np.median(cost):+.2f} %,"
        f" 90th percentile {100 * np.percentile(cost, 90):+.2f} %, worst {100 * cost.max():+.2f} %"
    )
    print(
        f"its max |M|: median {100 * np.median(maxes):+.2f} %, best {100 * maxes.min():+.2f} %,"
        f" worst {100 * maxes.max():+.2f} %; episodes above the uncompensated max: {above}"
    )
    print(f"{'planner':<8} {'figure':<22} {'median':>8} {'p90':>8} {'worst':>8} {'<=1e-3':>7}")
    for p in PLANNERS:
        for fig in ("max", "mean"):
            moved = [abs(r[p][f"{fig}_moved"] / r[p][fig] - 1) for r in rows]
            f32 = [abs(r[p][f"{fig}_f32"] / r[p][fig] - 1) for r in rows]
            print(f"{p:<8} {fig + ', start moved 1e-7':<22} {_spread(moved)}")
            print(f"{p:<8} {fig + ', float32':<22} {_spread(f32)}")
    print("relative differences against the same planner's float64 run from the unmoved start")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--print", action="store_true", help="print --out's table only")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "peak_ratchet.json"))
    args = parser.parse_args()
    out = Path(args.out)
    if args.print:
        print_table(json.loads(out.read_text())["rows"])
        return
    recommended = srl_jax.load_config(ROOT / "configs" / "recommended.yaml")
    assert recommended.planner.plan.peak_guard
    configs = dict(
        guard=recommended,
        ratchet=srl_jax.replace(recommended, {"planner.plan.peak_ratchet": True}),
    )
    rows = []
    for i, (theta, omega) in enumerate(_starts(args.random, args.seed)):
        theta0, omega0 = np.radians(theta), np.radians(omega)
        static, params, system = srl_jax.build(recommended, dtype=jnp.float64)
        scenario = scenario_of(recommended, theta0=theta0, omega0=omega0, dtype=jnp.float64)
        off = np.asarray(uncompensated(static, system, params, scenario).moment_norm)
        row = dict(theta0_deg=theta.tolist(), omega0_deg_s=omega.tolist(), max_off=float(off.max()))
        for name, config in configs.items():
            mx, mean = _episode(config, jnp.float64, theta0, omega0)
            mx_moved, mean_moved = _episode(config, jnp.float64, theta0, omega0, MOVE)
            mx_32, mean_32 = _episode(config, jnp.float32, theta0, omega0)
            row[name] = dict(
                max=mx, mean=mean, max_moved=mx_moved, mean_moved=mean_moved,
                max_f32=mx_32, mean_f32=mean_32,
            )  # fmt: skip
        rows.append(row)
        print(f"  start {i + 1}/{args.random}", flush=True)
    meta = dict(seed=args.seed, jax=jax.__version__, host=platform.node(), move_rad=MOVE)
    out.write_text(json.dumps(dict(rows=rows, meta=meta), indent=2) + "\n")
    print_table(rows)


if __name__ == "__main__":
    main()

"""Loads in the limbs' hands (issue 29): the recommended planner on random payloads and forces.

    python benchmarks/loads.py [--episodes 200] [--optimum 200] [--seed 0] [--out FILE]
        # output: benchmarks/results/loads.{json,log}
    python benchmarks/loads.py --latency [--latency-episodes 3]
        # the control step on one core: recommended, handover, drilling (appended to the log)

Every episode is configs/recommended.yaml's system and planner (float64) from a random start
(angles of limbs #1, #3, #4 in [-60, 60], [-90, 30], [-60, 60] deg, rates in +-20 deg/s, as
benchmarks/planners.py draws them), with two loads:

* limb 2 (the disturbing swing) picks up a payload at its tip: mass U[0.5, 5] kg at a time
  U[0.1, 2.2] s, held to the end;
* limb 1 (a compensating limb) is pushed at its tip by a force from the surroundings:
  magnitude U[10, 60] N in a random direction of the sagittal plane (H's x-z), from
  U[0.1, 1.5] s for U[0.5, 1.0] s, with a 0.1 s smooth rise and fall.

Each episode runs with the loads known in advance (part of the robot's task: the planner sees
them over its horizon, the peak guard's bound includes them), with the same loads unknown
(the planner sees each only when it happens), and without compensation (the twin has them
too); the offline optimum of mean |M| (``srl_jax.optimum``, which knows everything) runs on
the first --optimum episodes. Printed as a table; the rows to --out (JSON).
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__" and "--latency" in sys.argv:  # pinned before JAX starts
    os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:1])

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
RESULTS = ROOT / "benchmarks" / "results"


def draws(n: int, seed: int) -> list[dict]:
    """n episodes' starts and loads (SI units but the start's degrees)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        theta = rng.uniform([-60.0, -90.0, -60.0], [60.0, 30.0, 60.0])
        omega = rng.uniform(-20.0, 20.0, 3)
        mass, pick = rng.uniform(0.5, 5.0), rng.uniform(0.1, 2.2)
        size, angle = rng.uniform(10.0, 60.0), rng.uniform(0.0, 2 * np.pi)
        start = rng.uniform(0.1, 1.5)
        end = start + rng.uniform(0.5, 1.0)
        force = [size * np.cos(angle), 0.0, size * np.sin(angle)]
        out.append(dict(theta0_deg=theta.tolist(), omega0_deg_s=omega.tolist(), mass_kg=mass,
                        pick_s=pick, force_n=force, start_s=start, end_s=end))  # fmt: skip
    return out


def loads_of(draw: dict, known: bool) -> dict:
    """The config updates of one draw's payload and contact."""
    return {
        "payloads": [
            {"limb": "2", "mass_kg": draw["mass_kg"], "pick_s": draw["pick_s"], "known": known}
        ],
        "contacts": [
            {"limb": "1", "force_n": draw["force_n"], "start_s": draw["start_s"],
             "end_s": draw["end_s"], "ramp_s": 0.1, "known": known}
        ],
    }  # fmt: skip


def episodes(base, rows: list[dict], known: bool) -> list[dict]:
    """Max and mean |M| of each draw, the layer on and its uncompensated twin.

    One compiled episode for all draws: the draws change only numbers (the start, the loads'
    schedule), which are traced.
    """
    import srl_jax
    from srl_jax.app.experiments import scenario_of

    config = srl_jax.replace(base, loads_of(rows[0], known))
    static, params, system = srl_jax.build(config, dtype=jnp.float64)
    out = []
    for i, row in enumerate(rows):
        loads = srl_jax.build_loads(srl_jax.replace(base, loads_of(row, known)), dtype=jnp.float64)
        p = params._replace(loads=loads)
        scenario = scenario_of(
            config,
            theta0=np.radians(row["theta0_deg"]),
            omega0=np.radians(row["omega0_deg_s"]),
            dtype=jnp.float64,
        )
        result = srl_jax.episode(static, system, p, scenario, jax.random.key(i))
        on, off = np.asarray(result.moment_norm), np.asarray(result.moment_norm_off)
        out.append(dict(max=float(on.max()), mean=float(on.mean()),
                        max_off=float(off.max()), mean_off=float(off.mean())))  # fmt: skip
    return out


def optimum_of(base, row: dict) -> dict:
    """The offline optimum (mean |M|) of one draw, its loads known."""
    import srl_jax

    config = srl_jax.replace(base, loads_of(row, True))
    result = srl_jax.optimum(
        config, theta0=np.radians(row["theta0_deg"]), omega0=np.radians(row["omega0_deg_s"])
    )
    norm = np.asarray(result.moment_norm)
    return dict(max=float(norm.max()), mean=float(norm.mean()))


def summary(runs: list[dict], optima: list[dict] | None) -> dict:
    """Episodes above uncompensated, and the reductions against the optimum's."""
    mean = np.asarray([r["mean"] for r in runs])
    peak = np.asarray([r["max"] for r in runs])
    mean_off = np.asarray([r["mean_off"] for r in runs])
    peak_off = np.asarray([r["max_off"] for r in runs])
    out = dict(
        episodes=len(runs),
        above_max=int(np.sum(peak > peak_off * (1 + 1e-9))),
        above_mean=int(np.sum(mean > mean_off * (1 + 1e-9))),
        worst_max_ratio=float(np.max(peak / peak_off)),
        worst_mean_ratio=float(np.max(mean / mean_off)),
        median_mean_reduction=float(np.median(1 - mean / mean_off)),
        median_max_reduction=float(np.median(1 - peak / peak_off)),
    )
    if optima:
        n = len(optima)
        best = np.asarray([o["mean"] for o in optima])
        ratio = mean[:n] / best
        out.update(
            optimum_episodes=n,
            median_mean_reduction_on_those=float(np.median(1 - mean[:n] / mean_off[:n])),
            optimum_median_mean_reduction=float(np.median(1 - best / mean_off[:n])),
            optimum_above_recommended=int(np.sum(best > mean[:n] * (1 + 1e-9))),
            median_ratio=float(np.median(ratio)),
            p95_ratio=float(np.percentile(ratio, 95)),
            worst_ratio=float(np.max(ratio)),
        )
    return out


def table(results: dict) -> str:
    lines = [
        f"{results['meta']['episodes']} random episodes (seed {results['meta']['seed']}): a "
        "payload picked up by limb 2, a force on limb 1",
        f"{'loads':>9} {'above uncomp. (max, mean)':>26} {'worst max/uncomp.':>18} "
        f"{'median reduction (mean, max)':>29}",
    ]
    for name in ("known", "unknown"):
        s = results[name]
        lines.append(
            f"{name:>9} {s['above_max']:>14d} {s['above_mean']:>11d} "
            f"{s['worst_max_ratio']:>18.4f} {100 * s['median_mean_reduction']:>20.1f} % "
            f"{100 * s['median_max_reduction']:>6.1f} %"
        )
    s = results["known"]
    if "optimum_episodes" in s:
        lines.append(
            f"against the offline optimum of mean |M| on the first {s['optimum_episodes']} "
            f"(loads known): median reduction of mean |M| "
            f"{100 * s['median_mean_reduction_on_those']:.1f} % (recommended, known) vs "
            f"{100 * s['optimum_median_mean_reduction']:.1f} % (optimum)"
        )
        for name in ("known", "unknown"):
            t = results[name]
            lines.append(
                f"  recommended ({name}) / optimum, mean |M|: median {t['median_ratio']:.4f}, "
                f"95th percentile {t['p95_ratio']:.4f}, worst {t['worst_ratio']:.4f}"
            )
    return "\n".join(lines)


def latency(episodes_per_config: int) -> str:
    """The step's median and 99th percentile (ms) on one core, with and without loads."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import planners

    rows = []
    for name in ("recommended", "handover", "drilling", "recommended"):
        r = planners.latency(planners.RECOMMENDED, episodes_per_config, config_name=f"{name}.yaml")
        rows.append(f"{name + '.yaml':<18} {r['median_ms']:>9.3f} {r['p99_ms']:>8.3f}")
    head = (
        f"# python benchmarks/loads.py --latency --latency-episodes {episodes_per_config}\n"
        f"the recommended planner's control step, one core, jax {jax.__version__} on "
        f"{platform.node()}, {episodes_per_config} episodes each\n"
        f"{'config':<18} {'median ms':>9} {'p99 ms':>8}"
    )
    return head + "\n" + "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--optimum", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(RESULTS / "loads.json"))
    parser.add_argument("--latency", action="store_true")
    parser.add_argument("--latency-episodes", type=int, default=3)
    args = parser.parse_args()
    if args.latency:
        print(latency(args.latency_episodes))
        return
    jax.config.update("jax_enable_x64", True)
    import srl_jax

    base = srl_jax.load_config(CONFIGS / "recommended.yaml")
    rows = draws(args.episodes, args.seed)
    results = {"meta": dict(episodes=args.episodes, seed=args.seed, jax=jax.__version__,
                            machine=platform.node())}  # fmt: skip
    runs = {}
    for known in (True, False):
        start = time.perf_counter()
        runs[known] = episodes(base, rows, known)
        results["meta"][f"seconds_{'known' if known else 'unknown'}"] = time.perf_counter() - start
    start = time.perf_counter()
    optima = [optimum_of(base, row) for row in rows[: args.optimum]]
    results["meta"]["seconds_optimum"] = time.perf_counter() - start
    results["known"] = summary(runs[True], optima)
    results["unknown"] = summary(runs[False], optima)
    results["rows"] = [
        dict(draw=d, known=k, unknown=u, optimum=optima[i] if i < len(optima) else None)
        for i, (d, k, u) in enumerate(zip(rows, runs[True], runs[False], strict=True))
    ]
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    print(f"# python benchmarks/loads.py --episodes {args.episodes} --optimum {args.optimum} "
          f"--seed {args.seed}")  # fmt: skip
    print(table(results))


if __name__ == "__main__":
    main()

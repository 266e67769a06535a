"""The peak guard (``plan.peak_guard``) against the recommended planner without it (issue 27).

    python benchmarks/peak_guard.py [--random 40] [--seed 0] [--out FILE]

configs/recommended.yaml in float64, with and without ``planner.plan.peak_guard``, on the
two starts of ``tests/test_receding.py`` where the planner's max |M| ends above the
uncompensated episode's, and on --random starts drawn as benchmarks/planners.py draws them
(angles of limbs #1, #3, #4 in [-60, 60], [-90, 30], [-60, 60] deg, rates in +-20 deg/s).
For each: max and mean |M| with the guard, without it and uncompensated; printed as a table,
the rows to --out (JSON; ``docs/planners.md`` renders its figures from
``benchmarks/results/peak_guard.json``).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import srl_jax  # noqa: E402
from srl_jax.app.experiments import scenario_of  # noqa: E402
from srl_jax.control.rollout import uncompensated  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from test_receding import PEAK_STARTS  # noqa: E402


def _starts(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        theta = rng.uniform([-60.0, -90.0, -60.0], [60.0, 30.0, 60.0])
        yield theta, rng.uniform(-20.0, 20.0, 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "peak_guard.json"))
    args = parser.parse_args()
    recommended = srl_jax.load_config(ROOT / "configs" / "recommended.yaml")
    config = srl_jax.replace(recommended, {"planner.plan.peak_guard": False})
    guarded = srl_jax.replace(recommended, {"planner.plan.peak_guard": True})
    built = [srl_jax.build(c, dtype=jnp.float64) for c in (config, guarded)]
    starts = [("binding", np.asarray(t), np.asarray(w)) for t, w in PEAK_STARTS]
    starts += [("random", t, w) for t, w in _starts(args.random, args.seed)]
    rows = []
    for kind, theta, omega in starts:
        scenario = scenario_of(
            config, theta0=np.radians(theta), omega0=np.radians(omega), dtype=jnp.float64
        )
        static, params, system = built[0]
        off = np.asarray(uncompensated(static, system, params, scenario).moment_norm)
        row = dict(kind=kind, theta0_deg=theta.tolist(), omega0_deg_s=omega.tolist())
        row.update(max_off=float(off.max()), mean_off=float(off.mean()))
        for name, (static, params, system) in zip(("free", "guard"), built, strict=True):
            result = srl_jax.episode(static, system, params, scenario, jax.random.key(0))
            norm = np.asarray(result.moment_norm)
            row.update({f"max_{name}": float(norm.max()), f"mean_{name}": float(norm.mean())})
            row[f"fallback_{name}"] = int(np.sum(np.asarray(result.fallback)))
        rows.append(row)
        print(
            f"{kind:8s} max off {row['max_off']:8.3f} free {row['max_free']:8.3f} guard "
            f"{row['max_guard']:8.3f}   mean off {row['mean_off']:8.3f} free "
            f"{row['mean_free']:8.3f} guard {row['mean_guard']:8.3f}"
        )
        sys.stdout.flush()
    random = [r for r in rows if r["kind"] == "random"]

    def above(rs, name):
        return sum(r[f"max_{name}"] > r["max_off"] * (1 + 1e-9) for r in rs)

    change = [r["mean_guard"] / r["mean_free"] - 1 for r in random]
    summary = dict(
        random=len(random),
        seed=args.seed,
        max_above_off_free=above(rows, "free"),
        max_above_off_guard=above(rows, "guard"),
        mean_above_off_guard=sum(r["mean_guard"] > r["mean_off"] for r in rows),
        random_mean_change_mean=float(np.mean(change)) if change else 0.0,
        random_mean_change_max=float(np.max(change)) if change else 0.0,
        jax=jax.__version__,
        cpu=platform.machine(),
    )
    print(json.dumps(summary, indent=1))
    Path(args.out).write_text(json.dumps(dict(summary=summary, rows=rows), indent=1))


if __name__ == "__main__":
    main()

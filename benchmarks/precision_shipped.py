"""float32 against float64 on every shipped config with the recommended planner (issue 27, item 4).

    python benchmarks/precision_shipped.py [--configs paper two_joint ...]
        # output: benchmarks/results/precision_shipped.{json,log}

Every file of ``configs/`` is run with the recommended planner: the configs that ship
``rh_hybrid`` as they are, the others with the planner fields of
``configs/recommended.yaml`` (kind, plan, candidates, sampler, refinement; their own
period, steps, band and limits are kept). For each compensated case it prints the relative
difference of the max and mean |M| between a float32 and a float64 run, and, in float64
alone, their spread when the start moves by +-1e-7 rad (float32's round-off on an angle of
about 1 rad) and when the seed changes (1, 2). It also prints where the max falls and the
largest second difference of |M| (M[k+1] - 2 M[k] + M[k-1], its chatter from step to
step) before and in the last steps, where the window has only the few periods left to
count. The uncompensated cases are not run: they agree to 1e-7
(``benchmarks/results/precision.log``). The target is 1e-3 on both figures.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import warnings
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # an edge: this script only

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.setup.config import flat_overrides  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from precision import _max_mean, _spread, moved_start  # noqa: E402

PLANNER_FIELDS = ("kind", "plan", "n_candidates", "sampler", "refine")
"""What "the recommended planner" is: these fields of recommended.yaml's planner section."""
PERTURBATIONS = (1e-7, -1e-7)
SEEDS = (1, 2)
TARGET = 1e-3
LAST = 50
"""The episode's last steps, where the window shrinks to the few periods left."""


def shipped() -> list[str]:
    return sorted(p.stem for p in (ROOT / "configs").glob("*.yaml"))


def with_recommended_planner(config):
    """The config itself if it ships rh_hybrid, else with the recommended planner fields."""
    if config.planner.kind == "rh_hybrid":
        return config, "as shipped"
    planner = yaml.safe_load((ROOT / "configs" / "recommended.yaml").read_text())["planner"]
    fields = {k: v for k, v in planner.items() if k in PLANNER_FIELDS}
    return srl_jax.replace(config, flat_overrides(fields, "planner.")), "recommended's"


def _jumps(norm: np.ndarray, last: int) -> tuple[float, float]:
    """The largest second difference of |M| (its chatter), before and in the last steps."""
    jumps = np.abs(np.diff(norm, 2))
    return float(jumps[:-last].max()), float(jumps[-last:].max())


def measure(config, case: str) -> dict:
    ref = srl_jax.simulate(config, case, dtype=jnp.float64)
    f32 = srl_jax.simulate(config, case, dtype=jnp.float32)
    (ref_max, ref_mean), (f32_max, f32_mean) = _max_mean(ref), _max_mean(f32)
    ref_norm = np.asarray(ref.moment_norm, float)
    early, late = _jumps(ref_norm, LAST)
    perturbed = [_max_mean(moved_start(config, case, eps)) for eps in PERTURBATIONS]
    seeded = [_max_mean(srl_jax.simulate(config, case, dtype=jnp.float64, seed=s)) for s in SEEDS]
    return dict(
        case=case,
        max_f64=ref_max,
        max_f32_vs_f64=abs(f32_max / ref_max - 1),
        max_perturbed=_spread([p[0] for p in perturbed], ref_max),
        max_seeds=_spread([s[0] for s in seeded], ref_max),
        mean_f64=ref_mean,
        mean_f32_vs_f64=abs(f32_mean / ref_mean - 1),
        mean_perturbed=_spread([p[1] for p in perturbed], ref_mean),
        mean_seeds=_spread([s[1] for s in seeded], ref_mean),
        steps=int(ref_norm.size),
        max_step_f64=int(ref_norm.argmax()),
        max_step_f32=int(np.asarray(f32.moment_norm).argmax()),
        jump_before_last=early / ref_max,
        jump_in_last=late / ref_max,
    )


def print_table(rows: list[dict]) -> None:
    print(
        f"{'config':<20} {'planner':<13} {'case':<5} {'max f64':>8} {'f32 vs f64':>10}"
        f" {'perturbed':>9} {'seeds':>8} | {'mean f64':>8} {'f32 vs f64':>10}"
        f" {'perturbed':>9} {'seeds':>8} | {'max at (f64, f32)':>17} {'jumps':>17}"
    )
    for r in rows:
        print(
            f"{r['config']:<20} {r['planner']:<13} {r['case']:<5} {r['max_f64']:8.3f}"
            f" {r['max_f32_vs_f64']:10.2e} {r['max_perturbed']:9.2e} {r['max_seeds']:8.2e}"
            f" | {r['mean_f64']:8.3f} {r['mean_f32_vs_f64']:10.2e}"
            f" {r['mean_perturbed']:9.2e} {r['mean_seeds']:8.2e}"
            f" | {r['max_step_f64']:8d} {r['max_step_f32']:8d}"
            f" {r['jump_before_last']:8.1e} {r['jump_in_last']:8.1e}"
        )
    within = [r for r in rows if max(r["max_f32_vs_f64"], r["mean_f32_vs_f64"]) <= TARGET]
    means = [r for r in rows if r["mean_f32_vs_f64"] <= TARGET]
    print(
        f"within {TARGET:.0e} on max and mean: {len(within)} of {len(rows)} cases;"
        f" on the mean: {len(means)} of {len(rows)}"
    )
    print(
        "relative differences; 'perturbed': largest over starts moved by "
        f"{', '.join(f'{e:+.0e}' for e in PERTURBATIONS)} rad (float64);"
        f" 'seeds': largest over seeds {', '.join(map(str, SEEDS))} (float64);"
        f" 'max at': the step of the max (of {rows[0]['steps'] if rows else '?'});"
        f" 'jumps': the largest second difference of |M| over the max,"
        f" before the last {LAST} steps and in them (float64)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=shipped(), choices=shipped())
    parser.add_argument("--print", action="store_true", help="print --out's table only")
    parser.add_argument(
        "--out", default=str(ROOT / "benchmarks" / "results" / "precision_shipped.json")
    )
    args = parser.parse_args()
    out = Path(args.out)
    if args.print:
        print_table(json.loads(out.read_text())["rows"])
        return
    rows = []
    for name in args.configs:
        config, planner = with_recommended_planner(
            srl_jax.load_config(ROOT / "configs" / f"{name}.yaml")
        )
        for case, spec in config.cases.items():
            if not spec.compensate:
                continue
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # float64 truncation in float32
                row = measure(config, case)
            rows.append(dict(config=name, planner=planner, **row))
            print(f"  {name} {case}: {time.perf_counter() - start:.0f} s", flush=True)
    meta = dict(jax=jax.__version__, host=platform.node(), target=TARGET)
    out.write_text(json.dumps(dict(rows=rows, meta=meta), indent=2) + "\n")
    print_table(rows)


if __name__ == "__main__":
    main()

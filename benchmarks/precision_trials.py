"""Why the recommended planner's max |M| is ill-conditioned, and the remedies tried (issue 27).

    python benchmarks/precision_trials.py
        # output: benchmarks/results/precision_trials.log
    python benchmarks/precision_trials.py --only NAME [NAME ...]
        # only those variants (printed; its lines go at the log's end)

On the paper's compensated cases (1-1, 2-1) it runs the recommended planner
(``configs/recommended.yaml``) as shipped and changed one way at a time, and prints for
each the float32-against-float64 difference of the max and mean |M|, their spread when the
start moves by +-1e-7 rad (float64), and what shows where the max comes from:

* ``parted at``: the first step at which the run from the start moved by +1e-7 rad is more
  than 1e-6 rad from the unmoved one in some angle: where the two runs take different
  branches (a 1e-7 rad cause grown tenfold);
* ``max at``: the step of the max (float64);
* ``chatter``: the largest second difference of |M| (M[k+1] - 2 M[k] + M[k-1], N m) before
  the last 50 steps and in them;
* ``on the edge``: the share of steps, before the last 50 and in them, at which some
  compensating limb is within 0.1 deg of the band's edge (float64).

The changes: a jerk term in the objective (``objective.terms``: |M| about T10 plus
``jerk`` at 0.002 or 0.01 N m per rad/s^3, without the peak guard, which takes |M| alone),
the first plan solved before the first step (``plan.first_steps: 150``), and the peak
ratchet (``plan.peak_ratchet``: each step's plans also keep |M| at or below the applied
plan's predicted peak); and, added later (``--only``), the ratchet with the first plan, and
the L-BFGS first plan without the per-step Adam steps (``plan.first_solver: lbfgs``,
``first_steps: 60``, ``refine.steps: 0``: the ratio targets' configuration,
docs/planners.md), a converged first plan on either.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # an edge: this script only

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import srl_jax  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from precision import moved_start  # noqa: E402

CASES = ("1-1", "2-1")
PERTURBATIONS = (1e-7, -1e-7)
LAST = 50
PARTED = 1e-6  # rad
EDGE = float(np.radians(0.1))  # a limb this close to the band's edge rides it


def _jerk(weight: float) -> dict:
    terms = [{"kind": "t10_moment", "weight": 1.0}, {"kind": "jerk", "weight": weight}]
    return {"objective": {"terms": terms}, "planner.plan.peak_guard": False}


VARIANTS = {
    "recommended": {},
    "jerk term 0.002": _jerk(0.002),
    "jerk term 0.01": _jerk(0.01),
    "first plan, 150 steps": {"planner.plan.first_steps": 150},
    "peak ratchet": {"planner.plan.peak_ratchet": True},
    "ratchet + first 150": {"planner.plan.peak_ratchet": True, "planner.plan.first_steps": 150},
    "L-BFGS first, no Adam": {
        "planner.plan.first_steps": 60,
        "planner.plan.first_solver": "lbfgs",
        "planner.refine.steps": 0,
    },
}


def _figures(result) -> tuple[float, float]:
    norm = np.asarray(result.moment_norm, float)
    return float(norm.max()), float(norm.mean())


def row(config, case: str) -> dict:
    ref = srl_jax.simulate(config, case, dtype=jnp.float64)
    f32 = srl_jax.simulate(config, case, dtype=jnp.float32)
    moved = [moved_start(config, case, eps) for eps in PERTURBATIONS]
    (ref_max, ref_mean), (f32_max, f32_mean) = _figures(ref), _figures(f32)
    spread = [_figures(m) for m in moved]
    apart = np.abs(np.asarray(moved[0].theta) - np.asarray(ref.theta)).max(axis=1) > PARTED
    norm = np.asarray(ref.moment_norm, float)
    second = np.abs(np.diff(norm, 2))
    deviation = np.abs(np.asarray(ref.theta) - np.asarray(ref.theta_nominal))
    band = float(np.radians(config.planner.delta_max_deg))
    on_edge = (deviation[:, np.asarray(ref.compensating)] > band - EDGE).any(axis=1)
    return dict(
        max_f64=ref_max,
        max_f32=abs(f32_max / ref_max - 1),
        max_moved=max(abs(m / ref_max - 1) for m, _ in spread),
        mean_f64=ref_mean,
        mean_f32=abs(f32_mean / ref_mean - 1),
        mean_moved=max(abs(m / ref_mean - 1) for _, m in spread),
        parted=int(np.argmax(apart)) if apart.any() else -1,
        max_at=int(norm.argmax()),
        steps=int(norm.size),
        chatter_before=float(second[:-LAST].max()),
        chatter_last=float(second[-LAST:].max()),
        edge_before=float(on_edge[:-LAST].mean()),
        edge_last=float(on_edge[-LAST:].mean()),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=list(VARIANTS), help="only these variants")
    args = parser.parse_args()
    base = srl_jax.load_config("configs/recommended.yaml")
    print(
        f"{'variant':<22} {'case':<4} {'max f64':>8} {'f32':>8} {'moved':>8} | {'mean f64':>8}"
        f" {'f32':>8} {'moved':>8} | {'parted at':>9} {'max at':>6} | {'chatter':>7}"
        f" {'last':>6} | {'on the edge':>11}"
    )
    for name, change in VARIANTS.items():
        if args.only and name not in args.only:
            continue
        config = srl_jax.replace(base, change)
        for case in CASES:
            r = row(config, case)
            print(
                f"{name:<22} {case:<4} {r['max_f64']:8.3f} {r['max_f32']:8.1e}"
                f" {r['max_moved']:8.1e} | {r['mean_f64']:8.3f} {r['mean_f32']:8.1e}"
                f" {r['mean_moved']:8.1e} | {r['parted']:9d} {r['max_at']:6d}"
                f" | {r['chatter_before']:7.3f} {r['chatter_last']:6.3f}"
                f" | {r['edge_before']:5.2f} {r['edge_last']:5.2f}",
                flush=True,
            )
    print(
        "relative differences ('f32': float32 against float64; 'moved': largest over starts"
        f" moved by {', '.join(f'{e:+.0e}' for e in PERTURBATIONS)} rad, float64);"
        f" 'parted at', 'max at': steps (of {r['steps']}); 'chatter': N m, before and in the"
        f" last {LAST} steps; 'on the edge': share of those steps with a limb within 0.1 deg"
        " of the band's edge"
    )


if __name__ == "__main__":
    main()

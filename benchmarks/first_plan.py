"""The first plan solved before the episode (``plan.first_steps``) against the optimum (issue 27).

    python benchmarks/first_plan.py [--states 50] [--seeds 0 1 2 3] [--first-steps 0 150]
                                    [--workers 2] [--out benchmarks/results/first_plan.json]
    python benchmarks/first_plan.py --lbfgs-steps 60 --diagnose 0 \
                                    --out benchmarks/results/first_plan_lbfgs.json
    python benchmarks/first_plan.py --lbfgs-steps 60 --polish-steps 60 --diagnose 0 \
                                    --out benchmarks/results/first_plan_polish.json
    python benchmarks/first_plan.py --first-steps 0 --lbfgs-steps 60 --refine-steps 0 \
                                    --diagnose 0 --out benchmarks/results/first_plan_refine0.json
    python benchmarks/first_plan.py --first-steps 0 --lbfgs-steps 30 60 --refine-steps 0 \
                                    --linesearch backtracking --diagnose 0 \
                                    --out benchmarks/results/first_plan_backtracking.json

Why the recommended planner's worst states sit 5-90 % above the offline optimum, and what
closes the gap. configs/recommended.yaml (float32, PRNG seed 0) with each value of
``planner.plan.first_steps``, on ``--states`` random start states of every seed in
``--seeds`` (drawn as benchmarks/planners.py draws them: angles of limbs #1, #3, #4 in
[-60, 60], [-90, 30], [-60, 60] deg, rates in +-20 deg/s; seed 0 is that benchmark's set,
the others are held out) and the paper's cases 1-1 and 2-1. The offline optimum of each
start (float64) starts from no compensation and from the best online plan of the runs, as
in benchmarks/planners.py.

Per seed and value, over the random states: mean |M| / the optimum's (median, 95th
percentile, worst, min), the episodes whose mean or max |M| is above the uncompensated
episode's, and the whole seed's episodes as one vmapped call (s, this machine's cores).

``--lbfgs-steps N ...`` adds rows with ``plan.first_solver: lbfgs`` (N L-BFGS iterations
for the first plan; the label ``lbfgs N``) beside the Adam ones. ``--polish-steps M ...``
adds rows with the largest ``--first-steps`` value's Adam steps, then ``plan.first_polish:
M`` L-BFGS iterations from the three best of their ends (the label ``A+lbfgs M``).
``--refine-steps K`` sets ``planner.refine.steps`` of every row (the per-step Adam steps;
configs/recommended.yaml has 3). ``--linesearch backtracking`` gives the L-BFGS rows
``plan.first_linesearch: backtracking`` (labels ``lbfgs-bt N``, ``A+lbfgs-bt M``) instead of
optax's zoom line search.

``--diagnose N`` adds, for the N worst states of the first seed without a first plan,
the cause: the optimum's own plan fitted to the planner's knots (least squares), scored
unfiltered and through the safety filter, and after 300 steps of each descent from it:
the per-step refinement's (gradient of the plan as it is, then filtered; its last
iterate, which a step would score) and the first plan's (gradient through the filter; the
iterate of lowest smooth cost, as the first plan keeps).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from planners import optima, random_states, ratio_summary, scenarios  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.control.rollout import paper_nominal, rollout, uncompensated  # noqa: E402
from srl_jax.core.types import Scenario  # noqa: E402
from srl_jax.planners.plans import interpolation_tables, n_knots  # noqa: E402
from srl_jax.task.task import make_task  # noqa: E402
from srl_jax.task.window import window_task  # noqa: E402

CONFIG = ROOT / "configs" / "recommended.yaml"


def run(config, batch):
    """Every episode of the batch (one jitted, vmapped call): the series and its seconds."""
    static, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    key = jax.random.key(0)
    fn = jax.jit(jax.vmap(lambda s: rollout(static, system, params, s, key)))
    compiled = fn.lower(batch).compile()
    start = time.perf_counter()
    result = jax.block_until_ready(compiled(batch))
    return jax.tree.map(np.asarray, result), time.perf_counter() - start


def diagnose(config, batch, plans, worst) -> list[dict]:
    """The optimum's plan on the planner's knots, and where each descent takes it."""
    static, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    comp = np.asarray(static.compensating)
    periods, spacing = static.horizon, static.knot_periods
    b, pinv = interpolation_tables(
        periods, spacing, n_knots(periods, spacing), static.interpolation
    )
    b0, p0 = jnp.asarray(b[0], jnp.float32), jnp.asarray(pinv[0], jnp.float32)
    a_max = params.alpha_max
    steps = 300

    def scores(theta0, omega0, plan):
        scenario = Scenario.on_nominal(theta0, omega0, True)
        rows = jnp.arange(periods + 1, dtype=jnp.float32) * params.dt
        nominal = paper_nominal(static, params, scenario, rows)
        task = window_task(
            make_task(static, system, params, nominal),
            theta0,
            omega0,
            jnp.asarray(static.n_steps),
            jnp.zeros(comp.shape[0]),
        )
        z = p0 @ (plan - nominal.alpha[:periods, comp])
        adam = optax.adam(optax.cosine_decay_schedule(params.refine_learning_rate, steps, 0.05))

        def descend(objective, project):
            grad = jax.value_and_grad(objective)

            def body(carry, _):
                zz, state, best, best_value = carry
                value, g = grad(zz)
                better = value < best_value
                best, best_value = jnp.where(better, zz, best), jnp.minimum(value, best_value)
                updates, state = adam.update(jnp.where(jnp.isfinite(g), g, 0.0), state, zz)
                zz = project(jnp.clip(zz + updates, -2.0 * a_max, 2.0 * a_max))
                return (zz, state, best, best_value), None

            carry = (z, adam.init(z), z, jnp.asarray(jnp.inf, z.dtype))
            final, _, best, _ = jax.lax.scan(body, carry, None, length=steps)[0]
            return final, best

        refit = lambda zz: p0 @ task.project(b0 @ zz)  # noqa: E731
        # The per-step refinement's steps: the plan as it is, then its filtered knots.
        old = descend(lambda zz: task.smooth_cost(b0 @ zz), refit)[0]  # its last, as a step
        # The first plan's: through the filter.
        new = descend(lambda zz: task.smooth_cost(task.project(b0 @ zz)), lambda zz: zz)[1]
        filtered = [task.evaluate(b0 @ x).cost for x in (z, old, new)]
        return task.smooth_cost(b0 @ z), *filtered

    fn = jax.jit(jax.vmap(scores))
    idx = jnp.asarray(worst)
    out = fn(batch.theta0[idx], batch.omega0[idx], jnp.asarray(plans[worst], jnp.float32))
    return [dict(state=int(i), **{k: float(v[j]) for k, v in zip(
        ("unfiltered", "filtered", "after_refine_steps", "after_first_plan_steps"), out,
        strict=True)}) for j, i in enumerate(worst)]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=50, help="random start states a seed")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--first-steps", type=int, nargs="+", default=[0, 150])
    parser.add_argument(
        "--lbfgs-steps",
        type=int,
        nargs="*",
        default=[],
        help="also these first plans by L-BFGS (plan.first_solver: lbfgs), iterations each",
    )
    parser.add_argument(
        "--polish-steps",
        type=int,
        nargs="*",
        default=[],
        help="also the largest --first-steps, then these L-BFGS iterations from its 3 best "
        "ends (plan.first_polish)",
    )
    parser.add_argument(
        "--refine-steps", type=int, default=None, help="planner.refine.steps of every row"
    )
    parser.add_argument(
        "--linesearch",
        choices=("zoom", "backtracking"),
        default="zoom",
        help="the L-BFGS rows' line search (plan.first_linesearch)",
    )
    parser.add_argument("--workers", type=int, default=2, help="processes for the optima")
    parser.add_argument("--diagnose", type=int, default=8, help="worst states to diagnose")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "first_plan.json"))
    args = parser.parse_args()
    base = srl_jax.load_config(CONFIG)
    if args.refine_steps is not None:
        base = srl_jax.replace(base, {"planner.refine.steps": args.refine_steps})
    configs = {n: srl_jax.replace(base, {"planner.plan.first_steps": n}) for n in args.first_steps}
    search = {"planner.plan.first_linesearch": args.linesearch}
    lbfgs = "lbfgs" if args.linesearch == "zoom" else "lbfgs-bt"
    for n in args.lbfgs_steps:
        configs[f"{lbfgs} {n}"] = srl_jax.replace(
            base, {"planner.plan.first_steps": n, "planner.plan.first_solver": "lbfgs", **search}
        )
    adam = max(args.first_steps)
    for n in args.polish_steps:
        configs[f"{adam}+{lbfgs} {n}"] = srl_jax.replace(
            base, {"planner.plan.first_steps": adam, "planner.plan.first_polish": n, **search}
        )
    static, params = srl_jax.build_planner(base)
    system = srl_jax.build_system(base)
    comp = np.asarray(static.compensating)
    off_fn = jax.jit(jax.vmap(lambda s: uncompensated(static, system, params, s)))
    rows, diagnosis = [], []
    for seed in args.seeds:
        theta, omega = random_states(args.states, seed)
        batch = scenarios(base, theta, omega, jnp.float32)
        off = np.asarray(off_fn(batch).moment_norm)
        runs = {}
        for n, config in configs.items():
            res, seconds = run(config, batch)
            runs[n] = res, seconds
            print(f"seed {seed}, first_steps {n}: {seconds:.1f} s", flush=True)
        means = np.stack([r.moment_norm.mean(1) for r, _ in runs.values()])
        best = means.argmin(0)
        plans = np.stack(
            [list(runs.values())[best[i]][0].alpha[i][:, comp] for i in range(means.shape[1])]
        )
        starts = np.stack([np.zeros_like(plans), plans], axis=1).astype(np.float64)
        table = optima(
            CONFIG,
            np.asarray(batch.theta0, np.float64),
            np.asarray(batch.omega0, np.float64),
            starts,
            args.workers,
        )
        opt = table[:, 0]
        rand = slice(0, args.states)
        for n, (res, seconds) in runs.items():
            mean, mx = res.moment_norm.mean(1), res.moment_norm.max(1)
            ratio = mean / opt
            rows.append(
                dict(
                    seed=seed,
                    first_steps=n,
                    **ratio_summary(ratio, rand),
                    above_off_mean=int(np.sum(mean[rand] > off.mean(1)[rand])),
                    above_off_max=int(np.sum(mx[rand] > off.max(1)[rand])),
                    seconds=seconds,
                    ratios=[float(x) for x in ratio],
                )
            )
        if seed == args.seeds[0] and args.diagnose and 0 in runs:
            ratio0 = runs[0][0].moment_norm.mean(1)[rand] / opt[rand]
            worst = [int(i) for i in np.argsort(-ratio0)[: args.diagnose]]
            optimum_plans = optimum_plans_of(batch, starts, worst)
            for row in diagnose(base, batch, optimum_plans, worst):
                row.update(seed=seed, optimum=float(opt[row["state"]]),
                           ratio=float(ratio0[row["state"]]))  # fmt: skip
                diagnosis.append(row)
    meta = dict(
        device=str(jax.devices()[0]),
        cpu=platform.processor() or platform.machine(),
        cpu_cores=len(os.sched_getaffinity(0)),
        jax=jax.__version__,
        states=args.states,
        seeds=args.seeds,
        first_steps=list(configs),
        refine_steps=base.planner.refine.steps,
    )
    out = Path(args.out)
    out.write_text(json.dumps(dict(meta=meta, rows=rows, diagnosis=diagnosis), indent=2) + "\n")
    print_tables(meta, rows, diagnosis)


def optimum_plans_of(batch, starts, worst) -> np.ndarray:
    """The optimum's plans (T, c) of the given states (float64, solved again here)."""
    from srl_jax.control.offline import VIOLATION_TOLERANCE, OptimumSettings, solve_optimum

    plans = np.zeros(starts.shape[:1] + starts.shape[2:])
    with jax.enable_x64(True):
        config = srl_jax.load_config(CONFIG)
        static, params = srl_jax.build_planner(config, dtype=jnp.float64)
        system = srl_jax.build_system(config, dtype=jnp.float64)
        for i in worst:
            scenario = Scenario.on_nominal(
                jnp.asarray(batch.theta0[i], jnp.float64),
                jnp.asarray(batch.omega0[i], jnp.float64),
                True,
                dtype=jnp.float64,
            )
            best = None
            for start in starts[i]:
                plan, value, violation = solve_optimum(
                    static, OptimumSettings(), system, params, scenario, jnp.asarray(start)
                )
                key = (float(violation) > VIOLATION_TOLERANCE, float(value))
                if best is None or key < best[0]:
                    best = key, np.asarray(plan)
            plans[i] = best[1]
    return plans


def print_tables(meta, rows, diagnosis) -> None:
    """The per-seed table, the pooled one, and the diagnosis."""
    print(
        f"\nfirst plan on {meta['device']} ({meta['cpu']}, {meta['cpu_cores']} cores), jax "
        f"{meta['jax']}; configs/recommended.yaml (refine.steps {meta['refine_steps']}), "
        f"float32; {meta['states']} random states "
        f"a seed + cases 1-1, 2-1; optimum float64"
    )
    print("mean|M| / optimum's over a seed's random states; above uncompensated (mean / max)")
    print(
        f"{'seed':>4} {'first_steps':>11} {'median':>7} {'p95':>7} {'worst':>7} {'min':>7} "
        f"{'1-1':>7} {'2-1':>7} {'>off':>7} {'s':>6}"
    )
    for r in rows:
        print(
            f"{r['seed']:>4} {r['first_steps']:>11} {r['ratio_median']:>7.4f} "
            f"{r['ratio_p95']:>7.4f} {r['ratio_worst']:>7.4f} {r['ratio_min']:>7.4f} "
            f"{r['ratio_case_1_1']:>7.4f} {r['ratio_case_2_1']:>7.4f} "
            f"{r['above_off_mean']:>3} / {r['above_off_max']:<1} {r['seconds']:>6.1f}"
        )
    n = meta["states"]
    print(f"\nall seeds pooled ({n * len(meta['seeds'])} random states)")
    for fs in meta["first_steps"]:
        ratio = np.concatenate([r["ratios"][:n] for r in rows if r["first_steps"] == fs])
        chosen = [r for r in rows if r["first_steps"] == fs]
        above = sum(r["above_off_mean"] + r["above_off_max"] for r in chosen)
        seconds = sum(r["seconds"] for r in chosen)
        print(
            f"first_steps {fs:>4}: median {np.median(ratio):.4f}, p95 "
            f"{np.percentile(ratio, 95):.4f}, worst {ratio.max():.4f}; episodes above "
            f"uncompensated (mean or max) {above}; {seconds:.1f} s in all"
        )
    if diagnosis:
        print(
            "\nworst states without a first plan (seed "
            f"{diagnosis[0]['seed']}): the optimum's plan on the planner's knots, / the optimum"
        )
        print(
            f"{'state':>5} {'optimum':>8} {'planner':>8} {'knots':>8} {'filtered':>8} "
            f"{'refine300':>9} {'first300':>8}"
        )
        for d in diagnosis:
            o = d["optimum"]
            print(
                f"{d['state']:>5} {o:>8.3f} {d['ratio']:>8.4f} {d['unfiltered'] / o:>8.4f} "
                f"{d['filtered'] / o:>8.4f} {d['after_refine_steps'] / o:>9.4f} "
                f"{d['after_first_plan_steps'] / o:>8.4f}"
            )


if __name__ == "__main__":
    main()

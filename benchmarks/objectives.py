"""Each objective term minimised alone: what it does to every term, per planner.

For the paper's cases 1-1 and 2-1, the paper's planner (`configs/paper.yaml`) and the
recommended receding planner (`configs/recommended.yaml`) each minimise one term at a time
(|M| about T10, the moment about L5/S1, the CoP shift, |M| plus a jerk term), and the mean
of every term over the episode is reported (float64, seed 0). Then `configs/balance.yaml`'s
weighted sum: the online layer against the offline optimum of the same objective. Last,
how far the limbs' accelerations move the vertical ground force from its static value (the
CoP term's denominator leaves that out, docs/model.md).

    python benchmarks/objectives.py

Writes benchmarks/results/objectives_cpu.json and .log (``--name``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

SINGLE = {
    "t10_moment": [{"kind": "t10_moment"}],
    "l5s1_moment": [{"kind": "l5s1_moment"}],
    "cop_shift": [{"kind": "cop_shift"}],
    "t10 + jerk 0.1": [{"kind": "t10_moment"}, {"kind": "jerk", "weight": 0.1}],
}
MEASURED = [
    {"kind": "t10_moment"},
    {"kind": "l5s1_moment"},
    {"kind": "cop_shift"},
    {"kind": "jerk", "weight": 1.0},
]
"""The terms reported for every run, unweighted (jerk in rad/s^3)."""


def main() -> None:
    import argparse

    import jax.numpy as jnp
    import numpy as np

    import srl_jax
    from srl_jax.io.report import objective_report
    from srl_jax.task.objective import objective_terms

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--name", default="objectives_cpu", help="results file stem")
    args = parser.parse_args()
    lines, rows = [], []

    def say(text=""):
        print(text, flush=True)
        lines.append(text)

    say(f"# {Path(__file__).name}: float64, seed 0, {jax.devices()[0].platform}")
    say("mean over the episode of each term (N m, N m, m, rad/s^3)")
    say(
        f"{'planner':<12}{'case':<6}{'minimises':<16}{'|M| T10':>9}{'|M| L5S1':>10}"
        f"{'CoP':>8}{'jerk':>8}"
    )
    for planner in ("paper", "recommended"):
        base = srl_jax.load_config(ROOT / "configs" / f"{planner}.yaml")
        measure = srl_jax.replace(base, {"objective": {"terms": MEASURED}})
        static, params = srl_jax.build_planner(measure, dtype=jnp.float64)
        system = srl_jax.build_system(measure, dtype=jnp.float64)
        for case in ("1-1", "2-1"):
            for name, terms in SINGLE.items():
                config = srl_jax.replace(base, {"objective": {"terms": terms}})
                result = srl_jax.simulate(config, case, dtype=jnp.float64)
                got = {
                    k: float(jnp.mean(v))
                    for k, v in objective_terms(static, system, params, result).items()
                }
                rows.append(dict(planner=planner, case=case, minimises=name, **got))
                say(
                    f"{planner:<12}{case:<6}{name:<16}{got['t10_moment']:>9.3f}"
                    f"{got['l5s1_moment']:>10.3f}{got['cop_shift']:>8.4f}{got['jerk']:>8.3f}"
                )

    say()
    balance = srl_jax.load_config(ROOT / "configs" / "balance.yaml")
    say("configs/balance.yaml, case 2-1: the objective (N m) and its weighted terms")
    optimum_rows = {}
    for label, run in (
        ("online", lambda: srl_jax.simulate(balance, "2-1", dtype=jnp.float64)),
        ("optimum", lambda: srl_jax.optimum(balance, "2-1")),
    ):
        start = time.perf_counter()
        report = objective_report(balance, run())
        optimum_rows[label] = report
        terms = ", ".join(f"{k} {v:.4f}" for k, v in report.items() if k != "objective")
        say(
            f"{label:<8} objective {report['objective']:.4f}: {terms} "
            f"({time.perf_counter() - start:.1f} s)"
        )

    say()
    paper = srl_jax.load_config(ROOT / "configs" / "paper.yaml")
    system = srl_jax.build_system(paper, dtype=jnp.float64)
    weight = 84.6 * 9.81 + float(np.sum(system.mass)) * 9.81
    for case in ("1-1", "2-1"):
        result = srl_jax.simulate(paper, case, dtype=jnp.float64)
        wrench = srl_jax.physics.dynamics.system_wrench(
            system, result.theta, result.omega, result.alpha
        )
        static_fz = -float(np.sum(system.mass)) * 9.81
        change = np.max(np.abs(np.asarray(wrench[:, 5]) - static_fz)) / weight
        say(
            f"case {case}: largest change of the vertical ground force from its static "
            f"value, {100 * change:.2f} % of W"
        )
        rows.append(dict(case=case, vertical_force_change_percent=100 * change))

    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{args.name}.log").write_text("\n".join(lines) + "\n")
    (RESULTS / f"{args.name}.json").write_text(
        json.dumps(dict(rows=rows, balance=optimum_rows), indent=2) + "\n"
    )


if __name__ == "__main__":
    main()

"""Planted bugs, and whether the tests named for them catch them (issue 30).

    python benchmarks/planted_mutations.py [--only NAME ...] [--out FILE] [--default-run]

Each entry of :data:`MUTANTS` is a small, plausible change to the package (a swapped
column, a unit left out, a constraint dropped, an incumbent lost) and the tests that should
fail on it. For each, the repository's tracked files are copied to a temporary folder, the
change is made there (never in this checkout), and those tests run against the copy
(``PYTHONPATH``); the mutant is *caught* when they fail. Printed as one table; the rows go
to ``--out`` (JSON). A benchmark, not a CI check: the whole run takes tens of minutes.

The named tests run whatever their tier (``-m "slow or not slow"``). ``--default-run``
asks what the default run (the README's test command, without the slow tier) sees instead:
it runs the default run's tests (``-m "not slow"``) of the files the named tests are in, a
lower bound on what the whole default run catches.

Changes found to be equivalent (no test can see them, and none should) are left out, with
why: the band's bound at a period's end (``at_end`` in ``physics.feasibility``: where it
would bind, the braking condition at the period's end binds first), the receding planner's
nominal continuation as an incumbent (the plan starts at zero knots, which is that
continuation, and the shifted plan carries the guarantee after it), and the centre of
pressure's sign (its terms are norms).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]


class Mutant(NamedTuple):
    name: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    what: str


MUTANTS = (
    Mutant(
        "joint forces reversed",
        "srl_jax/physics/mjx_backend.py",
        "jnp.concatenate([data.sensordata, data.qfrc_inverse])",
        "jnp.concatenate([data.sensordata, data.qfrc_inverse[::-1]])",
        ("tests/test_models.py::test_joint_forces_against_mj_inverse",),
        "the joints' inverse-dynamics forces in reverse column order",
    ),
    Mutant(
        "joint forces reversed (hanging arm)",
        "srl_jax/physics/mjx_backend.py",
        "jnp.concatenate([data.sensordata, data.qfrc_inverse])",
        "jnp.concatenate([data.sensordata, data.qfrc_inverse[::-1]])",
        ("tests/test_models.py::test_a_urdf_by_hand",),
        "the same, against the old hand check of an arm hanging still (all torques 0)",
    ),
    Mutant(
        "to_xarray omega in rad/s",
        "srl_jax/io/results.py",
        '"omega": (("step", "limb"), math.degrees(1.0), "deg/s", "limb rate")',
        '"omega": (("step", "limb"), 1.0, "deg/s", "limb rate")',
        ("tests/test_results.py::test_result_to_xarray",),
        "omega left in rad/s while labelled deg/s",
    ),
    Mutant(
        "shoulder mounts at hip breadth",
        "srl_jax/setup/build.py",
        "height, breadth = body.acromial_height, body.biacromial_breadth",
        "height, breadth = body.acromial_height, body.hip_breadth",
        ("tests/test_population.py::test_one_subjects_system_by_hand",),
        "a wrong mapping from the body to the mounts",
    ),
    Mutant(
        "shoulder mounts at hip breadth (same builder)",
        "srl_jax/setup/build.py",
        "height, breadth = body.acromial_height, body.biacromial_breadth",
        "height, breadth = body.acromial_height, body.hip_breadth",
        ("tests/test_population.py::test_subject_rows_are_their_wearers",),
        "the same, against the old test comparing the builder with itself",
    ),
    Mutant(
        "every process runs every chunk",
        "srl_jax/app/sweeps.py",
        "mine = [k for k in range(n_chunks) if k % p_count == p_index]",
        "mine = list(range(n_chunks))",
        ("tests/test_processes.py::test_processes_give_the_single_process_results",),
        "no split of the work between processes",
    ),
    Mutant(
        "optimum drops the ranges",
        "srl_jax/control/offline.py",
        "if task.ranged:  # each compensating joint's range",
        "if False:  # each compensating joint's range",
        ("tests/test_models.py::test_optimum_keeps_ranges_and_actuator_limits",),
        "the offline optimum without an MJX model's joint ranges",
    ),
    Mutant(
        "band's in-period peak 10 % laxer",
        "srl_jax/physics/feasibility.py",
        "at_peak = jnp.where(gap > 0, -(v**2) / (2.0 * safe_gap), -jnp.inf)",
        "at_peak = jnp.where(gap > 0, -(v**2) / (2.2 * safe_gap), -jnp.inf)",
        ("tests/test_receding.py", "tests/test_layer.py"),
        "a receding plan's limb may turn back 10 % of its gap outside the band mid-period",
    ),
    Mutant(
        "braking at twice alpha_max",
        "srl_jax/physics/feasibility.py",
        "return dev + v * jnp.abs(v) / (2.0 * alpha_max)",
        "return dev + v * jnp.abs(v) / (4.0 * alpha_max)",
        ("tests/test_layer.py", "tests/test_receding.py"),
        "the stopping point as if the limb could brake twice as hard",
    ),
    Mutant(
        "held box not checked",
        "srl_jax/task/step.py",
        "        ok = jnp.all((lo <= alpha) & (alpha <= hi))\n        value = cost(alpha)",
        "        ok = True\n        value = cost(alpha)",
        ("tests/test_layer.py",),
        "the held planner's candidates scored without the feasible box",
    ),
    Mutant(
        "receding actuator limits not checked",
        "srl_jax/task/window.py",
        "                ok &= excess <= 0.0\n",
        "",
        (
            "tests/test_models.py::test_a_receding_step_keeps_the_range_and_descends_where_no_plan_keeps_the_limits",
            "tests/test_models.py::test_receding_plans_keep_the_limits",
            "tests/test_models.py::test_a_window_to_the_end_keeps_the_limits_at_every_step",
            "tests/test_models.py::test_the_tool_in_hand_keeps_the_actuator_limits_at_every_step",
        ),
        "a receding plan over an actuator limit counted feasible",
    ),
    Mutant(
        "receding ranges dropped",
        "srl_jax/task/window.py",
        "    ranges = _window_ranges(task, theta.dtype)\n",
        "    ranges = None\n",
        (
            "tests/test_models.py::test_a_receding_step_keeps_the_range_and_descends_where_no_plan_keeps_the_limits",
            "tests/test_models.py::test_receding_plans_keep_the_limits",
        ),
        "a receding plan filtered by the band alone, without the joints' ranges",
    ),
    Mutant(
        "receding fallback asks the most of the motors",
        "srl_jax/planners/receding.py",
        "least = jnp.argmin(excess)",
        "least = jnp.argmax(jnp.where(jnp.isfinite(excess), excess, -jnp.inf))",
        (
            "tests/test_models.py::test_a_receding_step_keeps_the_range_and_descends_where_no_plan_keeps_the_limits",
            "tests/test_models.py::test_a_window_to_the_end_keeps_the_limits_at_every_step",
            "tests/test_models.py::test_the_tool_in_hand_keeps_the_actuator_limits_at_every_step",
        ),
        "where no plan keeps the actuator limits, the one asking the most of them applied",
    ),
    Mutant(
        "receding fallback without its steps towards the limits",
        "srl_jax/planners/receding.py",
        "stuck, towards_limits, lambda best: best, (z_best, e_best)",
        "jnp.zeros((), bool), towards_limits, lambda best: best, (z_best, e_best)",
        (
            "tests/test_models.py::test_a_receding_step_keeps_the_range_and_descends_where_no_plan_keeps_the_limits",
            "tests/test_models.py::test_a_window_to_the_end_keeps_the_limits_at_every_step",
            "tests/test_models.py::test_the_tool_in_hand_keeps_the_actuator_limits_at_every_step",
        ),
        "where no plan keeps the actuator limits, the least-exceeding one applied as it is",
    ),
    Mutant(
        "steps towards the limits blind to the peak",
        "srl_jax/task/window.py",
        "total = total + jnp.sum(weight * over_peak**2)",
        "total = total",
        (
            "tests/test_models.py::test_a_receding_step_keeps_the_range_and_descends_where_no_plan_keeps_the_limits",
            "tests/test_models.py::test_the_tool_in_hand_keeps_the_actuator_limits_at_every_step",
        ),
        "the steps towards the limits descend on the forces' excess only, not the peak's",
    ),
    Mutant(
        "receding descent kept when worse",
        "srl_jax/planners/receding.py",
        "better = _safe(e_desc.cost) <= e_best.cost",
        "better = jnp.isfinite(e_desc.cost)",
        ("tests/test_receding.py",),
        "the gradient steps' plan applied even where it scores worse (never-worse broken)",
    ),
    Mutant(
        "first plan descends the plan as it is",
        "srl_jax/planners/receding.py",
        "lambda zz: task.smooth_cost(task.project(b @ zz))",
        "lambda zz: task.smooth_cost(b @ zz)",
        ("tests/test_receding.py::test_the_first_plan_finds_what_the_steps_miss",),
        "the first plan's steps follow the unfiltered plan's cost, as the per-step steps do",
    ),
    Mutant(
        "first plan never used",
        "srl_jax/control/rollout.py",
        "if planner.start is not None:",
        "if False:",
        ("tests/test_receding.py::test_the_first_plan_finds_what_the_steps_miss",),
        "the episode starts from the nominal continuation whatever first_steps says",
    ),
    Mutant(
        "first plan by L-BFGS on the plan as it is",
        "srl_jax/planners/receding.py",
        "cost = lambda zz: task.smooth_cost(task.project(b @ box(zz)))",
        "cost = lambda zz: task.smooth_cost(b @ box(zz))",
        ("tests/test_receding.py::test_the_first_plan_by_lbfgs_finds_what_adam_misses",),
        "plan.first_solver: lbfgs descends the unfiltered plan's cost",
    ),
    Mutant(
        "first plan's polished descents dropped",
        "srl_jax/planners/receding.py",
        "ends = jnp.concatenate([ends, polished])",
        "ends = jnp.concatenate([ends, ends[top]])",
        ("tests/test_receding.py::test_the_first_plan_by_lbfgs_finds_what_adam_misses",),
        "plan.first_polish runs its L-BFGS iterations and keeps none of their ends",
    ),
    Mutant(
        "first plan's line search ignored",
        "srl_jax/planners/receding.py",
        "lbfgs = _lbfgs(config.first_linesearch)",
        'lbfgs = _lbfgs("zoom")',
        ("tests/test_receding.py::test_the_first_plan_by_lbfgs_finds_what_adam_misses",),
        "plan.first_linesearch: backtracking runs the zoom line search all the same",
    ),
    Mutant(
        "zoom search's loop unbounded",
        "srl_jax/planners/refine.py",
        "lambda s: condition(s) & (s.count < max_steps),",
        "lambda s: condition(s),",
        ("tests/test_planners.py::test_a_zoom_search_whose_own_loop_goes_on_stops_at_its_count",),
        "the bounded zoom search's loop runs as long as optax's own (the float32 hang)",
    ),
    Mutant(
        "zoom search's safe step dropped",
        "srl_jax/planners/refine.py",
        "safe = unfinished & ((search.safe_stepsize > 0.0) | jnp.isinf(search.decrease_error))",
        "safe = unfinished & False",
        ("tests/test_planners.py::test_a_zoom_search_whose_own_loop_goes_on_stops_at_its_count",),
        "a search stopped by its count takes its last trial point, not optax's failed-search step",
    ),
    Mutant(
        "zoom search out of the iterate's precision",
        "srl_jax/planners/refine.py",
        "lambda x: x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x, start",
        "lambda x: x, start",
        ("tests/test_planners.py::test_a_float32_lbfgs_stays_in_float32_with_x64_on[zoom]",),
        "with jax_enable_x64 on, a float32 iterate's trial points are float64 (optax's state)",
    ),
    Mutant(
        "backtracking search's cost in its own precision",
        "srl_jax/planners/refine.py",
        "in_default = lambda x: value_fn(x).astype(default)  # noqa: E731",
        "in_default = value_fn  # noqa: E731",
        (
            "tests/test_planners.py::test_a_float32_lbfgs_stays_in_float32_with_x64_on[backtracking]",
        ),
        "with jax_enable_x64 on, optax's backtracking search refuses a float32 cost's gradient",
    ),
    Mutant(
        "receding loses the shifted previous plan",
        "srl_jax/planners/receding.py",
        "incumbents = jnp.stack([z, jnp.zeros_like(z)])",
        "incumbents = jnp.stack([jnp.zeros_like(z), jnp.zeros_like(z)])",
        ("tests/test_receding.py",),
        "no longer scores the shifted previous plan (the cost-to-go may rise)",
    ),
    Mutant(
        "objective's axis weights dropped",
        "srl_jax/setup/build.py",
        "axes.append(term.axis_weights or (1.0, 1.0, 1.0))",
        "axes.append((1.0, 1.0, 1.0))",
        ("tests/test_objective.py::test_balance_config_runs_from_the_cli",),
        "a config's axis weights of a term not reaching the objective",
    ),
    Mutant(
        "sweep distribution drawn from the max twice",
        "srl_jax/io/figures.py",
        '("reduction_mean_percent", "mean |M|", "C1"),',
        '("reduction_max_percent", "mean |M|", "C1"),',
        ("tests/test_results.py::test_plot_sweep_random_and_grid",),
        "a figure labelled mean |M| drawing the max's data",
    ),
    Mutant(
        "window model without its Hessian",
        "srl_jax/physics/mjx_scoring.py",
        "    return model.f0 + linear + 0.5 * quadratic",
        "    return model.f0 + linear",
        ("tests/test_models.py::test_window_model_scores_plans_as_inverse_dynamics_does",),
        "a receding window's MJX model right to first order only",
    ),
    Mutant(
        "CoP weight without the limbs",
        "srl_jax/task/objective.py",
        "return objective.body_weight + mass * jnp.linalg.norm(g)",
        "return objective.body_weight + 0.0 * mass * jnp.linalg.norm(g)",
        ("tests/test_objective.py",),
        "the weight on the feet without the robot's limbs",
    ),
)


def _copy() -> Path:
    """The tracked files of this checkout (as they are on disk), in a temporary folder."""
    out = Path(tempfile.mkdtemp(prefix="srl_jax_mutant_"))
    names = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for name in names:
        if (ROOT / name).is_file():
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, out / name)
    return out


def run(mutant: Mutant, default_run: bool = False) -> dict:
    """Plant one mutant in a copy and run its tests there (``default_run``: the default
    run's tests of their files instead)."""
    if default_run:
        tests, marker = sorted({t.split("::")[0] for t in mutant.tests}), "not slow"
    else:
        tests, marker = list(mutant.tests), "slow or not slow"
    folder = _copy()
    try:
        path = folder / mutant.file
        text = path.read_text()
        if text.count(mutant.old) != 1:
            raise SystemExit(f"{mutant.name}: the text to change is not in {mutant.file} once")
        path.write_text(text.replace(mutant.old, mutant.new))
        env = {**os.environ, "PYTHONPATH": str(folder), "JAX_PLATFORMS": "cpu"}
        start = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-n", "2",
             "-m", marker, *tests],
            cwd=folder,
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )  # fmt: skip
        seconds = time.perf_counter() - start
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    last = (proc.stdout.strip().splitlines() or [""])[-1]
    return dict(
        name=mutant.name,
        what=mutant.what,
        tests=tests,
        marker=marker,
        # A failing test (with -x under xdist pytest exits 2, "interrupted"), not an
        # error collecting the tests.
        caught=" failed" in last and proc.returncode in (1, 2),
        returncode=proc.returncode,
        summary=last,
        seconds=round(seconds, 1),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="run only these mutants (by name)")
    parser.add_argument("--out", help="write the rows here (JSON)")
    parser.add_argument(
        "--default-run",
        action="store_true",
        help="run the default run's tests (-m 'not slow') of the named tests' files instead",
    )
    args = parser.parse_args()
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    unknown = set(args.only or ()) - {m.name for m in MUTANTS}
    if unknown:
        parser.error(f"no such mutant: {sorted(unknown)}")
    rows = {}
    if args.only and args.out and Path(args.out).exists():  # rerun some, keep the others
        rows = {r["name"]: r for r in json.loads(Path(args.out).read_text())}
    for mutant in chosen:
        rows[mutant.name] = run(mutant, args.default_run)
        _print(rows[mutant.name])
    ordered = [rows[m.name] for m in MUTANTS if m.name in rows]
    if args.only:
        print("all mutants:")
        for row in ordered:
            _print(row)
    caught = sum(r["caught"] for r in ordered)
    by = "the tests named for them"
    if args.default_run:
        by = "the default run's tests of their files"
    print(f"{caught} of {len(ordered)} planted mutants caught by {by}")
    if args.out:
        Path(args.out).write_text(json.dumps(ordered, indent=1))


def _print(row: dict) -> None:
    verdict = "caught" if row["caught"] else "MISSED"
    print(f"{verdict:7s} {row['name']:48s} {row['seconds']:7.1f} s  {row['summary']}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()

"""Render the docs' benchmark figures from the committed results files (issue 30).

    python benchmarks/render_docs.py            # rewrite README.md and docs/*.md in place
    python benchmarks/render_docs.py --check    # exit 1, listing each figure that disagrees

A figure in a Markdown file is written between two markers that name it,

    <!-- fig perf.step_ms -->0.115 ms<!-- /fig -->

and :data:`FIGURES` says how it is made from which file under ``benchmarks/results/``. A
block of a committed log is copied verbatim, fenced:

    <!-- log benchmarks/results/planners.log 28-46 -->
    ```
    ...lines 28 to 46 of the log...
    ```
    <!-- /log -->

``tests/test_docs.py`` runs the check: a doc's figure and its results file cannot disagree.
A number with no results file behind it does not belong in the docs.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
DOCS = ("README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")))

_FIG = re.compile(r"<!-- fig (?P<name>[\w.\-]+) -->(?P<text>.*?)<!-- /fig -->", re.S)
_LOG = re.compile(
    r"<!-- log (?P<file>\S+) (?P<first>\d+)-(?P<last>\d+) -->\n(?P<text>.*?)<!-- /log -->", re.S
)


@cache
def _json(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


def _row(name: str, key: str, value: str, rows: str = "rows") -> dict:
    """The row of a results file's ``rows`` whose ``key`` is ``value``."""
    (row,) = [r for r in _json(name)[rows] if r[key] == value]
    return row


def _log_text(name: str, pattern: str) -> str:
    """What the regular expression's first group finds in a committed log."""
    match = re.search(pattern, (RESULTS / name).read_text())
    if match is None:
        raise KeyError(f"{pattern!r} not in benchmarks/results/{name}")
    return match.group(1)


def _log(name: str, pattern: str) -> float:
    """The number the regular expression's first group finds in a committed log."""
    return float(_log_text(name, pattern))


def _perf(impl: str, what: str = "control step") -> float:
    return next(
        r["seconds"]
        for r in _json("performance_cpu_1core.json")["rows"]
        if r["what"] == what and r["impl"] == impl
    )


def _planner(name: str) -> dict:
    return _row("planners.json", "planner", name)


def _two_joint(case: str, planner: str) -> dict:
    (row,) = [
        r
        for r in _json("planners_two_joint.json")["two_joint"]
        if r["case"] == f"two_joint {case}" and r["planner"] == planner
    ]
    return row


def _peak(i: int) -> dict:
    """The i-th (1-based) binding start of benchmarks/peak_guard.py."""
    return [r for r in _json("peak_guard.json")["rows"] if r["kind"] == "binding"][i - 1]


def _peak_random() -> list[dict]:
    return [r for r in _json("peak_guard.json")["rows"] if r["kind"] == "random"]


def _first_pooled(first_steps, name: str = "first_plan.json") -> dict:
    """benchmarks/first_plan.py: every seed's random states pooled, at one first_steps (the
    number of Adam steps, or ``"lbfgs N"``) of results file ``name``."""
    data = _json(name)
    n = data["meta"]["states"]
    rows = [r for r in data["rows"] if r["first_steps"] == first_steps]
    ratio = np.concatenate([r["ratios"][:n] for r in rows])
    return dict(
        median=float(np.median(ratio)),
        p95=float(np.percentile(ratio, 95)),
        worst=float(ratio.max()),
        seconds=sum(r["seconds"] for r in rows),
        episodes=sum(len(r["ratios"]) for r in rows),
        states=ratio.size,
    )


def _first_plan_ms(first_steps, name: str = "first_plan.json") -> str:
    """What a first plan adds to an episode (ms): its pooled seconds less those without one
    (first_steps 0), per episode, from ``name``."""
    extra = _first_pooled(first_steps, name)["seconds"] - _first_pooled(0, name)["seconds"]
    return f"{1e3 * extra / _first_pooled(0, name)['episodes']:.0f} ms"


def _trial(variant: str, case: str) -> dict:
    """A row of benchmarks/results/precision_trials.log (benchmarks/precision_trials.py)."""
    for line in (RESULTS / "precision_trials.log").read_text().splitlines()[1:]:
        parts = [p.split() for p in line.split("|")]
        if len(parts) != 5 or len(parts[0]) < 5:
            continue
        *name, at, max_f64, max_f32, max_moved = parts[0]
        if " ".join(name) == variant and at == case:
            mean_f64, mean_f32, mean_moved = map(float, parts[1])
            return dict(
                max_f64=float(max_f64), max_f32=float(max_f32), max_moved=float(max_moved),
                mean_f64=mean_f64, mean_f32=mean_f32, mean_moved=mean_moved,
                parted=int(parts[2][0]), max_at=int(parts[2][1]),
            )  # fmt: skip
    raise KeyError(f"{variant!r} {case!r} not in benchmarks/results/precision_trials.log")


def _percent_above_one(ratio: float) -> str:
    return f"{100 * (ratio - 1):.1f} %"


def _limits_model(model: str) -> dict:
    (m,) = [x for x in _json("limits_cpu.json")["models"] if x["model"] == model]
    return m


def _limits_row(model: str, planner: str) -> dict:
    (row,) = [r for r in _limits_model(model)["rows"] if r["planner"] == planner]
    return row


def _limits_split(model: str, planner: str, off_kept: bool) -> str:
    """How many of the starts whose uncompensated episode keeps (or breaks) the limits the
    planner keeps, as "k of n"."""
    off = _limits_row(model, "uncompensated")["kept"]
    kept = _limits_row(model, planner)["kept"]
    pairs = [k for k, o in zip(kept, off, strict=True) if o == off_kept]
    return f"{sum(pairs)} of {len(pairs)}"


def limits_table(data: dict, model: str) -> str:
    """benchmarks/limits.py's table of one model, as Markdown (its results' ``models``)."""
    (m,) = [x for x in data["models"] if x["model"] == model]
    lines = [
        "| planner | starts within the limits at every step | worst force / limit "
        "| steps over a limit | fallback steps | mean \\|M\\| reduction "
        "| starts above uncompensated (mean / max) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in m["rows"]:
        lines.append(
            f"| {r['planner']} | {r['starts_kept']} of {m['starts']} | "
            f"{r['worst_force_share']:.3f} | {r['steps_over']} | {r['fallback_steps']} | "
            f"{100 * r['mean_reduction']:.1f} % | "
            f"{r['above_uncompensated_mean']} / {r['above_uncompensated_max']} |"
        )
    return "\n".join(lines)


KILLED = r"SIGKILL after ([\d.]+) s"
RESUMED = r"resumed run: exit 0 after ([\d.]+) s"
# .ci/run from a fresh clone (ci_run.log): its commit, pytest's summary and /usr/bin/time's wall
CI_COMMIT = r"(?m)^# \.ci/run of ([0-9a-f]{7})"
CI_TESTS = r"(?m)^(\d+) passed"
CI_SUITE = r"(?m)^\d+ passed.* in ([\d.]+)s"
CI_WALL = r"(?m)^([\d.]+) s wall"


def _minutes(seconds: float) -> str:
    whole = round(seconds)
    return f"{whole // 60} min {whole % 60} s"


# benchmarks/step_latency.py's row without the Adam steps: its median (ms)
STEP_REFINE0 = r"(?m)^without the Adam steps \(refine\.steps 0\) +([\d.]+)"
# benchmarks/first_plan_latency.py: a first plan's row (its label in {}), the time it adds (s)
FIRST_PLAN_ADDED = r"(?m)^{} .* ([\d.]+)$"
# benchmarks/step_latency.py --alternate: median ms, p99 ms, in a scan (ms)
LATENCY_COLUMNS = {"median": 0, "p99": 1, "scan": 2}
SMALL_LOOPS_LOG = "step_latency_small_loops.log"  # step_latency.py --alternate


def _alternated_rows(small: bool) -> list[tuple[str, str, str]]:
    """step_latency.py --alternate's rows of one setting: (median, p99, in a scan), in ms."""
    label = "small loops (64 KiB)" if small else "default (1 KiB)"
    rows = re.findall(
        rf"^\d+ +{re.escape(label)} +([\d.]+) +([\d.]+) +([\d.]+)$",
        (RESULTS / SMALL_LOOPS_LOG).read_text(),
        re.M,
    )
    if not rows:
        raise KeyError(f"no {label!r} rows in benchmarks/results/{SMALL_LOOPS_LOG}")
    return rows


def _alternated(small: bool, column: int) -> float:
    """The median over rounds of one column of step_latency.py --alternate's rows."""
    return float(np.median([float(r[column]) for r in _alternated_rows(small)]))


PREDICTED_ROW = r"bending\.yaml \(predicted\)"
HEDGED_ROW = r"bending\.yaml \(predicted, hedge 2\)"
HEDGED_EVERY_ROW = r"bending\.yaml \(predicted, hedge 2, stride 1\)"
PRIOR_ROW = r"bending\.yaml \(predicted, prior\)"
GUARD_ROW = r"bending\.yaml \(predicted, sensed guard\)"
PRIOR_GUARD_ROW = r"bending\.yaml \(predicted, prior, sensed guard\)"
GUARD_RUN = r"--latency --latency-episodes \d+ --prior --sensed-guard"
"""trunk.log's latency run with ``--sensed-guard``: the guarded steps beside the others."""

RECOMMENDED = "rh_hybrid (recommended)"
PAPER = "paper (held, random)"
PLANNER_ROWS = {
    "paper": PAPER,
    "rec": RECOMMENDED,
    "sampling": "rh_sampling",
    "zoh_no_probes": "rh_hybrid, zoh, no probes",
    "horizon_1s": "rh_hybrid, horizon 1 s",
    "horizon_025s": "rh_hybrid, horizon 0.25 s",
}
"""Rows of benchmarks/planners.py that docs/planners.md quotes, by a short name."""
PLANNER_FIELDS = {
    **{
        f"ratio_{f}": (lambda v: f"{v:.3f}")
        for f in ("mean", "median", "p95", "worst", "case_1_1", "case_2_1")
    },
    "above_off_mean": lambda v: f"{100 * v:.1f} %",
    "above_off_max": lambda v: f"{100 * v:.1f} %",
    "reduction_mean_percent": lambda v: f"{v:.1f} %",
}
ANALYTIC = "srl_jax (analytic, jit)"

FIGURES: dict[str, Callable[[], str]] = {
    # benchmarks/performance.py, one CPU core (performance_cpu_1core.json)
    "perf.step_ms": lambda: f"{1e3 * _perf(ANALYTIC):.3f} ms",
    "perf.mjx_step_ms": lambda: f"{1e3 * _perf('srl_jax (mjx, jit)'):.3f} ms",
    "perf.mjx_over_analytic": lambda: f"{_perf('srl_jax (mjx, jit)') / _perf(ANALYTIC):.1f}x",
    "perf.mjx_exact_over_analytic": lambda: (
        f"{_perf('srl_jax (mjx exact, jit)') / _perf(ANALYTIC):.0f}x"
    ),
    "perf.numpy_x": lambda: f"{_perf('NumPy vectorised') / _perf(ANALYTIC):.1f}x",
    "perf.python_x": lambda: f"{_perf('Python loop') / _perf(ANALYTIC):.0f}x",
    # benchmarks/planners.py (planners.json)
    "planners.rec_median": lambda: _percent_above_one(_planner(RECOMMENDED)["ratio_median"]),
    "planners.rec_p95": lambda: _percent_above_one(_planner(RECOMMENDED)["ratio_p95"]),
    "planners.rec_worst": lambda: _percent_above_one(_planner(RECOMMENDED)["ratio_worst"]),
    "planners.rec_ms_median": lambda: f"{_planner(RECOMMENDED)['latency_median_ms']:.3f} ms",
    "planners.rec_ms_p99": lambda: f"{_planner(RECOMMENDED)['latency_p99_ms']:.3f} ms",
    "planners.paper_above_off": lambda: f"{100 * _planner(PAPER)['above_off_mean']:.1f} %",
    "planners.paper_worst": lambda: f"{_planner(PAPER)['ratio_worst']:.1f} times",
    "planners.optimum_reduction": lambda: (
        f"{_json('planners.json')['meta']['optimum_reduction_mean_percent']:.1f} %"
    ),
    **{
        f"planners.{short}.{field}": (
            lambda who=who, field=field, fmt=fmt: fmt(_planner(who)[field])
        )
        for short, who in PLANNER_ROWS.items()
        for field, fmt in PLANNER_FIELDS.items()
    },
    **{
        f"planners.{short}.above_off_max_n": lambda who=who: (
            f"{round(_planner(who)['above_off_max'] * _json('planners.json')['meta']['states'])}"
        )
        for short, who in PLANNER_ROWS.items()
    },
    # benchmarks/planners.py --two-joint (planners_two_joint.json)
    **{
        f"two_joint.{case}.{short}.{field}": (
            lambda case=case, who=who, field=field: f"{_two_joint(case, who)[field]:.3f}"
        )
        for case in ("1-1", "2-1")
        for short, who in (("paper", PAPER), ("recommended", RECOMMENDED))
        for field in ("mean", "max", "mean_off", "max_off")
    },
    **{
        f"two_joint.{case}.{short}.fallback": (
            lambda case=case, who=who: f"{_two_joint(case, who)['fallback']}"
        )
        for case in ("1-1", "2-1")
        for short, who in (("paper", PAPER), ("recommended", RECOMMENDED))
    },
    **{
        f"two_joint.{case}.lower": lambda case=case: (
            f"{100 * (1 - _two_joint(case, RECOMMENDED)['mean'] / _two_joint(case, PAPER)['mean']):.1f} %"  # noqa: E501
        )
        for case in ("1-1", "2-1")
    },
    "planners.rec_above_off_max": lambda: f"{100 * _planner(RECOMMENDED)['above_off_max']:.1f} %",
    # benchmarks/peak_guard.py (peak_guard.json)
    **{
        f"peak.{i}.{field}": lambda i=i, field=field: f"{_peak(i)[field]:.3f}"
        for i in (1, 2)
        for field in ("max_off", "max_free", "max_guard", "mean_free", "mean_guard")
    },
    **{
        f"peak.{i}.cost": lambda i=i: (
            f"{100 * (_peak(i)['mean_guard'] / _peak(i)['mean_free'] - 1):.1f} %"
        )  # noqa: E501
        for i in (1, 2)
    },
    "peak.random": lambda: f"{_json('peak_guard.json')['summary']['random']}",
    "peak.random_change_mean": lambda: (
        f"{100 * _json('peak_guard.json')['summary']['random_mean_change_mean']:.3f} %"
    ),
    "peak.random_change_max": lambda: (
        f"{100 * _json('peak_guard.json')['summary']['random_mean_change_max']:.2f} %"
    ),
    "peak.random_above_free": lambda: (
        f"{sum(r['max_free'] > r['max_off'] * (1 + 1e-9) for r in _peak_random())}"
    ),
    "peak.random_above_guard": lambda: (
        f"{sum(r['max_guard'] > r['max_off'] * (1 + 1e-9) for r in _peak_random())}"
    ),
    # benchmarks/precision_trials.py (precision_trials.log)
    **{
        f"trials.{short}.{case.replace('-', '_')}.{field}": (
            lambda v=variant, c=case, f=field: f"{_trial(v, c)[f]:.1e}"
        )
        for short, variant in (("rec", "recommended"), ("ratchet", "peak ratchet"))
        for case in ("1-1", "2-1")
        for field in ("max_f32", "max_moved", "mean_f32")
    },
    **{
        f"trials.{short}.{case.replace('-', '_')}.parted": (
            lambda v=variant, c=case: f"{_trial(v, c)['parted']}"
        )
        for short, variant in (("rec", "recommended"), ("ratchet", "peak ratchet"))
        for case in ("1-1", "2-1")
    },
    **{
        f"trials.ratchet.{case.replace('-', '_')}.mean_cost": (
            lambda c=case: (
                f"{100 * (_trial('peak ratchet', c)['mean_f64'] / _trial('recommended', c)['mean_f64'] - 1):.1f} %"  # noqa: E501
            )
        )
        for case in ("1-1", "2-1")
    },
    # benchmarks/first_plan.py (first_plan.json)
    **{
        f"first.{short}.{field}": lambda fs=fs, field=field: f"{_first_pooled(fs)[field]:.4f}"
        for short, fs in (("without", 0), ("with", 150))
        for field in ("median", "p95", "worst")
    },
    # benchmarks/first_plan.py --lbfgs-steps 60 (first_plan_lbfgs.json): one run, all three
    **{
        f"first_lbfgs.{short}.{field}": lambda fs=fs, field=field: (
            f"{_first_pooled(fs, 'first_plan_lbfgs.json')[field]:.4f}"
        )
        for short, fs in (("without", 0), ("adam", 150), ("lbfgs", "lbfgs 60"))
        for field in ("median", "p95", "worst")
    },
    "first_lbfgs.ms_per_episode": lambda: _first_plan_ms("lbfgs 60", "first_plan_lbfgs.json"),
    # benchmarks/first_plan.py --first-steps 0 --lbfgs-steps 60 --refine-steps 0
    **{
        f"first_refine0.{short}.{field}": lambda fs=fs, field=field: (
            f"{_first_pooled(fs, 'first_plan_refine0.json')[field]:.4f}"
        )
        for short, fs in (("without", 0), ("lbfgs", "lbfgs 60"))
        for field in ("median", "p95", "worst")
    },
    # ... --lbfgs-steps 30 60 --refine-steps 0 --linesearch backtracking
    **{
        f"first_bt.{short}.{field}": lambda fs=fs, field=field: (
            f"{_first_pooled(fs, 'first_plan_backtracking.json')[field]:.4f}"
        )
        for short, fs in (("without", 0), ("bt30", "lbfgs-bt 30"), ("bt60", "lbfgs-bt 60"))
        for field in ("median", "p95", "worst")
    },
    **{
        f"first_bt.{short}.ms_per_episode": lambda fs=fs: _first_plan_ms(
            fs, "first_plan_backtracking.json"
        )
        for short, fs in (("bt30", "lbfgs-bt 30"), ("bt60", "lbfgs-bt 60"))
    },
    "step.refine0.median": lambda: f"{_log('step_latency.log', STEP_REFINE0):.3f} ms",
    **{
        f"first_latency.{short}": lambda label=label: (
            f"{_log('first_plan_latency.log', FIRST_PLAN_ADDED.format(re.escape(label))):.1f} s"
        )
        for short, label in (
            ("adam", "150 Adam steps"),
            ("lbfgs", "60 L-BFGS iterations"),
            ("polish", "150 Adam, then 60 L-BFGS from the best 3"),
            ("bt30", "30 L-BFGS iterations, backtracking"),
            ("bt60", "60 L-BFGS iterations, backtracking"),
        )
    },
    # benchmarks/first_plan.py --lbfgs-steps 60 --polish-steps 60 (first_plan_polish.json)
    **{
        f"first_polish.{short}.{field}": lambda fs=fs, field=field: (
            f"{_first_pooled(fs, 'first_plan_polish.json')[field]:.4f}"
        )
        for short, fs in (
            ("without", 0),
            ("adam", 150),
            ("lbfgs", "lbfgs 60"),
            ("polish", "150+lbfgs 60"),
        )
        for field in ("median", "p95", "worst")
    },
    **{
        f"first_polish.{short}.ms_per_episode": lambda fs=fs: _first_plan_ms(
            fs, "first_plan_polish.json"
        )
        for short, fs in (("lbfgs", "lbfgs 60"), ("polish", "150+lbfgs 60"))
    },
    "first.states": lambda: f"{_first_pooled(0)['states']}",
    "first.seeds": lambda: f"{len(_json('first_plan.json')['meta']['seeds'])}",
    "first.time_ratio": lambda: (
        f"{_first_pooled(150)['seconds'] / _first_pooled(0)['seconds']:.1f} times"
    ),
    "first.ms_per_episode": lambda: _first_plan_ms(150),
    # benchmarks/step_latency.py --alternate (step_latency_small_loops.log), one CPU core
    **{
        f"latency.alternate.{kind}.{column}": lambda small=small, i=i: (
            f"{_alternated(small, i):.3f} ms"
        )
        for kind, small in (("default", False), ("small_loops", True))
        for column, i in LATENCY_COLUMNS.items()
    },
    "latency.alternate.rounds": lambda: str(len(_alternated_rows(small=True))),
    # .ci/run from a fresh clone on this 2-core machine (ci_run.log)
    "ci.commit": lambda: _log_text("ci_run.log", CI_COMMIT),
    "ci.tests": lambda: _log_text("ci_run.log", CI_TESTS),
    "ci.suite": lambda: _minutes(_log("ci_run.log", CI_SUITE)),
    "ci.total": lambda: _minutes(_log("ci_run.log", CI_WALL)),
    # benchmarks/sweep_kill_resume.py (sweep_100k_*.log) and performance.py on the H100
    "sweep100k.cpu_killed": lambda: f"{_log('sweep_100k_cpu.log', KILLED):.0f} s",
    "sweep100k.cpu_resumed": lambda: f"{_log('sweep_100k_cpu.log', RESUMED) / 60:.0f} min",
    "sweep100k.h100_killed": lambda: f"{_log('sweep_100k_h100.log', KILLED):.0f} s",
    "sweep100k.h100_resumed": lambda: f"{_log('sweep_100k_h100.log', RESUMED):.0f} s",
    "perf.h100_best_eps": lambda: (
        f"{_json('performance_h100.json')['meta']['best_episodes_per_s']:,.0f}"
    ),
    # benchmarks/limits.py (limits_cpu.json)
    **{
        f"limits.{model}": lambda model=model: limits_table(_json("limits_cpu.json"), model)
        for model in ("two_joint", "backpack", "backpack_tool")
    },
    **{
        f"limits.{model}.{field}": lambda model=model, field=field: str(_limits_model(model)[field])
        for model in ("two_joint", "backpack", "backpack_tool")
        for field in ("starts", "possible")
    },
    **{
        f"limits.{model}.{planner}.{'off_kept' if ok else 'off_over'}": (
            lambda model=model, planner=planner, ok=ok: _limits_split(model, planner, ok)
        )
        for model, planners in (
            ("two_joint", ("recommended",)),
            ("backpack_tool", ("recommended", "held")),
        )
        for planner in planners
        for ok in (True, False)
    },
    "limits.backpack_tool.recommended.kept": lambda: (
        f"{_limits_row('backpack_tool', 'recommended')['starts_kept']} of "
        f"{_limits_model('backpack_tool')['starts']}"
    ),
    "limits.two_joint.held_over": lambda: str(
        _limits_model("two_joint")["starts"] - _limits_row("two_joint", "held")["starts_kept"]
    ),
    "limits.two_joint.held_worst": lambda: (
        f"{_limits_row('two_joint', 'held')['worst_force_share']:.1f}x"
    ),
    # benchmarks/scaling.py (scaling_cpu.json)
    "scaling.episodes": lambda: f"{_json('scaling_cpu.json')['episodes']:,}",
    # benchmarks/loads.py (loads.json): random payloads and forces, issue 29
    "loads.episodes": lambda: f"{_json('loads.json')['meta']['episodes']:,}",
    "loads.optimum_episodes": lambda: f"{_json('loads.json')['known']['optimum_episodes']:,}",
    **{
        f"loads.{known}.{field}": (
            lambda known=known, field=field: str(_json("loads.json")[known][field])
        )
        for known in ("known", "unknown")
        for field in ("above_max", "above_mean")
    },
    **{
        f"loads.{known}.{field}": (
            lambda known=known, field=field: f"{_json('loads.json')[known][field]:.3f}"
        )
        for known in ("known", "unknown")
        for field in (
            "worst_max_ratio",
            "worst_mean_ratio",
            "median_ratio",
            "p95_ratio",
            "worst_ratio",
        )
    },
    **{
        f"loads.{known}.{field}": (
            lambda known=known, field=field: f"{100 * _json('loads.json')[known][field]:.1f} %"
        )
        for known in ("known", "unknown")
        for field in (
            "median_mean_reduction",
            "median_max_reduction",
            "median_mean_reduction_on_those",
            "optimum_median_mean_reduction",
        )
    },
    **{
        f"trunk.{name}.{field}": (
            lambda run=run, field=field, form=form: form(_json("trunk.json")["summary"][run][field])
        )
        for name, run in (
            ("predicted", "predicted"),
            ("hedge", "predicted, hedge 2"),
            ("hedge_every", "predicted, hedge 2, stride 1"),
            ("prior", "predicted, prior"),
            ("guard", "predicted, sensed guard"),
            ("prior_guard", "predicted, prior, sensed guard"),
        )
        for field, form in (
            ("above_uncompensated_mean", str),
            ("above_uncompensated_max", str),
            ("within_5_percent", str),
            ("p95_ratio_to_oracle", lambda x: f"{x:.2f}"),
            ("worst_ratio_to_oracle", lambda x: f"{x:.2f}"),
            ("median_mean_reduction", lambda x: f"{100 * x:.1f} %"),
        )
    },
    **{
        f"trunk.hedge.above_bend.{field}": lambda field=field: _hedged_above()[field]
        for field in ("bend", "mean", "off", "percent")
    },
    "trunk.latency.predicted": lambda: f"{_step_ms(HEDGE_RUN, PREDICTED_ROW):.2f}",
    "trunk.latency.hedge": lambda: f"{_step_ms(HEDGE_RUN, HEDGED_ROW):.1f}",
    "trunk.latency.ratio": lambda: (
        f"{_step_ms(HEDGE_RUN, HEDGED_ROW) / _step_ms(HEDGE_RUN, PREDICTED_ROW):.1f}"
    ),
    "trunk.latency.hedge_every": lambda: f"{_step_ms(HEDGE_RUN, HEDGED_EVERY_ROW):.1f}",
    "trunk.latency.prior": lambda: f"{_step_ms(HEDGE_RUN, PRIOR_ROW):.2f}",
    "trunk.latency.before.predicted": lambda: f"{_step_ms(BEFORE_RUN, PREDICTED_ROW):.2f}",
    "trunk.latency.before.hedge": lambda: f"{_step_ms(BEFORE_RUN, HEDGED_ROW):.2f}",
    "trunk.latency.before.prior": lambda: f"{_step_ms(BEFORE_RUN, PRIOR_ROW):.2f}",
    **{
        f"trunk.latency.guard.{name}": lambda row=row: f"{_step_ms(GUARD_RUN, row):.2f}"
        for name, row in (
            ("predicted", PREDICTED_ROW),
            ("prior", PRIOR_ROW),
            ("guard", GUARD_ROW),
            ("prior_guard", PRIOR_GUARD_ROW),
        )
    },
    "kernels.prior_added": lambda: str(
        _kernels(False, "predicted, prior") - _kernels(False, "predicted")
    ),
    "kernels.before.predicted": lambda: str(_kernels(True, "predicted")),
    "kernels.before.prior_added": lambda: str(
        _kernels(True, "predicted, prior") - _kernels(True, "predicted")
    ),
    "trunk.shared.bends": lambda: str(len(_json("trunk.json")["shared_prefix"])),
    "trunk.shared.kept": lambda: str(
        sum(r["least_max"] <= 1.05 for r in _json("trunk.json")["shared_prefix"])
    ),
    "trunk.shared.kept_by_mean": lambda: str(
        sum(max(r["ratio"]) <= 1.05 for r in _json("trunk.json")["shared_prefix"])
    ),
    "trunk.shared.least_highest": lambda: (
        f"{max(r['least_max'] for r in _json('trunk.json')['shared_prefix']):.4f}"
    ),
    "trunk.shared.least_below_mean": lambda: str(
        sum(r["least_max"] < r["bound"] for r in _json("trunk.json")["shared_prefix"])
    ),
    "trunk.shared.lowest": lambda: (
        f"{min(r['bound'] for r in _json('trunk.json')['shared_prefix']):.3f}"
    ),
    "trunk.shared.highest": lambda: (
        f"{max(r['bound'] for r in _json('trunk.json')['shared_prefix']):.3f}"
    ),
}


HEDGE_RUN = r"--latency --latency-episodes \d+ --hedge 2[^\n]*"
"""trunk.log's first latency run with ``--hedge 2`` (whatever flags follow): the hedged
configs' steps (``--prior``'s too) in one run with the unhedged ones."""
BEFORE_RUN = r"at bdf1972[^\n]*\n# python benchmarks/trunk\.py --latency[^\n]*"
"""The same latency run on a checkout of bdf1972, before each future's rows were slices
(``srl_jax.task.task.RowBlocks``)."""


def _step_ms(run: str, row: str) -> float:
    """A row's median step (ms) in trunk.log's first latency run whose header matches ``run``."""
    return _log("trunk.log", r"(?s)" + run + r"\n.*?\n" + row + r"\s+([\d.]+)")


def _kernels(before: bool, row: str) -> int:
    """A config's kernels per step outside the filter's loop in step_kernels.log: this
    checkout's run (the first), or bdf1972's (``before``)."""
    at = r"bdf1972\)" if before else r"[^)]*\)"
    pattern = r"(?s)srl_jax at " + at + r".*?\n" + re.escape(row) + r" +(\d+)"
    return int(_log("step_kernels.log", pattern))


def _hedged_above() -> dict:
    """The first bend that ends above no compensation in mean |M| with ``hedge: 2``."""
    for i, row in enumerate(_json("trunk.json")["rows"]):
        mean, off = row["predicted, hedge 2"]["mean"], row["known"]["mean_off"]
        if mean > off * (1 + 1e-9):
            percent = f"{100 * (mean / off - 1):.1f} %"
            return dict(bend=str(i), mean=f"{mean:.2f}", off=f"{off:.2f}", percent=percent)
    raise KeyError("no hedged bend above no compensation in trunk.json")


def _log_block(file: str, first: int, last: int) -> str:
    lines = (ROOT / file).read_text().splitlines()[first - 1 : last]
    return "```\n" + "\n".join(lines) + "\n```\n"


def render(text: str, where: str = "") -> tuple[str, list[str]]:
    """``text`` with every figure and log block rendered; and a line per one that changed."""
    changed = []

    def figure(match: re.Match) -> str:
        name = match["name"]
        if name not in FIGURES:
            raise KeyError(f"{where}: figure {name!r} is not in benchmarks/render_docs.py")
        value = FIGURES[name]()
        if value != match["text"]:
            changed.append(f"{where}: {name}: the doc says {match['text']!r}, results {value!r}")
        return f"<!-- fig {name} -->{value}<!-- /fig -->"

    def log(match: re.Match) -> str:
        block = _log_block(match["file"], int(match["first"]), int(match["last"]))
        if block != match["text"]:
            changed.append(f"{where}: the block of {match['file']} differs from the log")
        head = f"<!-- log {match['file']} {match['first']}-{match['last']} -->\n"
        return head + block + "<!-- /log -->"

    text = _FIG.sub(figure, text)
    return _LOG.sub(log, text), changed


def count(text: str) -> int:
    """How many figures and log blocks ``text`` holds."""
    return len(_FIG.findall(text)) + len(_LOG.findall(text))


def check() -> list[str]:
    """Every figure of the docs that disagrees with its results file (empty: none)."""
    out = []
    for doc in DOCS:
        out += render((ROOT / doc).read_text(), doc)[1]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report disagreements")
    args = parser.parse_args()
    if args.check:
        problems = check()
        print("\n".join(problems) or "every figure agrees with its results file")
        return 1 if problems else 0
    for doc in DOCS:
        path = ROOT / doc
        text, changed = render(path.read_text(), doc)
        if changed:
            path.write_text(text)
            print("\n".join(changed))
    return 0


if __name__ == "__main__":
    sys.exit(main())

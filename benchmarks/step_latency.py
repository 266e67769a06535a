"""What one control step of the recommended planner spends its time on, on one CPU core.

    python benchmarks/step_latency.py [--episodes 3]
        # output: benchmarks/results/step_latency.log
    python benchmarks/step_latency.py --alternate 5
        # output: benchmarks/results/step_latency_small_loops.log

The recommended planner (``configs/recommended.yaml``) is timed step by step as
``benchmarks/planners.py`` times it (:func:`planners.latency`: every step of a few random
episodes, one jitted call each, pinned to one core), and again with one part taken out at a
time (the projected Adam steps, ``refine.steps: 0``; the peak guard; the probe plans; all
but three candidates) and with the peak ratchet added. The full planner is timed first and
last, so that drift on a shared machine shows. Each variant's difference from the full
step's median (the mean of the two) is printed: what a part costs is minus that. Each step
is one jitted call from Python; 'in a scan' runs the same episodes' steps in one compiled
call each (``lax.scan``, the median over the episodes), the step's compute without the
per-call dispatch. The issue 27 target is a median of 1 ms and a 99th percentile of 2 ms.

``--alternate N`` instead times the recommended step in N rounds of two fresh child
processes, with XLA's default loops and with ``XLA_FLAGS`` set to :data:`SMALL_LOOPS`:
XLA:CPU then compiles every while loop that touches under 64 KiB an iteration (the safety
filter's period loop over the plans) as one function, instead of running each of its
operations as a separate thunk (XLA's default threshold is 1 KiB). It is a deployment
setting, not srl_jax's default: it changes results at round-off (in float64,
``benchmarks/results_fingerprint.py`` keeps 41 of its 60 arrays bit-identical; see
docs/planners.md).
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__":  # pinned before JAX starts (it sizes its thread pool)
    os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:1])

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import platform  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import planners  # noqa: E402

VARIANTS = {
    "recommended": {},
    "without the Adam steps (refine.steps 0)": dict(refine_steps=0),
    "without the peak guard": dict(peak_guard=False),
    "without the probe plans": dict(probe_fraction=0.0),
    "3 candidates instead of 8": dict(n_candidates=3),
    "with the peak ratchet": dict(peak_ratchet=True),
    "recommended (again)": {},
}

#: XLA:CPU compiles a while loop that touches fewer bytes an iteration than this as one
#: function (``SmallWhileLoopHoistingPass``; XLA's default is 1024).
SMALL_LOOPS = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=65536"


def alternate(pairs: int, episodes: int) -> None:
    """The recommended step with XLA's default loops and with :data:`SMALL_LOOPS`, in turn.

    Each of ``pairs`` rounds times both in fresh child processes
    (:func:`planners.latency_in_child`), one after the other, so that drift on a shared
    machine falls on both alike.
    """
    print(f"one core, jax {jax.__version__} on {platform.node()}, {episodes} episodes a child")
    print(f"{'round':<6} {'XLA loops':<20} {'median ms':>9} {'p99 ms':>8} {'in a scan':>10}")
    for k in range(pairs):
        for flags, label in (("", "default (1 KiB)"), (SMALL_LOOPS, "small loops (64 KiB)")):
            timed = planners.latency_in_child(
                planners.RECOMMENDED, episodes, in_a_scan=True, xla_flags=flags
            )
            print(
                f"{k + 1:<6} {label:<20} {timed['median_ms']:9.3f} {timed['p99_ms']:8.3f} "
                f"{timed['scan_ms']:10.3f}",
                flush=True,
            )
    print(f"small loops: XLA_FLAGS={SMALL_LOOPS}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument(
        "--alternate",
        type=int,
        default=0,
        metavar="N",
        help="instead: N rounds of the recommended step with XLA's default loops and with "
        "SMALL_LOOPS, each in a child process (benchmarks/results/step_latency_small_loops.log)",
    )
    args = parser.parse_args()
    if args.alternate:
        alternate(args.alternate, args.episodes)
        return
    compared = planners.planners
    print(f"one core, jax {jax.__version__} on {platform.node()}, {args.episodes} episodes each")
    print(f"{'planner':<42} {'median ms':>9} {'p99 ms':>8} {'in a scan':>10}")
    medians = {}
    for name, change in VARIANTS.items():
        planners.planners = lambda a, b, change=change: {
            planners.RECOMMENDED: dataclasses.replace(
                compared(a, b)[planners.RECOMMENDED], **change
            )
        }
        timed = planners.latency(planners.RECOMMENDED, args.episodes, in_a_scan=True)
        medians[name] = timed["median_ms"]
        print(
            f"{name:<42} {timed['median_ms']:9.3f} {timed['p99_ms']:8.3f} {timed['scan_ms']:10.3f}",
            flush=True,
        )
    full = 0.5 * (medians["recommended"] + medians["recommended (again)"])
    for name in list(VARIANTS)[1:-1]:
        print(f"  {name!r}: {medians[name] - full:+.3f} ms against the recommended step")


if __name__ == "__main__":
    main()

"""The suite's long checks, left out of the default run (issue 30, "the suite's time").

    python benchmarks/slow_tests.py   # output: benchmarks/results/slow_tests.log

Runs ``pytest -m slow`` (the tests marked ``@pytest.mark.slow``: whole MJX episodes of the
14-joint backpack with a tool and of the two-joint model compiled and run, the MJX planner
in float32 from random starts, sweeps killed and resumed (one process and several), the
loads' prediction on the MJX backend, the bend's and the population's sweep axes, the
objectives' optima, the first plans, a user's MJCF on a moving trunk, a hedged window's
cost and the shared-prefix bound; docs/reliability.md,
"The suite's time", lists them) with two workers,
as the default run does, and writes its summary and every test's duration to the log.
The default run (the README's test command, ``.ci/run``) leaves them out: together they
took about a third of its time. They are checks like the others: a failure here is a bug.
"""

from __future__ import annotations

import datetime
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "benchmarks" / "results" / "slow_tests.log"


def main() -> int:
    command = [sys.executable, "-m", "pytest", "-m", "slow", "-q", "-n", "2",
               "-p", "no:cacheprovider", "--durations=0"]  # fmt: skip
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    start = time.perf_counter()
    proc = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    lines = [
        "# python benchmarks/slow_tests.py",
        f"# pytest -m slow -n 2 at {commit} ({datetime.date.today()}, {platform.node()}, "
        f"{platform.processor() or platform.machine()}): exit {proc.returncode}, "
        f"{seconds:.0f} s",
    ]
    keep = [
        line
        for line in proc.stdout.splitlines()
        if line.strip() and not line.startswith(("....", "[gw", "bringing up", "  "))
    ]
    LOG.write_text("\n".join(lines + keep) + "\n")
    print("\n".join(lines + keep[-20:]))
    return proc.returncode


if __name__ == "__main__":
    raise SystemExit(main())

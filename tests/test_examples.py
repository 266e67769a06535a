"""The example of another planner driving the layer runs, and the layer lowers |M| there."""

import re
import subprocess
import sys

from conftest import ROOT


def test_reaching_planner_example():
    run = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "reaching_planner.py")],
        capture_output=True,
        text=True,
        check=False,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    before, after = map(float, re.search(r"mean \|M\| ([\d.]+) -> ([\d.]+)", run.stdout).groups())
    assert after < 0.9 * before
    assert "online: final angles" in run.stdout

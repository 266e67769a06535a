"""The documentation site builds, strictly (broken links or docstrings fail)."""

import subprocess
import sys

from conftest import ROOT


def test_mkdocs_builds_strict(tmp_path):
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert (tmp_path / "api" / "index.html").exists()
    assert "moment_about_t10" in (tmp_path / "api" / "index.html").read_text()

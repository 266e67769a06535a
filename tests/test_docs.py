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


def _render_docs():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "render_docs", ROOT / "benchmarks" / "render_docs.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_figures_agree_with_their_results_files():
    # Every figure the docs mark (benchmarks/render_docs.py) is what its committed results
    # file gives; the flagged figures of issue 30 among them.
    render = _render_docs()
    assert render.check() == []
    marked = {doc: render.count((ROOT / doc).read_text()) for doc in render.DOCS}
    assert marked["README.md"] >= 9 and marked["docs/planners.md"] >= 20
    assert marked["docs/performance.md"] >= 3 and marked["docs/scaling.md"] >= 1


def test_a_wrong_figure_is_caught():
    render = _render_docs()
    text = "<!-- fig perf.step_ms -->0.13 ms<!-- /fig -->"  # a typed figure, out of date
    fixed, changed = render.render(text, "x.md")
    assert changed and "0.13 ms" in changed[0] and render.FIGURES["perf.step_ms"]() in fixed
    block = render.render(
        "<!-- log benchmarks/results/planners.log 28-28 -->\n```\nx\n```\n<!-- /log -->", "x.md"
    )[1]
    assert block == ["x.md: the block of benchmarks/results/planners.log differs from the log"]

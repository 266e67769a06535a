"""The README's tables are what this machine computes, to the precision they hold across CPUs.

XLA compiles for the instruction set it finds (SSE4.2 without fused multiply-add, AVX2 and
AVX-512 with it), so the last bits of every float differ between machines, and a sampled
planner can amplify them. Each README table states the relative tolerance its figures hold
to across instruction sets (measured by ``benchmarks/isa_reproducibility.py``); the guards
below check exactly that tolerance, here and once more in a fresh process compiled for
another instruction set, so that a figure that depends on the CPU fails on the developers'
own machine first.
"""

import json
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

TABLES = ("paper", "recommended")
CONFIG_OF = {name: ROOT / "configs" / f"{name}.yaml" for name in TABLES}
# A printed figure has three decimals: half a unit of the last is its own rounding.
HALF_DIGIT = 5e-4


def readme_table(name: str) -> tuple[dict[str, tuple[float, float]], str, float]:
    """The README table of ``srl-jax paper --config configs/NAME.yaml``: its rows (case ->
    max, mean |M|), the dtype it names and the tolerance its sentence states."""
    text = (ROOT / "README.md").read_text()
    head = f"`srl-jax paper --config configs/{name}.yaml --out out/{name}` (seed 0, "
    after = text.split(head)[1]
    dtype = re.match(r"(float32|float64)\b", after).group(1)
    table, rest = after.split("```")[1], after.split("```")[2]
    rows = re.findall(r"^(\d-\d)\s+([\d.]+)\s+([\d.]+)\s", table, re.MULTILINE)
    stated = re.search(r"hold to ([0-9.e-]+) relative", rest.split("\n\n")[1])
    assert len(rows) == 4 and stated, f"README: the {name} table or its tolerance sentence"
    return {c: (float(a), float(b)) for c, a, b in rows}, dtype, float(stated.group(1))


def computed(name: str, dtype: str) -> dict[str, tuple[float, float]]:
    """Max and mean |M| of every case at 10 %BM, as ``srl-jax paper`` computes them."""
    import jax
    import jax.numpy as jnp

    import srl_jax

    config = srl_jax.load_config(CONFIG_OF[name])
    with jax.enable_x64(dtype == "float64"):
        study = srl_jax.paper_study(
            srl_jax.replace(config, mass_sweep_percent_bm=[10.0]),
            seed=0,
            dtype=jnp.dtype(dtype),
            progress=False,
        )
    metrics = study["metrics"][10.0]
    return {c: (m["max_moment_nm"], m["mean_moment_nm"]) for c, m in metrics.items()}


def off_by(printed: dict, got: dict, tolerance: float) -> list[str]:
    """The figures further from the printed ones than the stated tolerance allows."""
    bad = []
    for case, pair in printed.items():
        for label, want, have in zip(("max", "mean"), pair, got[case], strict=True):
            if abs(have - want) > HALF_DIGIT + tolerance * abs(want):
                bad.append(f"{case} {label} |M|: README {want:.3f}, computed {have:.7f}")
    return bad


@pytest.mark.parametrize("name", TABLES)
def test_readme_table_is_what_this_machine_computes(name):
    printed, dtype, tolerance = readme_table(name)
    assert dtype == "float64"  # the main job's default precision (srl-jax paper --help)
    assert not off_by(printed, computed(name, dtype), tolerance)


def test_readme_tolerances_are_the_measured_ones():
    # Each stated tolerance covers what benchmarks/isa_reproducibility.py measured at the
    # table's mass, and is no looser than ten times that (and 1e-9): a guard, not a blanket.
    # Every committed measurement counts, across machines too (this project's AMD EPYC with
    # jax 0.10.2; the device machine's Intel Xeon with AVX-512 and jax 0.11.2).
    files = sorted((ROOT / "benchmarks/results").glob("isa_reproducibility*.json"))
    assert len(files) >= 2
    measured = [json.loads(path.read_text()) for path in files]
    for name in TABLES:
        printed, dtype, tolerance = readme_table(name)
        runs = [run for m in measured for run in m["runs"][f"{name}/{dtype}"].values()]
        worst = 0.0
        for case in printed:
            for i in (0, 1):
                values = [run[f"10/{case}"][i] for run in runs]
                worst = max(worst, (max(values) - min(values)) / min(values))
        assert worst <= tolerance <= max(10 * worst, 1e-9), (name, worst, tolerance)


def _other_isa() -> str | None:
    """An instruction set to compile for that differs from the native one: SSE4.2 (no fused
    multiply-add) where the CPU has AVX2 or more; None off x86-64 or on an SSE4.2-only CPU."""
    if platform.machine() not in ("x86_64", "AMD64"):
        return None
    flags = ""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        flags = next((x for x in cpuinfo.read_text().splitlines() if x.startswith("flags")), "")
    return "SSE4_2" if " avx2" in flags else None


# The tests to repeat under another instruction set: the README tables and the precision
# guards (float32 against float64).
REPEATED = (
    "tests/test_reproducibility.py::test_readme_table_is_what_this_machine_computes",
    "tests/test_layer.py::test_float32_and_float64_agree_on_the_paper_cases",
    "tests/test_receding.py::test_recommended_float32_agrees_with_float64_on_every_shipped_case",
)


@pytest.mark.skipif(
    os.environ.get("XLA_FLAGS", "").find("xla_cpu_max_isa") >= 0 or _other_isa() is None,
    reason="already under a forced instruction set, or no other one to compile for here",
)
def test_readme_tables_and_precision_hold_under_another_instruction_set():
    env = dict(os.environ, XLA_FLAGS=f"--xla_cpu_max_isa={_other_isa()}")
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:xdist"]
        + list(REPEATED),
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
        check=False,
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert f"{len(REPEATED) + 1} passed" in run.stdout  # the table test runs per config

"""The main job end to end: ``srl-jax paper`` writes what SPEC section 7 asks for."""

import json
import subprocess
import sys

import xarray as xr
from conftest import PAPER


def test_paper_command_end_to_end(tmp_path):
    out = tmp_path / "paper"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "srl_jax.cli",
            "paper",
            "--config",
            str(PAPER),
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        check=False,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    assert "case" in run.stdout and "2-1" in run.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["metrics"]) == {"5", "10", "15", "20"}
    for pct, cases in summary["metrics"].items():
        for on in ("1-1", "2-1"):
            m = cases[on]
            assert m["steps_outside_band"] == 0, (pct, on)
            assert m["reduction_max_percent"] > 0 and m["reduction_mean_percent"] > 0, (pct, on)
            assert max(m["max_deviation_deg"].values()) <= 20.0 + 1e-3
            assert set(m["max_deviation_deg"]) == {"1", "3", "4"}
        for off in ("1-2", "2-2"):
            assert cases[off]["reduction_max_percent"] == 0.0
    ten = summary["metrics"]["10"]["2-2"]
    assert abs(ten["max_moment_nm_per_kg"] * 84.6 - ten["max_moment_nm"]) < 1e-9
    ds = xr.open_dataset(out / "timeseries.nc", engine="h5netcdf")
    assert ds["moment_norm"].shape == (4, 4, 250)
    assert list(ds["case"].values) == ["1-1", "1-2", "2-1", "2-2"]
    assert (
        float(ds["moment_norm"].sel(mass_percent_bm=10, case="2-2").max()) == (ten["max_moment_nm"])
    )
    ds.close()
    for name in ("fig2a_max_mean.png", "fig2b_profile.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_help():
    run = subprocess.run(
        [sys.executable, "-m", "srl_jax.cli", "--help"], capture_output=True, text=True, check=False
    )
    assert run.returncode == 0 and "paper" in run.stdout
    run = subprocess.run(
        [sys.executable, "-m", "srl_jax.cli", "nonsense"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2

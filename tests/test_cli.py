"""The main job end to end: ``srl-jax paper`` writes what SPEC section 7 asks for."""

import json
import subprocess
import sys

import pytest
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


def _cli(*args):
    from srl_jax import cli

    return cli.main([str(a) for a in args])


def _numbers(line):
    import re

    return [float(x) for x in re.findall(r"(-?\d+\.\d+) (?:N m|deg)", line)]


def test_simulate_command_prints_what_simulate_gives(capsys):
    import jax.numpy as jnp
    import numpy as np

    import srl_jax

    assert _cli("simulate", "--config", PAPER, "--case", "2-1", "--seed", 3) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("case 2-1: max |M|")
    # The printing commands compute in float64 unless told otherwise.
    result = srl_jax.simulate(srl_jax.load_config(PAPER), "2-1", seed=3, dtype=jnp.float64)
    norm = np.asarray(result.moment_norm, float)
    dev = np.degrees(np.abs(np.asarray(result.theta - result.theta_nominal, float)).max())
    np.testing.assert_allclose(_numbers(line), [norm.max(), norm.mean(), dev], atol=5e-4)
    assert line.endswith(f"fallback steps {int(np.asarray(result.fallback).sum())}")


@pytest.mark.slow
def test_optimum_command_reports_the_optimum_below_the_online_layer(tmp_path, capsys):
    import yaml

    data = yaml.safe_load(PAPER.read_text())
    data["planner"].update(n_steps=60, n_candidates=256)
    config = tmp_path / "short.yaml"
    config.write_text(yaml.safe_dump(data))
    assert _cli("optimum", "--config", config, "--case", "2-1") == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("case 2-1, offline optimum (mean |M|)")
    assert lines[1].startswith("case 2-1, online layer (seed 0)")
    best, online = _numbers(lines[0]), _numbers(lines[1])
    assert best[1] <= online[1] + 1e-3  # mean |M|
    assert best[2] <= 20.0 + 1e-3 and online[2] <= 20.0 + 1e-3  # deviations in the band


def test_render_command_writes_fig1_and_the_episode_gif(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "render"
    code = _cli(
        "render",
        "--config",
        PAPER,
        "--out",
        out,
        "--episode",
        "2-1",
        "--width",
        96,
        "--height",
        72,
    )
    assert code == 0
    assert "wrote" in capsys.readouterr().out
    gif = Image.open(out / "episode.gif")
    assert gif.n_frames == 50  # 250 steps, every 5th
    first, last = (gif.seek(0), gif.convert("L").copy())[1], (gif.seek(49), gif.convert("L"))[1]
    import numpy as np

    assert np.abs(np.asarray(first, int) - np.asarray(last, int)).mean() > 0.5  # limbs moved
    pngs = list(out.glob("*.png"))
    assert len(pngs) == 1 and pngs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

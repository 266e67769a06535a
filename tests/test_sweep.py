"""Sweeps: resumable after a kill, independent of chunking and device count, validated."""

import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr
import yaml
from conftest import PAPER
from helpers import kill_at_chunk

import srl_jax
from srl_jax.app.sweep_inputs import episode_keys
from srl_jax.app.sweep_spec import load_sweep
from srl_jax.app.sweeps import run_sweep, sweep
from srl_jax.core.checks import InputError
from srl_jax.setup.config import ConfigError

METRICS = [
    "max_moment_nm",
    "mean_moment_nm",
    "max_moment_off_nm",
    "mean_moment_off_nm",
    "max_deviation_deg",
    "steps_outside_band",
    "fallback_steps",
]


def _spec(tmp_path, config, **extra):
    spec = dict(
        config=str(config),
        mode="random",
        episodes=40,
        seed=3,
        chunk_size=8,
        batch=4,
        axes={
            "theta0_deg.1": {"low": -40, "high": 40},
            "omega0_deg_s.4": {"low": -10, "high": 10},
            "mass_percent_bm": {"values": [5, 10, 20]},
            "body_percentile": {"values": [5, 50, 95]},
        },
    )
    spec.update(extra)
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def test_chunk_size_does_not_change_results(tmp_path, small_config):
    spec, config = load_sweep(_spec(tmp_path, small_config))
    a = sweep(config, spec)
    b = sweep(config, spec.model_copy(update={"chunk_size": 13}))
    for name in METRICS + ["theta0_deg_1", "mass_percent_bm"]:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    assert a.sizes["episode"] == 40
    assert int(a.steps_outside_band.sum()) == 0
    assert set(np.unique(a.body_percentile.values)) <= {5.0, 50.0, 95.0}


def test_sweep_rows_equal_simulate(small_config):
    # Rows of a random sweep over every kind of axis, each rerun with simulate() at that
    # row's mass, percentile, angles, rates, band and seed, the layer on (and off for the
    # twin): the same max and mean |M|, deviation and fallbacks.
    config = srl_jax.load_config(small_config)
    spec = dict(
        mode="random",
        episodes=12,
        seed=5,
        chunk_size=12,
        batch=4,
        axes={
            "theta0_deg.1": {"low": -40, "high": 40},
            "omega0_deg_s.3": {"low": -15, "high": 15},
            "mass_percent_bm": {"low": 5, "high": 20},
            "body_percentile": {"values": [5, 50, 95]},
            "delta_max_deg": {"values": [10, 20]},
            "seed": {"values": [0, 3, 11]},
        },
    )
    ds = sweep(config, spec)
    for i in (0, 5, 11):
        row = ds.isel(episode=i)
        changes = {f"limbs.{n}.mass_percent_bm": float(row.mass_percent_bm) for n in "1234"}
        changes |= {
            "human.percentile": int(row.body_percentile),
            "planner.delta_max_deg": float(row.delta_max_deg),
        }
        cfg = srl_jax.replace(config, changes)
        theta0 = np.radians([float(row.theta0_deg_1), 0.0, 0.0])
        omega0 = np.radians([0.0, float(row.omega0_deg_s_3), 0.0])
        key = episode_keys(5, int(row.seed), i)
        on = srl_jax.simulate(cfg, theta0=theta0, omega0=omega0, key=key)
        off = srl_jax.simulate(cfg, theta0=theta0, omega0=omega0, compensate=False)
        norm, norm_off = np.asarray(on.moment_norm), np.asarray(off.moment_norm)
        np.testing.assert_allclose(float(row.max_moment_nm), norm.max(), rtol=1e-9)
        np.testing.assert_allclose(float(row.mean_moment_nm), norm.mean(), rtol=1e-9)
        np.testing.assert_allclose(float(row.max_moment_off_nm), norm_off.max(), rtol=1e-9)
        np.testing.assert_allclose(float(row.mean_moment_off_nm), norm_off.mean(), rtol=1e-9)
        dev = np.degrees(np.abs(np.asarray(on.theta - on.theta_nominal))[:, [0, 2, 3]].max())
        np.testing.assert_allclose(float(row.max_deviation_deg), dev, rtol=1e-9)
        assert int(row.fallback_steps) == int(np.asarray(on.fallback).sum())
    assert len(set(ds.mass_percent_bm.values[[0, 5, 11]])) == 3  # the rows really differ


def test_devices_do_not_change_results(tmp_path):
    # float32 (the CLI's default) over the paper's full 250 steps, where an earlier
    # closed-form reference (a cumulative sum) rounded differently on 2 and 4 devices: 1
    # device and 4, chunks of 8 and 12, the same file to the bit.
    data = yaml.safe_load(PAPER.read_text())
    data["planner"].update(n_candidates=64)
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(data))
    spec_path = _spec(tmp_path, tmp_path / "c.yaml", episodes=24, batch=4)
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    for devices, chunk in ((1, 8), (4, 12)):
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
        args = ["sweep", str(spec_path), "--out", str(tmp_path / f"d{devices}"), "--quiet"]
        args += ["--chunk-size", str(chunk)]
        code = (
            f"import sys, jax; assert len(jax.devices()) == {devices}, jax.devices(); "
            "from srl_jax.cli import main; sys.exit(main(sys.argv[1:]))"
        )
        run = subprocess.run(
            [sys.executable, "-c", code, *args],
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        assert run.returncode == 0, run.stderr[-2000:]
    one, four = (
        xr.load_dataset(tmp_path / f"d{d}" / "results.nc", engine="h5netcdf") for d in (1, 4)
    )
    assert one.identical(four), [v for v in one.data_vars if not one[v].equals(four[v])]


@pytest.mark.slow
def test_killed_sweep_resumes_exactly(tmp_path, small_config):
    # Deterministic: the sweep process SIGKILLs itself in the middle of writing its 4th
    # chunk (a partial temporary file on disk, 3 chunks complete), wherever the timing is.
    spec_path = _spec(tmp_path, small_config, episodes=96, chunk_size=8)
    out = tmp_path / "killed"
    args = ["sweep", str(spec_path), "--out", str(out), "--quiet"]
    cmd = [sys.executable, "-m", "srl_jax.cli", *args]
    proc = subprocess.run(
        [sys.executable, "-c", kill_at_chunk(4), *args],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    chunks = out / "chunks"
    written = sorted(chunks.glob("chunk_*.nc"))
    assert [p.name for p in written] == [f"chunk_{k:06d}.nc" for k in range(3)]
    assert len(list(chunks.glob(".chunk_000003.nc.*.tmp"))) == 1  # the half-written one
    for path in written:  # every chunk file that exists is complete
        assert xr.load_dataset(path, engine="h5netcdf").sizes["episode"] == 8
    assert not (out / "results.nc").exists()
    rerun = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    resumed = xr.load_dataset(out / "results.nc", engine="h5netcdf")
    clean_cmd = cmd[:-2] + [str(tmp_path / "clean"), "--quiet"]
    assert subprocess.run(clean_cmd, capture_output=True, check=False).returncode == 0
    clean = xr.load_dataset(tmp_path / "clean" / "results.nc", engine="h5netcdf")
    np.testing.assert_array_equal(resumed.episode.values, np.arange(96))
    for name in METRICS:
        np.testing.assert_array_equal(resumed[name].values, clean[name].values, err_msg=name)
    assert not list(chunks.glob(".*.tmp"))


def test_resuming_another_sweep_is_refused(tmp_path, small_config):
    spec, config = load_sweep(_spec(tmp_path, small_config, episodes=8))
    run_sweep(spec, config, tmp_path / "out", progress=False)
    other = spec.model_copy(update={"seed": 4})
    with pytest.raises(InputError, match="holds another sweep .* they differ in seed"):
        run_sweep(other, config, tmp_path / "out", progress=False)
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["fingerprint"] == (
        spec.fingerprint()
    )


@pytest.mark.parametrize(
    ("change", "expect"),
    [
        ({"axes": {"theta0_deg.2": {"low": 0, "high": 1}}}, "axes.theta0_deg.2: unknown axis"),
        (
            {"axes": {"mass_percent_bm": {"low": -1, "high": 1}}},
            "axes.mass_percent_bm: -1 %BM is outside the allowed [0.5, 50] %BM",
        ),
        (
            {"axes": {"theta0_deg.1": {"values": [0, 1000]}}},
            "axes.theta0_deg.1: 1000 deg is outside the allowed [-180, 180] deg",
        ),
        ({"axes": {"seed": {"values": [2**32]}}}, "allowed: integers in [0, 2^32)"),
        ({"axes": {"body_percentile": {"values": [40]}}}, "allowed: values from 5, 50, 95"),
        ({"episodes": None}, "mode 'random' needs 'episodes'"),
        ({"chunk_size": 0}, "chunk_size: value 0"),
        ({"axes": {"mass_percent_bm": {"low": 5}}}, "give 'values', or both 'low' and 'high'"),
    ],
)
def test_bad_sweep_specs(tmp_path, small_config, change, expect):
    spec = dict(
        config=str(small_config),
        mode="random",
        episodes=4,
        axes={"mass_percent_bm": {"values": [10]}},
    )
    spec.update(change)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(spec))
    with pytest.raises(ConfigError, match=re.escape(expect)):
        load_sweep(path)

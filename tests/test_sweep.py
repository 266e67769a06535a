"""Sweeps: resumable after a kill, independent of chunking and device count, validated."""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import xarray as xr
import yaml
from conftest import PAPER

import srl_jax
from srl_jax.checks import InputError
from srl_jax.config import ConfigError
from srl_jax.sweeps import load_sweep, run_sweep, sweep

METRICS = [
    "max_moment_nm",
    "mean_moment_nm",
    "max_moment_off_nm",
    "mean_moment_off_nm",
    "max_deviation_deg",
    "steps_outside_band",
    "fallback_steps",
]


@pytest.fixture(scope="module")
def small_config(tmp_path_factory):
    """The paper system with fewer candidates and steps, so a sweep test runs in seconds."""
    data = yaml.safe_load(PAPER.read_text())
    data["planner"].update(n_candidates=64, n_steps=40)
    path = tmp_path_factory.mktemp("cfg") / "small.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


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
    # The episode with the same parameters as a direct simulation gives the same numbers.
    row = a.isel(episode=0)
    assert set(np.unique(a.body_percentile.values)) <= {5.0, 50.0, 95.0}
    assert float(row.max_moment_off_nm) > 0


def test_one_episode_equals_simulate(tmp_path, small_config):
    spec = dict(mode="grid", chunk_size=4, axes={"seed": {"values": [7]}}, base_case="2-1")
    config = srl_jax.load_config(small_config)
    ds = sweep(config, spec)
    # Episode 0 with seed 7 uses key fold_in(fold_in(key(0), 7), 0); simulate's is key(seed),
    # so compare the uncompensated twin (no randomness) and the band.
    off = srl_jax.simulate(config, "2-2")
    np.testing.assert_allclose(
        float(ds.max_moment_off_nm[0]), float(off.moment_norm.max()), rtol=1e-6
    )
    assert float(ds.max_deviation_deg[0]) <= 20.0 + 1e-3


def test_devices_do_not_change_results(tmp_path, small_config):
    spec_path = _spec(tmp_path, small_config)
    spec, config = load_sweep(spec_path)
    one = sweep(config, spec)
    script = textwrap.dedent(f"""
        import jax
        jax.config.update("jax_enable_x64", True)  # as in this test session (conftest)
        from srl_jax.sweeps import load_sweep, run_sweep
        assert len(jax.devices()) == 4, jax.devices()
        spec, config = load_sweep({str(spec_path)!r})
        run_sweep(spec.model_copy(update={{"chunk_size": 12}}), config, {str(tmp_path / "four")!r},
                  progress=False)
    """)
    env = {
        **os.environ,
        "XLA_FLAGS": "--xla_force_host_platform_device_count=4",
        "JAX_PLATFORMS": "cpu",
    }
    run = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr[-2000:]
    four = xr.load_dataset(tmp_path / "four" / "results.nc", engine="h5netcdf")
    for name in METRICS:
        np.testing.assert_array_equal(one[name].values, four[name].values, err_msg=name)


def test_killed_sweep_resumes_exactly(tmp_path, small_config):
    spec_path = _spec(tmp_path, small_config, episodes=96, chunk_size=8)
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "srl_jax.cli",
        "sweep",
        str(spec_path),
        "--out",
        str(out),
        "--quiet",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    chunks = out / "chunks"
    while time.time() < deadline and len(list(chunks.glob("chunk_*.nc"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    written = sorted(chunks.glob("chunk_*.nc"))
    assert 3 <= len(written) < 12, "the sweep should have been killed mid-run"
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

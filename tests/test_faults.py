"""Numerical edge cases and faults: fallback, NaN, batch position, extreme sizes, disk."""

import dataclasses
import errno
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr
import yaml
from conftest import PAPER
from hypothesis import given
from hypothesis import strategies as st

import srl_jax
from srl_jax import cli
from srl_jax.planners.samplers import cross_entropy, mppi, uniform_search

DELTA = math.radians(20.0)
A_MAX = math.radians(20.0)


def _nominal_at_rest(static):
    zeros = jnp.zeros((static.horizon + 1, 4))
    return srl_jax.Nominal(zeros, zeros, zeros)


def test_no_feasible_candidate_takes_the_brake(paper64):
    # Limb #1 exactly on its braking curve moving outward fast: only alpha = -alpha_max is
    # feasible for it, which random candidates never hit; the layer must brake.
    static, system, params = paper64
    static = dataclasses.replace(static, n_candidates=64)
    v = 0.3
    dev = DELTA - v**2 / (2 * A_MAX)
    theta, omega = jnp.asarray([dev, 0.0, 0.0]), jnp.asarray([v, 0.0, 0.0])
    state = srl_jax.LayerState(jax.random.key(0), jnp.asarray([0.1, 0.1, 0.1]))
    alpha, _, info = srl_jax.layer_step(  # op by op, as a user may call it
        static, system, params, state, theta, omega, _nominal_at_rest(static)
    )
    assert bool(info.fallback) and int(info.n_feasible) == 0
    assert float(alpha[0]) == pytest.approx(-A_MAX)
    # Next state stays in the band and keeps its stopping point (on the braking curve, so
    # still exactly at the band's edge, to round-off).
    dt = float(params.dt)
    th1 = dev + v * dt + 0.5 * float(alpha[0]) * dt**2
    om1 = v + float(alpha[0]) * dt
    assert abs(th1) <= DELTA
    assert th1 + om1 * abs(om1) / (2 * A_MAX) == pytest.approx(DELTA, abs=1e-12)
    # The other limbs, at rest on their nominal, keep their stopping point at 0.
    np.testing.assert_allclose(np.asarray(alpha[1:]), 0.0, atol=A_MAX)


@pytest.mark.parametrize("make", [uniform_search, mppi, cross_entropy])
def test_nan_costs_are_never_chosen(make):
    sampler = make(200)

    def score(samples):  # NaN wherever the first coordinate exceeds 0.25
        value = jnp.sum(samples**2, axis=1)
        return jnp.where(samples[:, 0] > 0.25, jnp.nan, value)

    params = srl_jax.PlannerParams(
        *(jnp.asarray(x) for x in (A_MAX, DELTA, 0.01, 0.0, 0.3, 0.05, 0.05, 1.0, 2.5))
    )
    incumbents = jnp.asarray([[0.3, 0.0], [0.3, 0.1]])  # both NaN
    alpha, cost, n_feasible = sampler(jax.random.key(0), score, incumbents, params)
    assert bool(jnp.isfinite(cost)) and float(alpha[0]) <= 0.25
    assert 0 < int(n_feasible) < 200


@given(st.permutations(list(range(16))))
def test_a_candidates_score_does_not_depend_on_its_place(paper64, order):
    static, system, params = paper64
    theta, omega = jnp.asarray([0.1, -0.2, 0.05]), jnp.asarray([0.05, 0.0, -0.05])
    cands = jax.random.uniform(jax.random.key(1), (16, 3), minval=-A_MAX, maxval=A_MAX)
    nominal = _nominal_at_rest(static)
    scores = srl_jax.score_candidates(static, system, params, theta, omega, nominal, cands)
    permuted = srl_jax.score_candidates(
        static, system, params, theta, omega, nominal, cands[jnp.asarray(order)]
    )
    np.testing.assert_array_equal(np.asarray(permuted), np.asarray(scores)[order])
    assert int(jnp.argmin(permuted)) == order.index(int(jnp.argmin(scores)))


# The ends of the allowed ranges (mass_kg <= 100 kg).
@pytest.mark.parametrize(("mass_kg", "length"), [(1e-3, 0.01), (100.0, 5.0), (8.46, 1e-3)])
def test_extreme_masses_and_lengths_stay_finite(tmp_path, mass_kg, length):
    data = yaml.safe_load(PAPER.read_text())
    for limb in data["limbs"]:
        limb.pop("mass_percent_bm")
        limb.update(mass_kg=mass_kg, length=length)
    data["planner"].update(n_candidates=64, n_steps=50)
    path = tmp_path / "extreme.yaml"
    path.write_text(yaml.safe_dump(data))
    result = srl_jax.simulate(srl_jax.load_config(path), "2-1")
    assert bool(jnp.all(jnp.isfinite(result.moment_norm)))
    dev = np.abs(np.asarray(result.theta - result.theta_nominal))
    assert dev.max() <= DELTA + 1e-6


@pytest.fixture
def small_sweep(tmp_path):
    data = yaml.safe_load(PAPER.read_text())
    data["planner"].update(n_candidates=32, n_steps=20)
    config = tmp_path / "small.yaml"
    config.write_text(yaml.safe_dump(data))
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        yaml.safe_dump(
            dict(
                config=str(config),
                mode="random",
                episodes=24,
                chunk_size=8,
                batch=8,
                axes={"theta0_deg.1": {"low": -30, "high": 30}},
            )
        )
    )
    return spec


def test_stale_temporary_files_are_cleaned_and_the_sweep_completes(tmp_path, small_sweep):
    out = tmp_path / "out"
    (out / "chunks").mkdir(parents=True)
    # What a SIGKILL in the middle of a chunk write leaves: a partial temporary file.
    (out / "chunks" / ".chunk_000001.nc.abc123.tmp").write_bytes(b"\x89HDF partial")
    assert cli.main(["sweep", str(small_sweep), "--out", str(out), "--quiet"]) == 0
    ds = xr.load_dataset(out / "results.nc", engine="h5netcdf")
    np.testing.assert_array_equal(ds.episode.values, np.arange(24))
    assert not list((out / "chunks").glob(".*.tmp"))


def test_full_disk_is_one_line_and_keeps_what_was_written(
    tmp_path, small_sweep, monkeypatch, capsys
):
    out = tmp_path / "out"
    real = xr.Dataset.to_netcdf
    calls = {"n": 0}

    def flaky(self, path, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(self, path, *args, **kwargs)

    monkeypatch.setattr(xr.Dataset, "to_netcdf", flaky)
    assert cli.main(["sweep", str(small_sweep), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err
    chunks = sorted((out / "chunks").glob("chunk_*.nc"))
    assert [p.name for p in chunks] == ["chunk_000000.nc"]
    monkeypatch.setattr(xr.Dataset, "to_netcdf", real)
    assert xr.load_dataset(chunks[0], engine="h5netcdf").sizes["episode"] == 8
    assert not list((out / "chunks").glob(".*.tmp"))
    # With space again, the same command finishes the sweep.
    assert cli.main(["sweep", str(small_sweep), "--out", str(out), "--quiet"]) == 0
    assert xr.load_dataset(out / "results.nc", engine="h5netcdf").sizes["episode"] == 24


def test_output_folder_that_is_a_file_is_one_line(tmp_path, small_sweep, capsys):
    blocker = tmp_path / "taken"
    blocker.write_text("a file, not a folder")
    assert cli.main(["sweep", str(small_sweep), "--out", str(blocker), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "taken: is a file; allowed: a folder" in err
    assert blocker.read_text() == "a file, not a folder"

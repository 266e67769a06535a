"""Sweeps as N cooperating processes (jax.distributed, gloo on CPU): the same results as one
process to the bit, and a job killed in one process completes when rerun with another
number of processes (issue 16)."""

import os
import signal
import socket
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import xarray as xr
import yaml
from helpers import kill_at_chunk, record_episodes

import srl_jax
from srl_jax.app.processes import join


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory, small_config):
    folder = tmp_path_factory.mktemp("procs")
    spec = dict(
        config=str(small_config),
        mode="random",
        episodes=44,
        seed=2,
        chunk_size=4,
        batch=4,
        axes={
            "theta0_deg.1": {"low": -40, "high": 40},
            "omega0_deg_s.3": {"low": -15, "high": 15},
            "compensating": {"values": [["1", "3"], ["1", "3", "4"]]},
        },
    )
    (folder / "spec.yaml").write_text(yaml.safe_dump(spec))
    return folder / "spec.yaml"


def _port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _env():
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "TF_CPP_MIN_LOG_LEVEL": "2"}
    env.pop("XLA_FLAGS", None)
    return env


def _launch(n: int, args: list[str], code: str | None = None) -> list[subprocess.Popen]:
    """Start the n processes of one job on a local coordinator."""
    port = _port()
    procs = []
    for i in range(n):
        extra = ["--coordinator", f"localhost:{port}", "--num-processes", str(n)]
        extra += ["--process-id", str(i)]
        argv = [*args, *extra] if n > 1 else args
        head = [sys.executable, "-c", code] if code else [sys.executable, "-m", "srl_jax.cli"]
        cmd = [*head, *argv]  # the code reads its arguments from sys.argv[1:]
        procs.append(
            subprocess.Popen(
                cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
            )
        )
    return procs


def _wait(procs, timeout=400) -> None:
    for p in procs:
        out, _ = p.communicate(timeout=timeout)
        assert p.returncode == 0, out[-3000:]


def _results(folder):
    return xr.load_dataset(folder / "results.nc", engine="h5netcdf")


@pytest.fixture(scope="module")
def single(spec_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("single") / "out"
    _wait(_launch(1, ["sweep", str(spec_path), "--out", str(out), "--quiet"]))
    return _results(out)


def test_processes_give_the_single_process_results(spec_path, single, tmp_path):
    # Two processes here, three in the two tests below: 11 chunks never split evenly.
    out, counts = tmp_path / "out2", tmp_path / "counts"
    counts.mkdir()
    code = record_episodes(counts)
    procs = _launch(2, ["sweep", str(spec_path), "--out", str(out), "--quiet"], code=code)
    _wait(procs)
    merged = _results(out)
    assert merged.identical(single)  # every value, coordinate and attribute, to the bit
    # Each process computed only its chunks (k % 2 == p, 4 episodes each), every episode
    # once: the merged file holds both shares.
    _assert_shares(counts, 2, n_episodes=44, chunk_size=4)
    chunks = sorted(p.name for p in (out / "chunks").glob("chunk_*.nc"))
    assert chunks == [f"chunk_{k:06d}.nc" for k in range(11)]


def _assert_shares(counts, n, n_episodes, chunk_size):
    """Process p computed the episodes of the chunks k with k % n == p, each once."""
    every = []
    for p in range(n):
        share = np.loadtxt(counts / f"p{p}.txt", dtype=int, ndmin=1)
        want = [e for e in range(n_episodes) if (e // chunk_size) % n == p]
        assert sorted(share) == want, f"process {p}"
        every.extend(share)
    assert sorted(every) == list(range(n_episodes))


@pytest.mark.slow
def test_in_memory_sweep_over_processes(spec_path, single, tmp_path):
    counts = tmp_path / "counts"
    counts.mkdir()
    body = textwrap.dedent(f"""
        from srl_jax.app.processes import join
        _, address, _, n, _, i = sys.argv[1:]
        join(address, int(n), int(i))
        import srl_jax
        from srl_jax.app.sweep_spec import load_sweep
        spec, config = load_sweep({str(spec_path)!r})
        ds = srl_jax.sweep(config, spec)
        ds.to_netcdf({str(tmp_path)!r} + f"/p{{i}}.nc", engine="h5netcdf")
    """)
    _wait(_launch(3, [], code=record_episodes(counts, body)))
    # Each process computed a third (the chunks k % 3 == p) and holds every episode: the
    # gather brought it the others' shares.
    _assert_shares(counts, 3, n_episodes=44, chunk_size=4)
    for p in range(3):  # every process holds every episode
        ds = xr.load_dataset(tmp_path / f"p{p}.nc", engine="h5netcdf")
        for name in single.data_vars:
            np.testing.assert_array_equal(ds[name].values, single[name].values, err_msg=name)


@pytest.mark.slow
def test_killed_process_resumes_with_another_count(spec_path, single, tmp_path):
    # Process 1 of 2 SIGKILLs itself in the middle of writing its 3rd chunk; the job is
    # then cancelled (process 0 killed too, as srun would). Rerun as 3 processes: every
    # episode once, the chunks already written kept as they were, the single-process bits.
    out = tmp_path / "killed"
    code = kill_at_chunk(3, process="1")
    zero, one = _launch(2, ["sweep", str(spec_path), "--out", str(out), "--quiet"], code=code)
    one.communicate(timeout=400)
    assert one.returncode == -signal.SIGKILL
    zero.kill()
    zero.communicate(timeout=60)
    chunks = out / "chunks"
    assert list(chunks.glob(".chunk_000005.nc.*.tmp"))  # process 1's half-written one
    before = {p.name: p.stat().st_ino for p in chunks.glob("chunk_*.nc")}
    assert {"chunk_000001.nc", "chunk_000003.nc"} <= set(before) and len(before) < 11
    assert not (out / "results.nc").exists()
    _wait(_launch(3, ["sweep", str(spec_path), "--out", str(out), "--quiet"]))
    assert all((chunks / name).stat().st_ino == ino for name, ino in before.items())
    assert not list(chunks.glob(".*.tmp"))
    resumed = _results(out)
    np.testing.assert_array_equal(resumed.episode.values, np.arange(44))
    assert resumed.identical(single)


def test_join_refuses_partial_or_bad_arguments(monkeypatch):
    for var in ("SLURM_NTASKS", "SLURM_STEP_NUM_TASKS", "OMPI_COMM_WORLD_SIZE"):
        monkeypatch.delenv(var, raising=False)
    assert join() == (0, 1)  # one process, no cluster: nothing to join
    with pytest.raises(srl_jax.InputError, match="--num-processes, --process-id: missing"):
        join("localhost:1234")
    with pytest.raises(srl_jax.InputError, match="--process-id 2 is not allowed; allowed: 0..1"):
        join("localhost:1234", 2, 2)
    with pytest.raises(srl_jax.InputError, match="--coordinator 'node1' is not allowed"):
        join("node1", 2, 0)
    assert join("localhost:1234", 1, 0) == (0, 1)


def test_cli_refuses_a_partial_job(spec_path, tmp_path, capsys):
    from srl_jax.cli import main

    code = main(["sweep", str(spec_path), "--out", str(tmp_path), "--process-id", "1"])
    assert code == 2
    assert "--coordinator, --num-processes: missing" in capsys.readouterr().err

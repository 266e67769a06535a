"""How a sweep scales over processes (jax.distributed) and devices on this machine.

The same random sweep of the paper system (the paper planner: 3,000 candidates, 250 steps)
runs as a job of:

* 1 process on 1 core (the baseline: single-threaded XLA, pinned);
* N processes, each single-threaded and pinned to its own core (``srl-jax sweep
  --coordinator ... --num-processes N --process-id i``, gloo between them);
* 1 process with N CPU devices on N cores (the sharded path of one process; XLA's own
  threads, as single-threaded devices of one process take turns);

and reports each job's episodes/s from launch to ``results.nc`` (start-up and compilation
included, the same in every job) and the ratio to the baseline. The processes' results must
equal the baseline's to the bit (else it raises); the devices job's are compared and the
differences, if any, reported.

    python benchmarks/scaling.py                     # 8,192 episodes, N = 2
    python benchmarks/scaling.py --episodes 2048 --processes 2   # quicker

Writes benchmarks/results/scaling_cpu.json and .log (``--name``; docs/scaling.md quotes
them).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SINGLE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
CHILD = """
import os, sys, time
os.sched_setaffinity(0, [int(c) for c in sys.argv[1].split(",")])  # before JAX starts
import srl_jax.io.files as report
write = report.write_atomic

def timed(path, how):  # the time each chunk file lands, for the steady-state rate
    write(path, how)
    if path.name.startswith("chunk_"):
        print("CHUNK", time.time(), path.name, flush=True)

report.write_atomic = timed
from srl_jax.cli import main
sys.exit(main(sys.argv[2:]))
"""


class MismatchError(RuntimeError):
    """A job's results differ from the baseline's."""


def _port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _job(spec: Path, out: Path, cores: list[list[int]], devices: int = 1) -> tuple[float, list]:
    """Run one job (one process per entry of ``cores``); its wall time (s) and chunk times."""
    # N devices of one process share its thread pool: not single-threaded, or they take turns.
    flags = f"--xla_force_host_platform_device_count={devices}" if devices > 1 else SINGLE_THREAD
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": flags, "TF_CPP_MIN_LOG_LEVEL": "2"}
    args = ["sweep", str(spec), "--out", str(out), "--quiet"]
    port, n = _port(), len(cores)
    start = time.perf_counter()
    procs = []
    for i, mine in enumerate(cores):
        extra = ["--coordinator", f"localhost:{port}", "--num-processes", str(n)]
        extra += ["--process-id", str(i)]
        cmd = [sys.executable, "-c", CHILD, ",".join(map(str, mine)), *args]
        cmd += extra if n > 1 else []
        pipe = dict(stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(subprocess.Popen(cmd, env=env, **pipe))
    landed = []
    for p in procs:
        output, _ = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"a process of the job failed ({p.returncode}):\n{output[-3000:]}")
        landed += [
            float(line.split()[1]) for line in output.splitlines() if line.startswith("CHUNK ")
        ]
    return time.perf_counter() - start, sorted(landed)


def _difference(ds, baseline) -> str:
    """``identical``, or which variables differ in how many episodes."""
    if ds.identical(baseline):
        return "identical"
    bad = [v for v in ds.data_vars if not ds[v].equals(baseline[v])]
    return "; ".join(f"{v} differs in {int((ds[v] != baseline[v]).sum())} episodes" for v in bad)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=8192)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--chunk-size", type=int, default=128)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--name", default="scaling_cpu", help="results file stem")
    args = parser.parse_args()
    import xarray as xr

    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < args.processes:
        sys.exit(f"--processes {args.processes}: this machine has {len(cores)} cores")
    n = args.processes
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = tmp / "spec.yaml"
        spec.write_text(
            yaml.safe_dump(
                dict(
                    config=str(ROOT / "configs" / "paper.yaml"),
                    mode="random",
                    episodes=args.episodes,
                    seed=0,
                    chunk_size=args.chunk_size,
                    batch=args.batch,
                    axes={
                        "theta0_deg.1": {"low": -60, "high": 60},
                        "theta0_deg.3": {"low": -90, "high": 30},
                        "theta0_deg.4": {"low": -60, "high": 60},
                        "omega0_deg_s.1": {"low": -20, "high": 20},
                        "mass_percent_bm": {"low": 5, "high": 20},
                    },
                )
            )
        )
        jobs = {
            "1 process, 1 core": dict(cores=[[cores[0]]]),
            f"{n} processes, 1 core each": dict(cores=[[c] for c in cores[:n]]),
            f"1 process, {n} CPU devices on {n} cores": dict(cores=[cores[:n]], devices=n),
        }
        rows, baseline = [], None
        for name, job in jobs.items():
            out = tmp / name.replace(" ", "_").replace(",", "")
            wall, landed = _job(spec, out, **job)
            # Steady state: the episodes of the chunks after the first one each process
            # wrote, over the time from the first chunk to the last (compilation excluded).
            per_process = len(job["cores"])
            later = len(landed) - per_process
            steady = later * args.chunk_size / (landed[-1] - landed[per_process - 1])
            ds = xr.load_dataset(out / "results.nc", engine="h5netcdf")
            baseline = ds if baseline is None else baseline
            same = _difference(ds, baseline)
            if same != "identical" and "processes" in name:
                raise MismatchError(f"{name}: results differ from the single process's: {same}")
            rows.append(
                dict(
                    job=name,
                    wall_s=wall,
                    episodes_per_s=args.episodes / wall,
                    steady_episodes_per_s=steady,
                    bits=same,
                )
            )
    base, base_steady = rows[0]["episodes_per_s"], rows[0]["steady_episodes_per_s"]
    for row in rows:
        row["ratio"] = row["episodes_per_s"] / base
        row["steady_ratio"] = row["steady_episodes_per_s"] / base_steady
    head = (
        f"sweep scaling on {platform.machine()} ({len(cores)} cores), {args.episodes} random "
        f"episodes of the paper system (3,000 candidates, 250 steps), chunk {args.chunk_size}, "
        f"batch {args.batch}, float32; wall time from launch to results.nc (start-up and "
        "compilation included); bits: the job's results.nc against the first job's"
    )
    lines = [
        head,
        "steady: the chunks after each process's first, compilation excluded",
        f"{'job':<40}{'wall s':>8}{'eps/s':>8}{'ratio':>7}{'steady eps/s':>14}{'ratio':>7}  bits",
    ]
    lines += [
        f"{r['job']:<40}{r['wall_s']:>8.1f}{r['episodes_per_s']:>8.1f}{r['ratio']:>7.2f}"
        f"{r['steady_episodes_per_s']:>14.1f}{r['steady_ratio']:>7.2f}  {r['bits']}"
        for r in rows
    ]
    text = "\n".join(lines)
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.name}.log").write_text(text + "\n")
    (RESULTS / f"{args.name}.json").write_text(
        json.dumps(dict(episodes=args.episodes, processes=n, rows=rows), indent=2) + "\n"
    )


if __name__ == "__main__":
    main()

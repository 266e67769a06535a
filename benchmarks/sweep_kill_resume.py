"""A large sweep from the CLI, killed mid-run with SIGKILL and resumed (issue 5).

    python benchmarks/sweep_kill_resume.py configs/sweeps/random_100k.yaml OUT_DIR \\
        [--kill-after-chunks 10]

Starts ``srl-jax sweep SPEC --out OUT_DIR`` as a subprocess, SIGKILLs it once the given
number of chunk files exist, starts the same command again, and checks the merged result:
that the kill landed mid-sweep (the first run was still running, some chunks were written
and some were missing, and no merged result existed), every episode exactly once, finite
numbers, no temporary files left; a failed check raises. Prints the wall time
of each run, the peak resident memory of the resumed run (its own, from getrusage), and the
sweep's headline numbers.
"""

from __future__ import annotations

import argparse
import json
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr


class CheckError(RuntimeError):
    """The run did not show what this benchmark claims (raised, not asserted: kept under -O)."""


def _check(ok: bool, what: str) -> None:
    if not ok:
        raise CheckError(what)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec")
    parser.add_argument("out")
    parser.add_argument("--kill-after-chunks", type=int, default=10)
    args = parser.parse_args()
    out = Path(args.out)
    cmd = [sys.executable, "-m", "srl_jax.cli", "sweep", args.spec, "--out", str(out)]

    start = time.perf_counter()
    first = subprocess.Popen(cmd + ["--quiet"])
    chunks = out / "chunks"
    while first.poll() is None and len(list(chunks.glob("chunk_*.nc"))) < args.kill_after_chunks:
        time.sleep(0.2)
    still_running = first.poll() is None
    first.send_signal(signal.SIGKILL)
    first.wait()
    killed_at = len(list(chunks.glob("chunk_*.nc")))
    manifest = json.loads((out / "sweep.json").read_text())
    n_chunks = -(-manifest["n_episodes"] // manifest["chunk_size"])
    _check(still_running, "the first run ended before the kill: nothing was interrupted")
    _check(
        0 < killed_at < n_chunks and not (out / "results.nc").exists(),
        f"the kill did not land mid-sweep: {killed_at} of {n_chunks} chunks written",
    )
    print(
        f"first run: SIGKILL after {time.perf_counter() - start:.1f} s with {killed_at} of "
        f"{n_chunks} chunks written (mid-sweep: checked)",
        flush=True,
    )

    start = time.perf_counter()
    second = subprocess.run(cmd, check=False)  # with its progress bar
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(
        f"resumed run: exit {second.returncode} after {time.perf_counter() - start:.1f} s; "
        f"peak RSS of the sweep processes {usage.ru_maxrss / 1024:.0f} MiB",
        flush=True,
    )
    _check(second.returncode == 0, f"the resumed run exited {second.returncode}")
    ds = xr.load_dataset(out / "results.nc", engine="h5netcdf")
    n = ds.sizes["episode"]
    _check(n_chunks == len(list(chunks.glob("chunk_*.nc"))), "chunks missing after the resume")
    _check(np.array_equal(ds.episode.values, np.arange(n)), "episodes missing or repeated")
    _check(
        all(np.isfinite(ds[v].values).all() for v in ("max_moment_nm", "mean_moment_nm")),
        "non-finite moments",
    )
    _check(not list(chunks.glob(".*.tmp")), "temporary files left")
    print(
        f"{n} episodes, each once; steps outside the band: {int(ds.steps_outside_band.sum())}"
        f"; reduction of mean |M|: median {float(ds.reduction_mean_percent.median()):.2f} %, "
        f"negative in {int((ds.reduction_mean_percent < 0).sum())} episodes"
    )


if __name__ == "__main__":
    main()

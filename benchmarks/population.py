"""A population sweep against a random sweep of the same size, episodes per second.

`configs/sweeps/population_1000.yaml` (1,000 ANSUR II men x the paper's cases 1-1 and 2-1,
each episode on its wearer's own body) is timed against a random sweep of as many episodes
of the paper system (random initial states and limb mass, the kind of
`configs/sweeps/random_100k.yaml`), same chunk size and batch, in one process, after one
warm-up chunk of each (compilation excluded: both use the same compiled planner). The
population sweep's extra work is on the host: each wearer's system is built from his row.

    python benchmarks/population.py            # the 2,000 episodes of population_1000.yaml

Writes benchmarks/results/population_cpu.json and .log (``--name``), and the population
report of the sweep (population.json and the figures) into
benchmarks/results/population_cpu_report/.
"""

from __future__ import annotations

import json
import platform
import shutil
import tempfile
import time
from pathlib import Path

import jax

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def _timed(spec, config, out: Path) -> float:
    from srl_jax.app.sweeps import run_sweep

    start = time.perf_counter()
    run_sweep(spec, config, out, progress=False)
    return time.perf_counter() - start


def main() -> None:
    import argparse

    import xarray as xr

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--chunk-size", type=int, default=None, help="default: the spec's")
    parser.add_argument("--batch", type=int, default=None, help="default: the spec's")
    parser.add_argument("--name", default="population_cpu", help="results file stem")
    args = parser.parse_args()

    import srl_jax
    from srl_jax.app.sweep_spec import SweepSpec, load_sweep
    from srl_jax.io.results import format_population, population_summary

    population, config = load_sweep(ROOT / "configs" / "sweeps" / "population_1000.yaml")
    population = population.model_copy(
        update={
            "chunk_size": args.chunk_size or population.chunk_size,
            "batch": args.batch or population.batch,
        }
    )
    n = population.n_episodes
    random = SweepSpec.model_validate(
        dict(
            mode="random",
            episodes=n,
            seed=0,
            chunk_size=population.chunk_size,
            batch=population.batch,
            axes={
                "theta0_deg.1": {"low": -60, "high": 60},
                "theta0_deg.3": {"low": -90, "high": 30},
                "theta0_deg.4": {"low": -60, "high": 60},
                "omega0_deg_s.1": {"low": -20, "high": 20},
                "mass_percent_bm": {"low": 5, "high": 20},
            },
            source="<random, same size>",
        )
    )
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, spec in (("population", population), ("random", random)):  # warm-up
            small = spec.model_copy(
                update={"mode": "random", "episodes": spec.batch, "chunk_size": spec.batch}
            )
            _timed(small, config, tmp / f"warm_{name}")
        times = {name: _timed(spec, config, tmp / name) for name, spec in
                 (("population", population), ("random", random))}  # fmt: skip
        ds = xr.load_dataset(tmp / "population" / "results.nc", engine="h5netcdf")
    summary = population_summary(ds, by="case")
    report = RESULTS / f"{args.name}_report"
    shutil.rmtree(report, ignore_errors=True)
    report.mkdir(parents=True)
    (report / "population.json").write_text(json.dumps(summary, indent=2) + "\n")
    figures = srl_jax.plot_sweep(ds, report)
    rate = {k: n / t for k, t in times.items()}
    ratio = rate["population"] / rate["random"]
    lines = [
        f"population sweep vs random sweep on {jax.devices()[0].device_kind} "
        f"({platform.machine()}), jax {jax.__version__}, float32; {n} episodes each, chunk "
        f"{population.chunk_size}, batch {population.batch}, compilation excluded",
        f"{'sweep':<44}{'s':>8}{'episodes/s':>12}",
        f"{'population_1000.yaml (1,000 wearers x 2 cases)':<44}{times['population']:>8.1f}"
        f"{rate['population']:>12.1f}",
        f"{'random states and limb mass, paper body':<44}{times['random']:>8.1f}"
        f"{rate['random']:>12.1f}",
        f"population / random: {ratio:.3f}",
        "",
        format_population(summary),
        f"({len(figures.written)} figures in {report.relative_to(ROOT)}/)",
    ]
    text = "\n".join(lines)
    print(text)
    (RESULTS / f"{args.name}.log").write_text(text + "\n")
    (RESULTS / f"{args.name}.json").write_text(
        json.dumps(dict(seconds=times, episodes_per_s=rate, ratio=ratio), indent=2) + "\n"
    )


if __name__ == "__main__":
    main()

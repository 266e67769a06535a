"""How far the printed figures move between CPU instruction sets (issue 31).

XLA compiles the same program differently for each instruction set it may use (SSE4.2 has no
fused multiply-add, AVX2 and AVX-512 do and vectorise wider), so the round-off of every float
differs in its last bits. A sampled planner whose plans ride the band's edge amplifies that
round-off into visibly different figures in float32. This script measures by how much: it
runs the paper's study (every case over the limb-mass sweep) of each shipped planner config,
in float32 and float64, under every ``--xla_cpu_max_isa`` this CPU supports, each in a fresh
process, and prints the largest relative spread of max and mean |M| across the instruction
sets, per config and dtype.

    python benchmarks/isa_reproducibility.py            # writes results/isa_reproducibility.json

On the device machine's CPU (AVX-512, another JAX): ``--jobs 8 --out $OUT/isa.json``.

The README's tables and the tests that pin them (``tests/test_reproducibility.py``) use the
tolerances this run supports.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ("paper", "recommended", "balance")
# XLA's names, weakest first, and the /proc/cpuinfo flag each needs.
ISAS = (("SSE4_2", "sse4_2"), ("AVX", "avx"), ("AVX2", "avx2"), ("AVX512", "avx512f"))

CHILD = r"""
import json, sys
import jax, jax.numpy as jnp
import srl_jax
config_path, dtype = sys.argv[1], sys.argv[2]
jax.config.update("jax_enable_x64", dtype == "float64")
config = srl_jax.load_config(config_path)
study = srl_jax.paper_study(config, seed=0, dtype=jnp.dtype(dtype), progress=False)
out = {
    f"{pct:g}/{case}": [m["max_moment_nm"], m["mean_moment_nm"]]
    for pct, cases in study["metrics"].items() for case, m in cases.items()
}
print(json.dumps(out))
"""


def supported_isas() -> list[str]:
    """The ``--xla_cpu_max_isa`` values this CPU can run."""
    flags = set()
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("flags"):
            flags = set(line.split(":", 1)[1].split())
            break
    return [name for name, flag in ISAS if flag in flags]


def run(config: str, dtype: str, isa: str) -> dict[str, list[float]]:
    """One study in a fresh process under one max instruction set."""
    env = dict(os.environ, XLA_FLAGS=f"--xla_cpu_max_isa={isa}", JAX_PLATFORMS="cpu")
    path = ROOT / "configs" / f"{config}.yaml"
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(path), dtype],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def spread(runs: dict[str, dict[str, list[float]]]) -> dict[str, float]:
    """The largest relative spread (max - min) / min of max and of mean |M| over the runs."""
    keys = next(iter(runs.values())).keys()
    worst = {"max": 0.0, "mean": 0.0}
    for key in keys:
        for i, name in enumerate(("max", "mean")):
            values = [r[key][i] for r in runs.values()]
            worst[name] = max(worst[name], (max(values) - min(values)) / min(values))
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS))
    parser.add_argument("--dtypes", nargs="+", default=["float32", "float64"])
    parser.add_argument("--isas", nargs="+", default=None, help="default: all this CPU has")
    parser.add_argument("--jobs", type=int, default=1, help="studies run at once")
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/isa_reproducibility.json"))
    args = parser.parse_args()
    isas = args.isas or supported_isas()
    results: dict = {"isas": isas, "cpu": _cpu_name(), "runs": {}, "spread": {}}
    print(f"CPU: {results['cpu']}; instruction sets: {', '.join(isas)}")
    print(f"{'config':<12} {'dtype':<8} {'max |M| spread':>15} {'mean |M| spread':>16}")
    jobs = [(c, d, i) for c in args.configs for d in args.dtypes for i in isas]
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        done = dict(zip(jobs, pool.map(lambda job: run(*job), jobs), strict=True))
    for config in args.configs:
        for dtype in args.dtypes:
            runs = {isa: done[(config, dtype, isa)] for isa in isas}
            worst = spread(runs)
            results["runs"][f"{config}/{dtype}"] = runs
            results["spread"][f"{config}/{dtype}"] = worst
            print(f"{config:<12} {dtype:<8} {worst['max']:>15.2e} {worst['mean']:>16.2e}")
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.out}")


def _cpu_name() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


if __name__ == "__main__":
    main()

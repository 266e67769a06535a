"""The cost-to-go chain in float32, on the MJX backend and the analytic one (issue 30, item 7).

    python benchmarks/cost_to_go_float32.py   # output: benchmarks/results/cost_to_go_float32.log

configs/paper_mjx.yaml (and configs/paper.yaml) with configs/recommended.yaml's planner
section: for random starts (NumPy seed 5: angles in +-60 deg, rates in +-20 deg/s; seed 11:
any angle, rates up to 90 deg/s), the largest rise of the chain of each step's chosen
cost-to-go (as ``tests/test_receding.py::_never_worse`` checks it), relative to what was
left at that step and relative to the first step's cost-to-go. The figures that
``test_never_worse_on_mjx_in_float32``'s tolerance rests on.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from helpers import planner_section  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.app.experiments import scenario_of  # noqa: E402

RUNS = (  # (config, dtype, NumPy seed, starts, angle range deg, rate range deg/s)
    ("paper_mjx.yaml", "float32", 5, 12, 60.0, 20.0),
    ("paper_mjx.yaml", "float32", 11, 12, 180.0, 90.0),
    ("paper.yaml", "float32", 5, 12, 60.0, 20.0),
    ("paper_mjx.yaml", "float64", 5, 6, 60.0, 20.0),
)


def rises(name: str, dtype: str, seed: int, n: int, angle: float, rate: float):
    """(largest rise of what was left, of the first cost-to-go) for each start."""
    with jax.enable_x64(dtype == "float64"):
        dtype = jnp.dtype(dtype)
        config = srl_jax.replace(
            srl_jax.load_config(ROOT / "configs" / name),
            planner_section(ROOT / "configs" / "recommended.yaml"),
        )
        static, params = srl_jax.build_planner(config, dtype=dtype)
        system = srl_jax.build_system(config, dtype=dtype)
        episode = jax.jit(lambda s: srl_jax.episode(static, system, params, s, jax.random.key(0)))
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(n):
            theta, omega = rng.uniform(-angle, angle, 3), rng.uniform(-rate, rate, 3)
            scenario = scenario_of(
                config, theta0=np.radians(theta), omega0=np.radians(omega), dtype=dtype
            )
            result = episode(scenario)
            norm = np.asarray(result.moment_norm, float)
            to_go = np.asarray(result.cost, float) * (static.n_steps - np.arange(static.n_steps))
            rise = to_go[1:] - (to_go[:-1] - norm[:-1])
            out.append(((rise / to_go[:-1]).max(), (rise / to_go[0]).max()))
        return np.asarray(out)


def main() -> None:
    print("largest rise of the cost-to-go chain: of what was left, of the first step's")
    for name, dtype, seed, n, angle, rate in RUNS:
        r = rises(name, dtype, seed, n, angle, rate)
        print(
            f"{name:<15} {dtype}  seed {seed:>2}, {n} starts (+-{angle:g} deg, +-{rate:g} deg/s):"
            f" {r[:, 0].max():.2e} of what was left, {r[:, 1].max():.2e} of the first",
            flush=True,
        )


if __name__ == "__main__":
    main()

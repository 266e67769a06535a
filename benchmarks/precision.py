"""How well-conditioned the max and mean |M| are, against float32 round-off (issues 7, 13).

    python benchmarks/precision.py          # output: benchmarks/results/precision.log
    python benchmarks/precision.py --config configs/recommended.yaml
        # output: benchmarks/results/precision_recommended.log

For each case of the config (default configs/paper.yaml, seed 0) it prints the relative
difference of the max and mean |M| between a float32 and a float64 run, and, all in
float64, the spread of
the same figures when the start state moves by 1e-7 and 3e-7 rad (about float32's
round-off on an angle of 1 rad) and when the seed changes (1 to 5). A figure that moves
by more than 1e-3 under a 1e-7 rad change of the start state cannot agree between float32
and float64 to 1e-3 except by chance: float32 rounds the state by that much every step.
"""

from __future__ import annotations

import argparse

import jax

jax.config.update("jax_enable_x64", True)  # an edge: this script only

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.app.experiments import for_case, scenario_of  # noqa: E402

PERTURBATIONS = (1e-7, -1e-7, 3e-7, -3e-7)
SEEDS = (1, 2, 3, 4, 5)


def _max_mean(result) -> tuple[float, float]:
    norm = np.asarray(result.moment_norm, float)
    return float(norm.max()), float(norm.mean())


def moved_start(config, case: str, eps: float):
    """The case's episode (float64) from its start moved by ``eps`` rad in every angle.

    Every compensating limb's angle: a moving limb that does not compensate keeps its
    nominal start (configs/drilling.yaml's limb 1). A case with its own ``wearer``
    (configs/bending.yaml's ``lateral``, ``recorded``) runs with it.
    """
    scenario = scenario_of(config, case, dtype=jnp.float64)
    config = for_case(config, case)
    theta0, omega0 = np.asarray(scenario.theta0), np.asarray(scenario.omega0)
    moving = config.moving_limbs
    moved = np.asarray([i in config.compensating_limbs for i in moving], float)
    return srl_jax.simulate(
        config,
        theta0=theta0,
        omega0=omega0,
        theta_start=theta0 + eps * moved,
        omega_start=omega0,
        compensate=bool(scenario.compensate),
        dtype=jnp.float64,
    )


def _spread(values, reference) -> float:
    return max(abs(v / reference - 1.0) for v in values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/paper.yaml", help="the config to measure")
    config = srl_jax.load_config(parser.parse_args().config)
    print(f"{config.source}: planner {config.planner.kind}")
    print(
        f"{'case':<5} {'max f64':>9} {'f32 vs f64':>11} {'perturbed':>10} {'seeds':>8}"
        f" | {'mean f64':>9} {'f32 vs f64':>11} {'perturbed':>10} {'seeds':>8}"
    )
    for case in config.cases:
        ref_max, ref_mean = _max_mean(srl_jax.simulate(config, case, dtype=jnp.float64))
        f32_max, f32_mean = _max_mean(srl_jax.simulate(config, case, dtype=jnp.float32))
        perturbed = [_max_mean(moved_start(config, case, eps)) for eps in PERTURBATIONS]
        seeded = [
            _max_mean(srl_jax.simulate(config, case, dtype=jnp.float64, seed=seed))
            for seed in SEEDS
        ]
        print(
            f"{case:<5} {ref_max:9.3f} {abs(f32_max / ref_max - 1):11.2e}"
            f" {_spread([p[0] for p in perturbed], ref_max):10.2e}"
            f" {_spread([s[0] for s in seeded], ref_max):8.2e}"
            f" | {ref_mean:9.3f} {abs(f32_mean / ref_mean - 1):11.2e}"
            f" {_spread([p[1] for p in perturbed], ref_mean):10.2e}"
            f" {_spread([s[1] for s in seeded], ref_mean):8.2e}"
        )
    print(
        "relative differences; 'perturbed': largest over start states moved by "
        f"{', '.join(f'{e:+.0e}' for e in PERTURBATIONS)} rad (float64); "
        f"'seeds': largest over seeds {SEEDS[0]}-{SEEDS[-1]} (float64)"
    )


if __name__ == "__main__":
    main()

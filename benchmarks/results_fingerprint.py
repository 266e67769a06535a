"""The float64 results a restructuring must keep, saved and compared (issue 26).

Saves, for configs/paper.yaml, recommended.yaml, balance.yaml and the MJX configs
paper_mjx.yaml and two_joint.yaml, cases 1-1 and 2-1 (seed 0,
float64), every limb's angles and accelerations, |M| with and without compensation and the
layer's cost, and ``srl_jax.plan_offline`` of a minimum-jerk reach of limb 2 (paper config,
float64), and the offline optimum (``srl_jax.optimum``) of paper 1-1 and balance 2-1, as
one .npz; ``--compare`` prints the largest relative difference of each array
between two such files.

    python benchmarks/results_fingerprint.py --out /tmp/new.npz
    (cd OLD_CHECKOUT && python /path/to/results_fingerprint.py --out /tmp/old.npz)
    python benchmarks/results_fingerprint.py --compare /tmp/old.npz /tmp/new.npz

It imports ``srl_jax`` from wherever Python finds it: run it in each checkout (or with
``PYTHONPATH`` set to it) to compare two versions of the code.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

CONFIGS = ("paper", "recommended", "balance", "paper_mjx", "two_joint")
CASES = ("1-1", "2-1")
FIELDS = ("theta", "alpha", "moment_norm", "moment_norm_off", "cost")
ROOT = Path(__file__).resolve().parents[1]


def fingerprint(out: str) -> None:
    """Run the episodes in float64 and save their arrays."""
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    import srl_jax

    arrays = {}
    for name in CONFIGS:
        config = srl_jax.load_config(ROOT / "configs" / f"{name}.yaml")
        for case in CASES:
            result = srl_jax.simulate(config, case, seed=0, dtype=jnp.float64)
            for field in FIELDS:
                arrays[f"{name}/{case}/{field}"] = np.asarray(getattr(result, field))
    config = srl_jax.load_config(ROOT / "configs" / "paper.yaml")
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)  # older versions too
    system = srl_jax.build_system(config, dtype=jnp.float64)
    t = jnp.arange(250, dtype=jnp.float64) * params.dt
    s = jnp.clip(t / 1.5, 0.0, 1.0)
    reach = (jnp.pi / 2) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    theta = jnp.zeros((250, 4)).at[:, 1].set(reach)
    omega = jnp.zeros((250, 4)).at[:, 1].set(jnp.gradient(reach, params.dt))
    nominal = srl_jax.nominal_from_samples(theta, omega, params.dt)
    plan = srl_jax.plan_offline(static, system, params, nominal, jax.random.key(0))
    for field in ("theta", "alpha", "moment_norm", "nominal_moment_norm"):
        arrays[f"plan_offline/{field}"] = np.asarray(getattr(plan, field))
    for name, case in (("paper", "1-1"), ("balance", "2-1")):
        config = srl_jax.load_config(ROOT / "configs" / f"{name}.yaml")
        best = srl_jax.optimum(config, case)
        for field in ("theta", "alpha", "moment_norm"):
            arrays[f"optimum/{name}/{case}/{field}"] = np.asarray(getattr(best, field))
    np.savez(out, **arrays)
    print(f"wrote {len(arrays)} arrays to {out} (srl_jax from {srl_jax.__file__})")


def compare(old: str, new: str) -> None:
    """The largest relative difference of each array; identical arrays say so."""
    a, b = np.load(old), np.load(new)
    identical = 0
    for key in a.files:
        x, y = a[key], b.get(key)
        if y is not None and np.array_equal(x, y, equal_nan=True):
            identical += 1
            continue
        if key not in b.files:
            print(f"{key}: missing in {new}")
            continue
        x, y = a[key], b[key]
        finite = np.isfinite(x) & np.isfinite(y)
        diff = np.abs(x[finite] - y[finite])
        rel = diff / np.maximum(np.abs(x[finite]), 1e-300)
        scale = max(np.max(np.abs(x[finite]), initial=0.0), 1e-300)
        print(
            f"{key}: max relative difference {rel.max():.3e} "
            f"(of the array's largest value: {diff.max() / scale:.3e})"
        )
    print(f"{identical} of {len(a.files)} arrays bit-identical")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the fingerprint here (.npz)")
    parser.add_argument("--compare", nargs=2, metavar=("OLD", "NEW"))
    args = parser.parse_args()
    if args.compare:
        compare(*args.compare)
    elif args.out:
        fingerprint(args.out)
    else:
        parser.error("give --out FILE or --compare OLD NEW")


if __name__ == "__main__":
    main()

"""Which formulation of the moment's hot loop is faster on this device (an experiment).

    python benchmarks/moment_formulation.py [--batch-log2 14]

srl_jax evaluates the compensating limbs' moment as features x basis
(``srl_jax.dynamics.moment_from_basis``, an einsum, i.e. a dot). This times the paper-episode
sweep throughput with that and with the same sum written as broadcast products and one
small reduction (which XLA can fuse into a single loop), in one run on one device.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

import srl_jax
import srl_jax.layer
from srl_jax.dynamics import moment_from_basis as dot_form
from srl_jax.sweeps import sweep_chunk


def fused_form(basis, theta, omega, alpha):
    c, s = jnp.cos(theta), jnp.sin(theta)
    w2 = omega**2
    features = (c, s, -alpha * s - w2 * c, alpha * c - w2 * s, alpha)
    terms = sum(f[..., None] * basis.basis[:, q, :] for q, f in enumerate(features))
    return basis.constant + jnp.sum(terms, axis=-2)


def throughput(static, system, params, batch: int) -> float:
    rep = lambda x: jnp.broadcast_to(x, (batch,) + jnp.shape(x))  # noqa: E731
    theta0 = jax.random.uniform(jax.random.key(0), (batch, 3), minval=-0.7, maxval=0.7)
    scen = srl_jax.Scenario(
        theta0, jnp.zeros_like(theta0), jnp.ones(batch, bool), theta0, jnp.zeros_like(theta0)
    )
    inputs = (
        jax.tree.map(rep, system),
        jax.tree.map(rep, params),
        scen,
        jax.random.split(jax.random.key(1), batch),
    )
    run = jax.jit(sweep_chunk, static_argnums=(0, 1, 2))
    jax.block_until_ready(run(static, False, batch, *inputs))
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        jax.block_until_ready(run(static, False, batch, *inputs))
        best = min(best, time.perf_counter() - start)
    return batch / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch-log2", type=int, default=14)
    args = parser.parse_args()
    config = srl_jax.load_config("configs/paper.yaml")
    static, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    rows = []
    for name, form in (("dot (einsum)", dot_form), ("fused (products + reduce)", fused_form)):
        srl_jax.layer.moment_from_basis = form
        rows.append((name, throughput(static, system, params, 2**args.batch_log2)))
    srl_jax.layer.moment_from_basis = dot_form
    print(f"{jax.devices()[0].device_kind}, batch 2^{args.batch_log2}, best of 3:")
    for name, rate in rows:
        print(f"  {name:<28} {rate:10.0f} episodes/s")


if __name__ == "__main__":
    main()

"""Which formulation of the moment's hot loop is fastest on this device (an experiment).

    python benchmarks/moment_formulation.py [--batch-log2 14] [--repeats 500]

srl_jax scores candidates with the compensating limbs' moment written component by
component as sums of products (``srl_jax.physics.dynamics.moment_components``). This times, in one
run on one device, that and two alternatives for the same features x basis sum: an einsum
(a batched dot) and broadcast products with one small reduction. For each: the median
latency of one control step (3,000 candidates, the paper system, jitted ``layer_step``)
and the paper-episode sweep throughput at batch 2^--batch-log2 (best of 3).

Each formulation is traced afresh for both figures (``jax.jit`` of a new lambda around
the step and around the sweep chunk's Python function ``sweep_chunk.__wrapped__``: JAX
caches traces by function, so jitting ``sweep_chunk`` again reuses its first trace and
every row would time the first formulation), and the run fails unless every formulation
was traced for each figure.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import srl_jax
import srl_jax.control.layer
from srl_jax.app.experiments import scenario_of
from srl_jax.app.sweeps import sweep_chunk
from srl_jax.control.rollout import paper_nominal
from srl_jax.physics.dynamics import moment_components


def _features(theta, omega, alpha):
    c, s = jnp.cos(theta), jnp.sin(theta)
    w2 = omega**2
    return c, s, -alpha * s - w2 * c, alpha * c - w2 * s, alpha


def dot_form(basis, theta, omega, alpha):
    features = jnp.stack(_features(theta, omega, alpha), axis=-1)
    m = basis.constant + jnp.einsum("...nf,nfk->...k", features, basis.basis)
    return tuple(jnp.moveaxis(m, -1, 0))


def reduce_form(basis, theta, omega, alpha):
    terms = sum(
        f[..., None] * basis.basis[:, q, :] for q, f in enumerate(_features(theta, omega, alpha))
    )
    m = basis.constant + jnp.sum(terms, axis=-2)
    return tuple(jnp.moveaxis(m, -1, 0))


FORMS = {
    "components (srl_jax)": moment_components,
    "dot (einsum)": dot_form,
    "products + reduce": reduce_form,
}
TRACED: dict[str, int] = {}


def _counting(name, form):
    """``form``, counting the traces it takes part in (a Python call happens only then)."""

    def counted(*args):
        TRACED[name] = TRACED.get(name, 0) + 1
        return form(*args)

    return counted


def step_latency(static, system, params, scenario, repeats: int) -> float:
    comp = jnp.asarray(static.compensating)
    nominal = paper_nominal(static, params, scenario, 1.0 + jnp.arange(2.0) * params.dt)
    theta, omega = nominal.theta[0, comp] + 0.1, nominal.omega[0, comp]
    state = srl_jax.LayerState(key=jax.random.key(1), previous=jnp.zeros(3))
    step = jax.jit(lambda s, th, om: srl_jax.layer_step(static, system, params, s, th, om, nominal))
    jax.block_until_ready(step(state, theta, omega))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(step(state, theta, omega))
        times.append(time.perf_counter() - start)
    return float(np.median(times))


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
    # A new function object, so a fresh trace: JAX caches traces by the Python function, so
    # neither jit(sweep_chunk) nor jit(sweep_chunk.__wrapped__) would trace again.
    run = jax.jit(lambda *a: sweep_chunk.__wrapped__(*a), static_argnums=(0, 1, 2))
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
    parser.add_argument("--repeats", type=int, default=500)
    args = parser.parse_args()
    config = srl_jax.load_config("configs/paper.yaml")
    static, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    scenario = scenario_of(config, "2-1")
    rows = []
    for name, form in FORMS.items():
        srl_jax.control.layer.moment_components = _counting(name, form)
        latency = step_latency(static, system, params, scenario, args.repeats)
        after_step = TRACED.get(name, 0)
        rate = throughput(static, system, params, 2**args.batch_log2)
        if after_step == 0 or TRACED.get(name, 0) == after_step:
            raise RuntimeError(
                f"{name}: not traced for the {'step' if after_step == 0 else 'sweep'}; "
                "the timing would be another formulation's"
            )
        rows.append((name, latency, rate))
    srl_jax.control.layer.moment_components = moment_components
    print(f"{jax.devices()[0].device_kind}, jax {jax.__version__}, one run:")
    rate_label = f"episodes/s at 2^{args.batch_log2}"
    print(f"  {'formulation':<24} {'step (ms, median)':>18} {rate_label:>22}")
    for name, latency, rate in rows:
        print(f"  {name:<24} {latency * 1e3:18.3f} {rate:22.0f}")


if __name__ == "__main__":
    main()

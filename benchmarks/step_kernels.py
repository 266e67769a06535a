"""The kernels one control step runs on XLA:CPU, per config: where a hedged step's time goes.

    python benchmarks/step_kernels.py [--steps 20]
        # output: printed (its lines go into benchmarks/results/step_kernels.log)

Each config's step (``benchmarks/planners.py``'s ``control_step``, as
``benchmarks/trunk.py --latency`` times it: configs/bending.yaml's predicted trunk, float32,
at step 5 of case 2-1's nominal) is compiled and called ``--steps`` times under
``jax.profiler.trace``; the trace's events name each kernel (XLA:CPU thunk) that ran. The
counts are the compiled program's, not the machine's: they are the same on every run of
one JAX version and srl_jax checkout (its times are not printed: a profiled run's, noisy,
they are ``benchmarks/trunk.py --latency``'s to give).
A kernel run at least P times a step (the plan filter's loop over the window's periods) is
"in the loop"; the others are the step's own. The kinds are the kernel names without their
numbers (``multiply_add_fusion.12`` -> ``multiply_add_fusion``); for each hedged config the
kinds it runs most more often than the unhedged step.

Run on another checkout (``PYTHONPATH=<checkout> python benchmarks/step_kernels.py``, from
outside the checkout) to compare its step with this one's.
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__":  # pinned before JAX starts, as the latency benchmarks are
    os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:1])

import argparse  # noqa: E402
import collections  # noqa: E402
import gzip  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import trunk  # noqa: E402
from planners import control_step  # noqa: E402

CONFIGS = {
    "predicted": lambda c: c,
    "predicted, hedge 2": lambda c: trunk.hedged_config(c, 2.0, trunk.DEFAULT_STRIDE),
    "predicted, prior": trunk.prior_config,
}
"""The configs, each from configs/bending.yaml (its predicted trunk)."""

SKIPPED = re.compile(r"^\$|^end:|Thunk|Threadpool|Pjit|Execut|ParseArguments|DevicePut")
"""Trace events that are not a kernel: Python frames, the executor's own spans."""


def step_kernels(name: str, steps: int) -> tuple[collections.Counter, int]:
    """(kernel runs per name, P) over ``steps`` calls."""
    import srl_jax
    from srl_jax.physics.sensing import sense_trunk

    config = CONFIGS[name](srl_jax.load_config(trunk.CONFIGS / "bending.yaml"))
    static, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    step = jax.jit(control_step(static, system, seen_at=True))
    p = params._replace(trunk=sense_trunk(params.trunk, static.n_steps, params.dt))
    scenario = srl_jax.app.experiments.scenario_of(config, "2-1", dtype=jnp.float32)
    state = srl_jax.init_layer(jax.random.key(0), 3, jnp.float32, config=static, params=p)
    zero = jnp.zeros(3, jnp.float32)
    args = (state, jnp.asarray(5), zero, zero, scenario, jnp.asarray(jnp.inf, jnp.float32), p)
    jax.block_until_ready(step(*args))  # compiled before the trace
    runs = collections.Counter()
    with tempfile.TemporaryDirectory() as where:
        with jax.profiler.trace(where, create_perfetto_trace=True):
            for _ in range(steps):
                jax.block_until_ready(step(*args))
        (path,) = Path(where).rglob("*.trace.json.gz")
        trace = json.load(gzip.open(path))
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    for event in events:
        if event.get("ph") == "X" and not SKIPPED.search(event["name"]):
            if not event["name"].startswith("while"):
                runs[event["name"]] += 1
    return runs, static.horizon


def _commit(where: Path) -> str:
    """The checkout's commit (with ``-dirty`` where it has changes), or ``unknown``."""
    try:
        out = subprocess.run(
            ["git", "-C", str(where), "describe", "--always", "--dirty", "--abbrev=7"],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return out.stdout.strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    import srl_jax

    print(f"# python benchmarks/step_kernels.py --steps {args.steps}")
    print(
        f"the kernels of one control step (XLA:CPU, jax {jax.__version__}, float32, "
        f"srl_jax at {_commit(Path(srl_jax.__file__).parent)}), per step: the step's own "
        "(run fewer than P times) and those in the filter's loop"
    )
    print(f"{'config':<20} {'own kernels':>11} {'in the loop':>11}")
    kinds = {}
    for name in CONFIGS:
        runs, periods = step_kernels(name, args.steps)
        own = [n for n in runs if runs[n] < periods * args.steps]
        loop = sum(runs[n] for n in runs if n not in own) / args.steps
        print(f"{name:<20} {sum(runs[n] for n in own) / args.steps:>11.0f} {loop:>11.0f}")
        kind = collections.Counter()
        for n in own:
            kind[re.sub(r"\.\d+$", "", n)] += runs[n] / args.steps
        kinds[name] = kind
    base = kinds["predicted"]
    for name, kind in kinds.items():
        if name == "predicted":
            continue
        more = sorted(((kind[k] - base[k], k) for k in kind), reverse=True)[:6]
        print(f"{name}: most added kinds " + ", ".join(f"{k} +{d:.0f}" for d, k in more if d > 0))


if __name__ == "__main__":
    main()

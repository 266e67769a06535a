"""Performance of srl_jax against what a user would otherwise write (issues 4 and 5).

    python benchmarks/performance.py [--max-batch-log2 6] [--repeats 200]
                                     [--python-repeats 20] [--cores N] [--out FILE]

On the paper system (configs/paper.yaml, 3,000 candidates, float32), in one run:

1. one control step: median latency over --repeats calls after warm-up (blocking on the
   outputs) of srl_jax's jitted layer step, its system closed over as a controller's fixed
   model (analytic and MJX backends; MJX with its default
   quadratic scoring and with inverse dynamics per candidate, ``exact``; and the MJX step of
   the 7-joint example configs/backpack_7dof.yaml, both ways), a NumPy vectorised
   implementation of the same algorithm, and a plain Python loop over the candidates
   (--python-repeats calls); the four are first checked to take the same step on the same
   candidates, on a state where the band and braking rules bind: the same feasibility
   mask, costs and choice (``check_agreement``; a mismatch raises, also under -O);
2. one whole episode (250 steps): srl_jax (one compiled call, both backends) vs 250 NumPy
   steps and 250 Python-loop steps;
3. sweep throughput: paper episodes (with their uncompensated twins) per second and
   candidate evaluations per second for batch sizes 2^0 .. 2^max (srl_jax.sweep_chunk over
   all local devices), plus the MJX backend at small batches;
4. FLOPs per candidate (XLA's cost analysis of one step / N) and, on a GPU, the fraction of
   its FP32 peak that the best throughput represents.

The table is printed last; numbers go to --out as JSON.

``--cores N`` pins the process to its first N CPU cores before JAX starts (JAX sizes its
CPU thread pool then), as a 1 kHz control loop pins its thread: at one step's size, waking
XLA's second thread costs more than it saves.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import platform
import sys
import time
from pathlib import Path


def _cores_from_argv(argv: list[str]) -> int | None:
    for i, arg in enumerate(argv):
        value = argv[i + 1] if arg == "--cores" and i + 1 < len(argv) else None
        if arg.startswith("--cores="):
            value = arg.split("=", 1)[1]
        if value is not None:
            try:
                return int(value)
            except ValueError:
                sys.exit(f"--cores: value {value!r} is not allowed; allowed: a whole number")
    return None


CORES = _cores_from_argv(sys.argv)
if CORES is not None:  # before JAX starts: it sizes its CPU thread pool from the affinity
    if not hasattr(os, "sched_setaffinity"):
        sys.exit("--cores: not supported on this platform (needs os.sched_setaffinity, Linux)")
    available = sorted(os.sched_getaffinity(0))
    if not 1 <= CORES <= len(available):
        sys.exit(f"--cores: value {CORES} is not allowed; allowed: 1 to {len(available)}")
    os.sched_setaffinity(0, available[:CORES])

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference_impl as ref  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.app.experiments import scenario_of  # noqa: E402
from srl_jax.app.sweeps import sweep_chunk  # noqa: E402
from srl_jax.control.rollout import paper_nominal  # noqa: E402
from srl_jax.physics.mjx_backend import mjx_system  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FP32_PEAK_TFLOPS = {"H100": 66.9, "H200": 66.9, "A100": 19.5}  # dense, non-tensor-core


def median_time(fn, repeats):
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


HELD_7DOF = {
    "planner.kind": "held",
    "planner.n_candidates": 3000,
    "planner.refine.steps": 0,
    "planner.plan.peak_guard": False,
}
"""configs/backpack_7dof.yaml's model with the paper's planner (its own planner is receding)."""


def _seven_joint_steps(repeats: int) -> tuple[float, float]:
    """The held planner's step on configs/backpack_7dof.yaml's model (7 compensating joints
    of a Kinova Gen3, 3,000 candidates, every candidate's joint forces checked against the
    actuator limits) at step 100 of case 2-1 uncompensated: the quadratic and the exact
    scoring. The planner's own step (``srl_jax.layer_step`` refuses the held planner on a
    model with actuator limits: it cannot keep them over an episode, benchmarks/limits.py;
    the step's work is the same)."""
    from srl_jax.planners import StepInputs, make_planner

    config = srl_jax.replace(
        srl_jax.load_config(ROOT / "configs" / "backpack_7dof.yaml"), HELD_7DOF
    )
    static, params = srl_jax.build_planner(config)
    msys = srl_jax.build_system(config)
    scenario = scenario_of(config, "2-2")
    comp, k = list(static.compensating), 100
    nominal = paper_nominal(static, params, scenario, (k + jnp.arange(2.0)) * params.dt)
    theta, omega = nominal.theta[0, comp], nominal.omega[0, comp]
    previous = nominal.alpha[0, comp]
    times = []
    for cfg in (static, dataclasses.replace(static, mjx_scoring="exact")):

        def run(key, th, om, cfg=cfg):
            inputs = StepInputs(
                cfg, msys, params, key, previous, (), th, om, nominal, jnp.asarray(1), None, None
            )
            return make_planner(cfg).step(inputs)[0].alpha

        step = jax.jit(run)
        args = (jax.random.key(1), theta, omega)
        reps = repeats if cfg is static else 5
        times.append(
            median_time(lambda step=step, args=args: jax.block_until_ready(step(*args)), reps)
        )
    return times[0], times[1]


class DisagreementError(RuntimeError):
    """Two implementations of the step disagree: the timings would compare different work."""


def check_agreement(static, system, msys, params, geo, nominal, theta, omega, nom1, dist):
    """The four implementations score the same candidates alike: mask, costs, choice.

    On a state moved onto the band's edge of limb 0 and moving outwards (so that the band
    and braking rules reject some candidates and accept others): the same feasibility
    mask, the same costs (Python vs NumPy to 1e-9, float32 srl_jax to 1e-5, MJX to 1e-4)
    and the same choice (each implementation's argmin costs, in float64, within 1e-5 of
    the least). Raises :class:`DisagreementError` (not ``assert``: kept under ``-O``).
    """
    a_max, delta, dt = float(params.alpha_max), float(params.delta_max), float(params.dt)
    theta = theta.copy()
    omega = omega.copy()
    th_nom0 = np.asarray(nominal.theta[0, list(static.compensating)], float)
    om_nom0 = np.asarray(nominal.omega[0, list(static.compensating)], float)
    theta[0] = th_nom0[0] + delta - 3e-4  # near the upper band edge ...
    omega[0] = om_nom0[0] + 0.01  # ... moving outwards
    rng = np.random.default_rng(0)
    cand = rng.uniform(-a_max, a_max, (256, 3))
    costs = {
        "Python loop": np.asarray(
            ref.python_costs(
                geo,
                cand,
                list(theta),
                list(omega),
                dist,
                (list(nom1[0]), list(nom1[1])),
                a_max,
                delta,
                dt,
            )
        ),
        "NumPy vectorised": ref.numpy_costs(geo, cand, theta, omega, dist, nom1, a_max, delta, dt),
    }
    args = (jnp.asarray(theta, jnp.float32), jnp.asarray(omega, jnp.float32), nominal)
    for name, sysm in (("srl_jax (analytic)", system), ("srl_jax (mjx)", msys)):
        scores = srl_jax.score_candidates(
            static, sysm, params, *args, jnp.asarray(cand, jnp.float32)
        )
        costs[name] = np.asarray(scores, float)
    reference = costs["NumPy vectorised"]
    mask = np.isfinite(reference)
    if mask.all() or not mask.any():
        raise DisagreementError(
            f"the check state makes {int(mask.sum())} of {mask.size} candidates feasible: it "
            "must make the rules bind (some feasible, some not)"
        )
    tolerance = {"Python loop": 1e-9, "srl_jax (analytic)": 1e-5, "srl_jax (mjx)": 1e-4}
    best = reference[mask].min()
    for name, got in costs.items():
        if name == "NumPy vectorised":
            continue
        if not np.array_equal(np.isfinite(got), mask):
            diff = np.flatnonzero(np.isfinite(got) != mask)
            raise DisagreementError(f"{name}: feasibility differs from NumPy's at {diff[:10]}")
        rel = np.max(np.abs(got[mask] / reference[mask] - 1.0))
        if rel > tolerance[name]:
            raise DisagreementError(f"{name}: costs differ from NumPy's by {rel:.2e} relative")
        chosen = int(np.argmin(got))
        if reference[chosen] > best * (1 + 1e-5):
            raise DisagreementError(
                f"{name}: chooses candidate {chosen} (cost {reference[chosen]:.9g} N m), "
                f"NumPy's least is {best:.9g} N m"
            )
    print(
        f"agreement: {int(mask.sum())} of {mask.size} candidates feasible in all four; costs "
        "and choice agree (Python 1e-9, srl_jax 1e-5, MJX 1e-4 of NumPy's)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-batch-log2", type=int, default=6)
    parser.add_argument("--mjx-max-batch-log2", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--python-repeats", type=int, default=20)
    parser.add_argument("--microbatch", type=int, default=16384)
    parser.add_argument("--min-batch-log2", type=int, default=0)
    parser.add_argument(
        "--prng",
        choices=("threefry2x32", "rbg", "unsafe_rbg"),
        default="threefry2x32",
        help="JAX's PRNG implementation (default: JAX's default, threefry)",
    )
    parser.add_argument(
        "--cores", type=int, default=None, help="pin the process to this many CPU cores"
    )
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    jax.config.update("jax_default_prng_impl", args.prng)  # an edge: this script only

    device = jax.devices()[0]
    kind = getattr(device, "device_kind", str(device))
    config = srl_jax.load_config(ROOT / "configs" / "paper.yaml")
    static, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    msys = mjx_system(system)
    scenario = scenario_of(config, "2-1")
    n = static.n_candidates
    rows: list[dict] = []

    # --- the state of step 100 of case 2-1, for the single-step timings ----------------
    k, dt = 100, float(params.dt)
    online = srl_jax.episode(static, system, params, scenario, jax.random.key(0))
    comp = list(static.compensating)
    theta = np.asarray(online.theta[k, comp], float)
    omega = np.asarray(online.omega[k, comp], float)
    previous = np.asarray(online.alpha[k - 1, comp], float)
    j = jnp.arange(2, dtype=jnp.float32)
    nominal = paper_nominal(static, params, scenario, k * params.dt + j * params.dt)
    nom1 = (np.asarray(nominal.theta[1, comp], float), np.asarray(nominal.omega[1, comp], float))
    dist = [float(nominal.theta[1, 1]), float(nominal.omega[1, 1]), float(nominal.alpha[1, 1])]
    a_max, delta = float(params.alpha_max), float(params.delta_max)
    geo = ref.PaperGeometry(system, comp, static.disturbing)

    # --- 0. the four implementations take the same step on the same candidates ----------
    check_agreement(static, system, msys, params, geo, nominal, theta, omega, nom1, dist)

    # --- 1. one control step -----------------------------------------------------------
    state = srl_jax.LayerState(key=jax.random.key(1), previous=jnp.asarray(previous, jnp.float32))
    th_j, om_j = jnp.asarray(theta, jnp.float32), jnp.asarray(omega, jnp.float32)

    # A controller's model is fixed: each step closes over its system (an MJX model passed
    # as an argument would cost its 124 arrays' dispatch on every call).
    def fixed_step(cfg, sysm):
        return jax.jit(lambda s, th, om: srl_jax.layer_step(cfg, sysm, params, s, th, om, nominal))

    step = fixed_step(static, system)
    t_jax = median_time(lambda: jax.block_until_ready(step(state, th_j, om_j)), args.repeats)
    step_mjx = fixed_step(static, msys)
    t_mjx = median_time(lambda: jax.block_until_ready(step_mjx(state, th_j, om_j)), args.repeats)
    exact = dataclasses.replace(static, mjx_scoring="exact")  # inverse dynamics per candidate
    step_exact = fixed_step(exact, msys)
    t_mjx_exact = median_time(lambda: jax.block_until_ready(step_exact(state, th_j, om_j)), 10)
    t_arm, t_arm_exact = _seven_joint_steps(args.repeats)
    rng = np.random.default_rng(1)

    step_args = (geo, rng, n, theta, omega, dist, nom1, previous, a_max, delta, dt)
    t_np = median_time(functools.partial(ref.numpy_step, *step_args), args.repeats)
    t_py = median_time(functools.partial(ref.python_step, *step_args), args.python_repeats)
    rows += [
        dict(what="control step", impl="srl_jax (analytic, jit)", seconds=t_jax),
        dict(what="control step", impl="srl_jax (mjx, jit)", seconds=t_mjx),
        dict(what="control step", impl="srl_jax (mjx exact, jit)", seconds=t_mjx_exact),
        dict(what="7-joint step", impl="srl_jax (mjx, jit)", seconds=t_arm),
        dict(what="7-joint step", impl="srl_jax (mjx exact, jit)", seconds=t_arm_exact),
        dict(what="control step", impl="NumPy vectorised", seconds=t_np),
        dict(what="control step", impl="Python loop", seconds=t_py),
    ]
    cost = step.lower(state, th_j, om_j).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    flops_per_candidate = float(cost.get("flops", float("nan"))) / n

    # --- 2. one episode ------------------------------------------------------------------
    key = jax.random.key(0)
    t_ep = median_time(
        lambda: jax.block_until_ready(
            srl_jax.episode(static, system, params, scenario, key).moment_norm
        ),
        20,
    )
    mjx_static = static
    t_ep_mjx = median_time(
        lambda: jax.block_until_ready(
            srl_jax.episode(mjx_static, msys, params, scenario, key).moment_norm
        ),
        3,
    )
    rows += [
        dict(what="episode (250 steps)", impl="srl_jax (analytic, jit)", seconds=t_ep),
        dict(what="episode (250 steps)", impl="srl_jax (mjx, jit)", seconds=t_ep_mjx),
        dict(what="episode (250 steps)", impl="NumPy vectorised (250 steps)", seconds=250 * t_np),
        dict(what="episode (250 steps)", impl="Python loop (250 steps)", seconds=250 * t_py),
    ]
    # (The NumPy and Python episodes are 250 of the timed steps: a step's work does not
    # depend on the state, so this is their episode time without Python-side bookkeeping.)

    # --- 3. sweep throughput -------------------------------------------------------------
    devices = jax.local_devices()
    mesh = jax.sharding.Mesh(np.asarray(devices), ("episodes",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("episodes"))
    best_rate = 0.0
    for backend, top in (("analytic", args.max_batch_log2), ("mjx", args.mjx_max_batch_log2)):
        sysm = system if backend == "analytic" else msys
        first = args.min_batch_log2 if backend == "analytic" else 0
        for log2 in range(first, top + 1):
            batch = 2**log2
            if batch % len(devices) and batch >= len(devices):
                continue
            rep = lambda x, b=batch: jnp.broadcast_to(x, (b,) + jnp.shape(x))  # noqa: E731
            sys_b = jax.tree.map(rep, sysm) if backend == "analytic" else None
            params_b = jax.tree.map(rep, params)
            theta0 = jnp.asarray(
                np.radians(np.random.default_rng(log2).uniform(-40, 40, (batch, 3))), jnp.float32
            )
            scen_b = srl_jax.Scenario(
                theta0,
                jnp.zeros_like(theta0),
                jnp.ones(batch, bool),
                theta0,
                jnp.zeros_like(theta0),
            )
            keys = jax.random.split(jax.random.key(2), batch)
            micro = min(batch, args.microbatch)
            if backend == "analytic":
                inputs = (sys_b, params_b, scen_b, keys)
                if batch >= len(devices) and len(devices) > 1:
                    inputs = jax.device_put(inputs, sharding)
                run = lambda inputs=inputs, micro=micro: jax.block_until_ready(  # noqa: E731
                    sweep_chunk(static, False, micro, *inputs)
                )
            else:
                fn = jax.jit(
                    jax.vmap(
                        lambda p, s, kk: srl_jax.rollout(static, msys, p, s, kk).moment_norm.max()
                    )
                )
                run = lambda fn=fn, p=params_b, s=scen_b, kk=keys: jax.block_until_ready(  # noqa: E731
                    fn(p, s, kk)
                )
            seconds = median_time(run, 3 if batch * 250 * n < 1e10 else 1)
            rate = batch / seconds
            if backend == "analytic":
                best_rate = max(best_rate, rate)
            rows.append(
                dict(
                    what=f"sweep, batch 2^{log2}",
                    impl=f"srl_jax ({backend})",
                    seconds=seconds,
                    episodes_per_s=rate,
                    candidates_per_s=rate * 250 * n,
                )
            )
            print(f"{backend} batch 2^{log2}: {rate:.1f} episodes/s", flush=True)

    peak = next((v for k_, v in FP32_PEAK_TFLOPS.items() if k_ in kind), None)
    achieved = best_rate * 250 * n * flops_per_candidate
    meta = dict(
        device=kind,
        cpu_cores=len(os.sched_getaffinity(0))
        if hasattr(os, "sched_getaffinity")
        else os.cpu_count(),
        n_devices=len(devices),
        platform=platform.machine(),
        jax=jax.__version__,
        candidates=n,
        flops_per_candidate=flops_per_candidate,
        best_episodes_per_s=best_rate,
        achieved_tflops=achieved / 1e12,
        fp32_peak_tflops=peak,
        fraction_of_fp32_peak=None if peak is None else achieved / (peak * 1e12),
    )
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(dict(meta=meta, rows=rows), indent=2) + "\n")

    base = {r["what"]: r["seconds"] for r in rows if r["impl"].startswith("srl_jax (analytic")}
    base["7-joint step"] = base["control step"]  # against the paper system's analytic step
    print(
        f"\nperformance on {kind} x{len(devices)} ({platform.machine()}, "
        f"{meta['cpu_cores']} CPU cores), jax {jax.__version__}, float32, {n} candidates, "
        f"PRNG {args.prng}"
    )
    print(
        f"{'what':<22} {'implementation':<30} {'time':>12} {'x srl_jax':>10} "
        f"{'episodes/s':>12} {'cand. evals/s':>14}"
    )
    for r in rows:
        ratio = r["seconds"] / base[r["what"]] if r["what"] in base else float("nan")
        eps = f"{r['episodes_per_s']:.1f}" if "episodes_per_s" in r else ""
        cps = f"{r['candidates_per_s']:.3g}" if "candidates_per_s" in r else ""
        print(
            f"{r['what']:<22} {r['impl']:<30} {1e3 * r['seconds']:>10.3f}ms {ratio:>10.1f} "
            f"{eps:>12} {cps:>14}"
        )
    frac = meta["fraction_of_fp32_peak"]
    print(
        f"XLA FLOPs per candidate: {flops_per_candidate:.0f}; best throughput "
        f"{best_rate:.0f} episodes/s = {achieved / 1e12:.3f} TFLOP/s"
        + ("" if frac is None else f" = {100 * frac:.2f} % of the FP32 peak ({peak} TFLOP/s)")
    )


if __name__ == "__main__":
    main()

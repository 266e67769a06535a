"""Online planners against the offline optimum (issue 12): one command, one table.

    python benchmarks/planners.py [--states 200] [--seed 0] [--planner-seeds 3]
                                  [--out benchmarks/results/planners.json]

The evaluation set: ``--states`` random start states drawn (seeded) as in
configs/sweeps/random_100k.yaml (angles of limbs #1, #3, #4 in [-60, 60], [-90, 30],
[-60, 60] deg, rates in +-20 deg/s, limbs at 10 %BM), the paper's cases 1-1 and 2-1, and
(``--two-joint``, a run of its own) configs/two_joint.yaml's compensated cases through the
MJX backend, where the paper planner and the recommended one are compared with the offline
optimum.

``--throughput LOG2`` measures only episodes/s of the paper and the recommended planner
on the default device (a GPU where there is one), batches of 2^12, 2^14, .. 2^LOG2.

For every planner (float32, seed 0): mean |M| over the offline optimum's (mean, median,
95th percentile, worst over the random set; the paper's cases apart), the share of episodes
whose mean or max |M| is above the uncompensated episode's, the largest deviation from the
nominal, steps outside the band, fallback steps, the latency of one control step on one CPU
core (median and 99th percentile over every step of a few episodes, each jitted step
blocked on; measured in a child process pinned to one core before JAX starts), and
episodes/s of the whole set as one vmapped, jitted call (second call, blocked on).

The main table is PRNG seed 0's. The planners of ``SEEDED`` (the paper's, the refined
paper planner, and the receding ones: sampling, gradient, the recommended hybrid) run
again with seeds 1 .. ``--planner-seeds`` - 1, and a second table gives, per planner,
the range over the seeds of the mean, p95 and worst ratio, of the cases' ratios and of the
share above uncompensated, so that a gap between two planners can be told from seed noise.

The offline optimum (float64, :mod:`srl_jax.control.offline`) starts from no compensation and from
the best online plan of any planner here, so no online plan can beat it unless the
optimiser fails; the table reports the smallest ratio so that such a failure shows.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

if "--latency-child" in sys.argv:  # pinned before JAX starts (it sizes its thread pool)
    os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:1])

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import srl_jax  # noqa: E402
from srl_jax.app.experiments import scenario_of  # noqa: E402
from srl_jax.control.rollout import (  # noqa: E402
    paper_nominal,
    rollout,
    sensed_bound,
    sensed_peak,
    uncompensated,
    uncompensated_peak,
)
from srl_jax.core.types import Scenario  # noqa: E402

CONFIGS = ROOT / "configs"
RECOMMENDED = "rh_hybrid (recommended)"
SEEDED = ("paper (held, random)", "held + refine (adam)", "rh_sampling", "rh_gradient", RECOMMENDED)
"""The planners run with every seed of ``--planner-seeds`` (the others with seed 0 only)."""


def planners(paper_static, recommended_static) -> dict:
    """Name -> static PlannerConfig of every planner compared.

    The receding-horizon rows share the recommended plan (window, knots, probes) and
    differ in the search, or in the one setting their name gives.
    """
    rec = recommended_static
    rh = lambda **kw: dataclasses.replace(rec, **kw)  # noqa: E731
    return {
        "paper (held, random)": paper_static,
        "held + refine (adam)": dataclasses.replace(paper_static, refine_steps=10),
        "held mppi": dataclasses.replace(paper_static, sampler="mppi"),
        "held cem": dataclasses.replace(paper_static, sampler="cem"),
        "rh_sampling": rh(kind="rh_sampling", n_candidates=32),
        "rh_mppi": rh(kind="rh_mppi", n_candidates=32),
        "rh_cem": rh(kind="rh_cem", n_candidates=32),
        "rh_gradient": rh(kind="rh_gradient"),
        RECOMMENDED: rec,
        "rh_hybrid, no probes": rh(probe_fraction=0.0),
        "rh_hybrid, zoh knots": rh(interpolation="zoh"),
        "rh_hybrid, linear knots": rh(interpolation="linear"),
        "rh_hybrid, zoh, no probes": rh(interpolation="zoh", probe_fraction=0.0),
        "rh_hybrid, horizon 1 s": rh(horizon=100),
        "rh_hybrid, horizon 0.25 s": rh(horizon=25),
    }


def random_states(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Start angles and rates (rad, rad/s), (n, 3) each, as random_100k.yaml draws them."""
    rng = np.random.default_rng(seed)
    theta = np.stack(
        [rng.uniform(-60, 60, n), rng.uniform(-90, 30, n), rng.uniform(-60, 60, n)], axis=1
    )
    omega = rng.uniform(-20, 20, (n, 3))
    return np.radians(theta), np.radians(omega)


def scenarios(config, theta, omega, dtype) -> Scenario:
    """The random states and the paper's cases 1-1 and 2-1, stacked."""
    cases = [scenario_of(config, c, dtype=dtype) for c in ("1-1", "2-1")]
    th = np.concatenate([theta, [np.asarray(c.theta0) for c in cases]])
    om = np.concatenate([omega, [np.asarray(c.omega0) for c in cases]])
    return jax.vmap(lambda a, b: Scenario.on_nominal(a, b, True))(
        jnp.asarray(th, dtype), jnp.asarray(om, dtype)
    )


def run_planner(static, system, params, batch: Scenario, key):
    """Every episode of the batch (vmapped, one jitted call) and its episodes/s.

    Compiled ahead of time, then run once, timed, blocking on the result.
    """
    fn = jax.jit(jax.vmap(lambda s: rollout(static, system, params, s, key)))
    compiled = fn.lower(batch).compile()
    start = time.perf_counter()
    result = jax.block_until_ready(compiled(batch))
    seconds = time.perf_counter() - start
    return jax.tree.map(np.asarray, result), batch.theta0.shape[0] / seconds


_OPTIMUM_CACHE: dict = {}


def optimum_of(args) -> tuple[float, float, float]:
    """Mean and max |M| and violation of the offline optimum (float64) of one scenario.

    ``args``: (config path, theta0, omega0, starts (S, T, c)). Each start is solved on its
    own (vmapping the line-searched solver over starts is slower on a CPU) and the best
    feasible one is kept.
    """
    from srl_jax.control.offline import VIOLATION_TOLERANCE, OptimumSettings, solve_optimum
    from srl_jax.control.rollout import evaluate_plan

    path, theta0, omega0, starts = args
    with jax.enable_x64(True):
        if path not in _OPTIMUM_CACHE:
            config = srl_jax.load_config(path)
            static, params = srl_jax.build_planner(config, dtype=jnp.float64)
            _OPTIMUM_CACHE[path] = static, params, srl_jax.build_system(config, dtype=jnp.float64)
        static, params, system = _OPTIMUM_CACHE[path]
        scenario = Scenario.on_nominal(theta0, omega0, True, dtype=jnp.float64)
        best = None
        for start in starts:
            plan, value, violation = solve_optimum(
                static, OptimumSettings(), system, params, scenario, jnp.asarray(start)
            )
            ok = float(violation) <= VIOLATION_TOLERANCE
            key = (not ok, float(value) if ok else float(violation))
            if best is None or key < best[0]:
                best = key, plan, float(violation)
        norm = np.asarray(evaluate_plan(static, system, params, scenario, best[1]).moment_norm)
        return float(norm.mean()), float(norm.max()), best[2]


def ratio_summary(ratio: np.ndarray, rand: slice) -> dict:
    """Median, p95, worst and min of mean |M| / the optimum's over the random states
    (``rand``), and the ratios of the paper's cases 1-1 and 2-1 (the last two episodes)."""
    return dict(
        ratio_median=float(np.median(ratio[rand])),
        ratio_p95=float(np.percentile(ratio[rand], 95)),
        ratio_worst=float(ratio[rand].max()),
        ratio_min=float(ratio[rand].min()),
        ratio_case_1_1=float(ratio[-2]),
        ratio_case_2_1=float(ratio[-1]),
    )


def _pinned_worker_init() -> None:
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, [cores[os.getpid() % len(cores)]])


def optima(path, theta0, omega0, starts, workers: int) -> np.ndarray:
    """(n, 3): mean, max |M| and violation of the optimum of every scenario, in parallel."""
    import concurrent.futures
    import multiprocessing

    jobs = [(str(path), theta0[i], omega0[i], starts[i]) for i in range(len(theta0))]
    context = multiprocessing.get_context("spawn")
    out = []
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(
        workers, mp_context=context, initializer=_pinned_worker_init
    ) as pool:
        for i, row in enumerate(pool.map(optimum_of, jobs)):
            out.append(row)
            if (i + 1) % 20 == 0 or i + 1 == len(jobs):
                print(
                    f"optimum {i + 1}/{len(jobs)} ({time.perf_counter() - start:.0f} s)", flush=True
                )
    return np.asarray(out)


def control_step(static, system, seen_at: bool = False, sensed_guard: bool = False):
    """The timed control step: ``control(state, k, dev, v, scenario, peak, params)``.

    One step as a controller makes it once a period: the nominal over the step's window
    (from step ``k``), the layer's step from the compensating limbs' state (the nominal
    plus ``dev``, ``v``), and that state advanced by the applied acceleration's extra part.
    ``seen_at``: the nominal as seen at the step's time (a trunk or a disturbance known only
    up to now: ``wearer.sensing``); else the whole nominal, as known in advance.
    ``benchmarks/trunk.py`` times the same step. ``sensed_guard``: the step's peak bound
    computed in it, as the rollout's with ``plan.sensed_guard``
    (:func:`srl_jax.control.rollout.sensed_bound`; ``peak`` unused), the largest |M| now of
    the uncompensated twin so far carried beside the layer's state (``state``: the pair).
    """
    comp = jnp.asarray(static.compensating)
    j = jnp.arange(static.horizon + 1, dtype=jnp.float32)

    def control(state, k, dev, v, scenario, peak, params):
        t_k = k.astype(jnp.float32) * params.dt
        seen = dict(seen_at=t_k) if seen_at else {}
        nominal = paper_nominal(static, params, scenario, t_k + j * params.dt, **seen)
        th, om = nominal.theta[0, comp] + dev, nominal.omega[0, comp] + v
        if sensed_guard:
            state, so_far = state
            peak_at = sensed_peak(static, system, params, scenario)
            peak, so_far = sensed_bound(peak_at, k, nominal, so_far)
        alpha, state, _ = srl_jax.layer_step(
            static, system, params, state, th, om, nominal, True, static.n_steps - k, peak=peak
        )
        extra = alpha - nominal.alpha[0, comp]
        dt = params.dt
        if sensed_guard:
            state = (state, so_far)
        return state, dev + v * dt + 0.5 * extra * dt**2, v + extra * dt

    return control


def scanned_steps(control, n_steps: int):
    """``control``'s steps over an episode in one compiled call (``lax.scan``)."""

    @jax.jit
    def scanned(state, dev, v, *args):
        def body(carry, k):
            return control(carry[0], k, *carry[1:], *args), None

        return jax.lax.scan(body, (state, dev, v), jnp.arange(n_steps))[0]

    return scanned


def time_episode(step, scanned, state, dev, v, args, n_steps: int, in_a_scan: bool):
    """(seconds of each of an episode's steps called one by one, seconds a step in a scan).

    ``step`` and ``scanned`` (None without ``in_a_scan``) take ``(state, [k,] dev, v,
    *args)``. Each timed call includes turning the step index into an array, as a
    controller passing its period's index pays it. Both are compiled before timing.
    """
    start_state, zero = state, jnp.zeros_like(dev)
    jax.block_until_ready(step(state, jnp.asarray(0), dev, v, *args))  # compile
    times = []
    for k in range(n_steps):
        start = time.perf_counter()
        state, dev, v = jax.block_until_ready(step(state, jnp.asarray(k), dev, v, *args))
        times.append(time.perf_counter() - start)
    if not in_a_scan:
        return times, None
    jax.block_until_ready(scanned(start_state, zero, zero, *args))  # compile
    start = time.perf_counter()
    jax.block_until_ready(scanned(start_state, zero, zero, *args))
    return times, (time.perf_counter() - start) / n_steps


def latency(
    static_name: str,
    n_episodes: int = 3,
    config_name: str = "recommended.yaml",
    in_a_scan: bool = False,
) -> dict:
    """Median and 99th percentile (ms) of one control step, every step of a few episodes.

    Each step is one jitted call from Python, as a controller makes it once a period.
    ``in_a_scan``: also ``scan_ms``, the median over the episodes of the same steps run in
    one compiled call (``lax.scan``), the step's compute without the per-call dispatch.
    The config's parameters are constants of both compiled programs.

    ``config_name``: the config whose system, parameters and loads the step runs on
    (benchmarks/loads.py times configs/handover.yaml and drilling.yaml with it).
    """
    config = srl_jax.load_config(CONFIGS / config_name)
    base, params = srl_jax.build_planner(config)
    paper_static, _ = srl_jax.build_planner(srl_jax.load_config(CONFIGS / "paper.yaml"))
    static = planners(paper_static, base)[static_name]
    system = srl_jax.build_system(config)
    theta, omega = random_states(n_episodes, 1)
    control = functools.partial(control_step(static, system), params=params)
    step, scanned = jax.jit(control), scanned_steps(control, static.n_steps)
    times, scans = [], []
    for e in range(n_episodes):
        scenario = Scenario.on_nominal(theta[e], omega[e], True, dtype=jnp.float32)
        c = len(static.compensating)  # 3, or 2 in configs/drilling.yaml
        state = srl_jax.init_layer(jax.random.key(e), c, jnp.float32, config=static, params=params)
        dev = v = jnp.zeros(c, jnp.float32)
        # The peak guard's bound, computed once before the episode (as the rollout does).
        peak = uncompensated_peak(static, system, params, scenario) if static.peak_guard else None
        step_times, scan_time = time_episode(
            step, scanned, state, dev, v, (scenario, peak), static.n_steps, in_a_scan
        )
        times.extend(step_times)
        scans.append(scan_time)
    ms = 1e3 * np.asarray(times)
    out = dict(median_ms=float(np.median(ms)), p99_ms=float(np.percentile(ms, 99)))
    if in_a_scan:
        out["scan_ms"] = float(1e3 * np.median(scans))
    return out


def latency_in_child(
    name: str, n_episodes: int = 3, in_a_scan: bool = False, xla_flags: str = ""
) -> dict:
    """:func:`latency` in a child process pinned to one CPU core.

    ``xla_flags`` are added to the child's ``XLA_FLAGS`` (XLA reads them once, when its CPU
    client starts, so a setting of theirs needs a process of its own).
    """
    flags = f"{os.environ.get('XLA_FLAGS', '')} {xla_flags}".strip()
    command = [sys.executable, __file__, "--latency-child", name]
    command += ["--latency-episodes", str(n_episodes)] + ["--latency-in-scan"] * in_a_scan
    out = subprocess.run(
        command,
        env=dict(os.environ, XLA_FLAGS=flags),
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        raise RuntimeError(f"latency of {name!r} failed: {out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def two_joint_rows(with_optimum: bool) -> list[dict]:
    """The MJX two-joint config's compensated cases: paper planner vs recommended.

    The offline optimum through MJX is slow on a CPU (a case did not finish in 15 minutes
    on a 2-core one), so it is computed only with ``with_optimum``.
    """
    config = srl_jax.load_config(CONFIGS / "two_joint.yaml")
    base, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    rec_cfg = srl_jax.load_config(CONFIGS / "recommended.yaml")
    rec, rec_params = srl_jax.build_planner(rec_cfg)
    # The recommended planner's settings on the two-joint system (its joints and limits).
    rec = dataclasses.replace(
        base,
        kind=rec.kind,
        horizon=rec.horizon,
        knot_periods=rec.knot_periods,
        n_candidates=rec.n_candidates,
        refine_steps=rec.refine_steps,
        refine_optimizer=rec.refine_optimizer,
        interpolation=rec.interpolation,
        probe_fraction=rec.probe_fraction,
    )
    params_rec = params._replace(
        sampler_std=rec_params.sampler_std, refine_learning_rate=rec_params.refine_learning_rate
    )
    rows = []
    comp = np.asarray(base.compensating)
    for case, spec in config.cases.items():
        if not spec.compensate:
            continue
        scenario = scenario_of(config, case)
        off = uncompensated(base, system, params, scenario)
        best = srl_jax.optimum(config, case) if with_optimum else None
        for name, static, prm in (
            ("paper (held, random)", base, params),
            (RECOMMENDED, rec, params_rec),
        ):
            r = srl_jax.episode(static, system, prm, scenario, jax.random.key(0))
            norm = np.asarray(r.moment_norm)
            dev = np.abs(np.asarray(r.theta - r.theta_nominal))[:, comp]
            rows.append(
                dict(
                    case=f"two_joint {case}",
                    planner=name,
                    mean=float(norm.mean()),
                    max=float(norm.max()),
                    mean_off=float(np.mean(off.moment_norm)),
                    max_off=float(np.max(off.moment_norm)),
                    optimum_mean=None if best is None else float(np.mean(best.moment_norm)),
                    fallback=int(np.sum(r.fallback)),
                    outside=int(np.sum(np.any(dev > np.asarray(prm.delta_max) + 1e-6, axis=-1))),
                )
            )
            print(f"two_joint {case} {name}: mean {norm.mean():.3f}", flush=True)
    return rows


def throughput(max_log2: int) -> None:
    """Episodes/s of the paper and the recommended planner on the default device."""
    paper_cfg = srl_jax.load_config(CONFIGS / "paper.yaml")
    rec_cfg = srl_jax.load_config(CONFIGS / "recommended.yaml")
    system = srl_jax.build_system(paper_cfg)
    rows = []
    for name, cfg in (("paper (held, random)", paper_cfg), (RECOMMENDED, rec_cfg)):
        static, prm = srl_jax.build_planner(cfg)
        for log2 in range(12, max_log2 + 1, 2):
            theta, omega = random_states(2**log2, log2)
            batch = jax.vmap(lambda a, b: Scenario.on_nominal(a, b, True))(
                jnp.asarray(theta, jnp.float32), jnp.asarray(omega, jnp.float32)
            )
            _, eps = run_planner(static, system, prm, batch, jax.random.key(0))
            rows.append(dict(planner=name, batch=2**log2, episodes_per_s=eps))
            print(
                f"{jax.devices()[0]} {name:<26} batch 2^{log2}: {eps:,.0f} episodes/s", flush=True
            )
    print(json.dumps(dict(device=str(jax.devices()[0]), jax=jax.__version__, rows=rows)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=200, help="random start states")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random states")
    parser.add_argument(
        "--planner-seeds", type=int, default=3, help="PRNG seeds 0.. of every planner's draws"
    )
    parser.add_argument(
        "--two-joint",
        action="store_true",
        help="only configs/two_joint.yaml's compensated cases (MJX): paper vs recommended",
    )
    parser.add_argument(
        "--two-joint-optimum", action="store_true", help="with --two-joint: the optimum too"
    )
    parser.add_argument("--no-latency", action="store_true", help="skip the one-core latency")
    parser.add_argument("--workers", type=int, default=2, help="processes for the optima")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "planners.json"))
    parser.add_argument("--latency-child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--latency-episodes", type=int, default=3, help=argparse.SUPPRESS)
    parser.add_argument("--latency-in-scan", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument(
        "--throughput",
        type=int,
        default=None,
        metavar="LOG2",
        help="only episodes/s of the paper and recommended planners, batches 2^12, 2^14, .. 2^LOG2",
    )
    args = parser.parse_args()
    if args.throughput is not None:
        throughput(args.throughput)
        return
    if args.two_joint:
        rows = two_joint_rows(args.two_joint_optimum)
        Path(args.out).write_text(json.dumps(dict(two_joint=rows), indent=2) + "\n")
        print_table(None, [], rows)
        return
    if args.latency_child is not None:
        timed = latency(args.latency_child, args.latency_episodes, in_a_scan=args.latency_in_scan)
        print(json.dumps(timed))
        return

    paper_cfg = srl_jax.load_config(CONFIGS / "paper.yaml")
    rec_cfg = srl_jax.load_config(CONFIGS / "recommended.yaml")
    paper_static, params = srl_jax.build_planner(paper_cfg)
    rec_static, rec_params = srl_jax.build_planner(rec_cfg)
    system = srl_jax.build_system(paper_cfg)
    theta, omega = random_states(args.states, args.seed)
    batch = scenarios(paper_cfg, theta, omega, jnp.float32)
    n = batch.theta0.shape[0]
    labels = [f"random {i}" for i in range(args.states)] + ["case 1-1", "case 2-1"]
    key = jax.random.key(0)
    off = jax.tree.map(
        np.asarray,
        jax.jit(jax.vmap(lambda s: uncompensated(paper_static, system, params, s)))(batch),
    )
    mean_off, max_off = off.moment_norm.mean(1), off.moment_norm.max(1)
    comp = np.asarray(paper_static.compensating)

    results, seeded = {}, {}
    for name, static in planners(paper_static, rec_static).items():
        prm = params if static.kind == "held" else rec_params
        res, eps = run_planner(static, system, prm, batch, key)
        seeded[name] = []
        for seed in range(1, args.planner_seeds if name in SEEDED else 1):
            again = run_planner(static, system, prm, batch, jax.random.key(seed))[0]
            seeded[name].append(dict(mean=again.moment_norm.mean(1), max=again.moment_norm.max(1)))
        dev = np.abs(res.theta - res.theta_nominal)[..., comp]
        results[name] = dict(
            mean=res.moment_norm.mean(1),
            max=res.moment_norm.max(1),
            max_dev_deg=float(np.degrees(dev.max())),
            outside=int(np.sum(np.any(dev > float(params.delta_max) + 1e-6, -1))),
            fallback=int(res.fallback.sum()),
            episodes_per_s=eps,
            alpha=res.alpha[..., comp],
        )
        print(
            f"{name}: median mean|M| {np.median(results[name]['mean']):.3f}, {eps:.1f} episodes/s",
            flush=True,
        )

    # The offline optimum from no compensation and from the best online plan of any planner.
    means = np.stack([r["mean"] for r in results.values()])
    best_online = means.argmin(0)
    names = list(results)
    plans = np.stack([results[names[best_online[i]]]["alpha"][i] for i in range(n)])
    starts = np.stack([np.zeros_like(plans), plans], axis=1).astype(np.float64)
    table = optima(
        CONFIGS / "paper.yaml",
        np.asarray(batch.theta0, np.float64),
        np.asarray(batch.omega0, np.float64),
        starts,
        args.workers,
    )
    opt_mean = table[:, 0]
    for i in np.flatnonzero(table[:, 2] > 1e-7):
        print(f"warning: optimum of {labels[i]} has violation {table[i, 2]:.3g}", flush=True)

    rows = []
    rand = slice(0, args.states)
    for name, r in results.items():
        ratio = r["mean"] / opt_mean
        lat = None if args.no_latency else latency_in_child(name)
        rows.append(
            dict(
                planner=name,
                ratio_mean=float(ratio[rand].mean()),
                **ratio_summary(ratio, rand),
                above_off_mean=float(np.mean(r["mean"][rand] > mean_off[rand])),
                above_off_max=float(np.mean(r["max"][rand] > max_off[rand])),
                above_off_cases=int(np.sum(r["mean"][-2:] > mean_off[-2:])),
                reduction_mean_percent=float(100 * np.mean(1 - r["mean"][rand] / mean_off[rand])),
                max_dev_deg=r["max_dev_deg"],
                outside=r["outside"],
                fallback=r["fallback"],
                episodes_per_s=r["episodes_per_s"],
                latency_median_ms=None if lat is None else lat["median_ms"],
                latency_p99_ms=None if lat is None else lat["p99_ms"],
            )
        )
    optimum_reduction = float(100 * np.mean(1 - opt_mean[rand] / mean_off[rand]))
    extra = []
    spread = []
    for name, r in results.items():
        if name not in SEEDED:
            continue
        runs = [r] + seeded[name]
        ratios = [x["mean"] / opt_mean for x in runs]
        spread.append(
            dict(
                planner=name,
                seeds=len(runs),
                **{
                    f"{what}_range": [float(min(v)), float(max(v))]
                    for what, v in (
                        ("ratio_mean", [q[rand].mean() for q in ratios]),
                        ("ratio_p95", [np.percentile(q[rand], 95) for q in ratios]),
                        ("ratio_worst", [q[rand].max() for q in ratios]),
                        ("ratio_case_1_1", [q[-2] for q in ratios]),
                        ("ratio_case_2_1", [q[-1] for q in ratios]),
                        (
                            "above_off_mean",
                            [np.mean(x["mean"][rand] > mean_off[rand]) for x in runs],
                        ),
                    )
                },
            )
        )

    meta = dict(
        device=str(jax.devices()[0]),
        cpu=platform.processor() or platform.machine(),
        jax=jax.__version__,
        states=args.states,
        seed=args.seed,
        cpu_cores=len(os.sched_getaffinity(0)),
        optimum_reduction_mean_percent=optimum_reduction,
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(dict(meta=meta, rows=rows, spread=spread, two_joint=extra), indent=2) + "\n"
    )
    print_table(meta, rows, extra)
    print_spread(spread)


def print_spread(spread) -> None:
    """The range (min-max) over the planner seeds of each planner's figures."""
    if not spread:
        return
    print(
        f"\nspread over planner seeds 0-{spread[0]['seeds'] - 1} (min-max): mean|M| / optimum's "
        "over the random set (mean, p95, worst), cases 1-1, 2-1, share above uncompensated"
    )
    print(
        f"{'planner':<27} {'mean':>13} {'p95':>13} {'worst':>13} {'1-1':>13} {'2-1':>13} "
        f"{'>off':>11}"
    )
    for r in spread:
        cells = [
            f"{r[k][0]:.3f}-{r[k][1]:.3f}"
            for k in ("ratio_mean_range", "ratio_p95_range", "ratio_worst_range")
        ]
        cells += [
            f"{r[k][0]:.3f}-{r[k][1]:.3f}" for k in ("ratio_case_1_1_range", "ratio_case_2_1_range")
        ]
        off = r["above_off_mean_range"]
        print(
            f"{r['planner']:<27} "
            + " ".join(f"{c:>13}" for c in cells)
            + f" {100 * off[0]:>4.1f}-{100 * off[1]:.1f}%"
        )


def print_table(meta, rows, extra) -> None:
    """The comparison, one line a planner."""
    if meta is None:
        for r in extra:
            optimum = "" if r["optimum_mean"] is None else f", optimum {r['optimum_mean']:.3f}"
            print(
                f"{r['case']:<16} {r['planner']:<27} mean {r['mean']:.3f} (off "
                f"{r['mean_off']:.3f}{optimum}) max {r['max']:.3f} "
                f"(off {r['max_off']:.3f}) fallback {r['fallback']} outside {r['outside']}"
            )
        return
    print(
        f"\nplanners on {meta['device']} ({meta['cpu']}, {meta['cpu_cores']} cores), jax "
        f"{meta['jax']}, float32, seed 0; {meta['states']} random start states (seed "
        f"{meta['seed']}) + cases 1-1, 2-1; optimum: float64, mean reduction "
        f"{meta['optimum_reduction_mean_percent']:.1f} %"
    )
    print(
        "mean|M| / optimum's over the random set (mean, median, p95, worst, min); cases "
        "1-1, 2-1; share of random episodes above uncompensated (mean, max |M|)"
    )
    head = (
        f"{'planner':<27} {'mean':>6} {'med':>6} {'p95':>6} {'worst':>6} {'min':>6} "
        f"{'1-1':>6} {'2-1':>6} {'>off':>5} {'>offmx':>6} {'red%':>5} {'dev':>6} "
        f"{'out':>3} {'fb':>4} {'ms med':>6} {'ms p99':>6} {'eps/s':>7}"
    )
    print(head)
    for r in rows:
        lat = (
            ("", "")
            if r["latency_median_ms"] is None
            else (f"{r['latency_median_ms']:.3f}", f"{r['latency_p99_ms']:.3f}")
        )
        print(
            f"{r['planner']:<27} {r['ratio_mean']:>6.3f} {r['ratio_median']:>6.3f} "
            f"{r['ratio_p95']:>6.3f} {r['ratio_worst']:>6.3f} {r['ratio_min']:>6.3f} "
            f"{r['ratio_case_1_1']:>6.3f} {r['ratio_case_2_1']:>6.3f} "
            f"{100 * r['above_off_mean']:>4.1f}% {100 * r['above_off_max']:>5.1f}% "
            f"{r['reduction_mean_percent']:>5.1f} {r['max_dev_deg']:>6.3f} {r['outside']:>3} "
            f"{r['fallback']:>4} {lat[0]:>6} {lat[1]:>6} {r['episodes_per_s']:>7.1f}"
        )
    for r in extra:
        print(
            f"{r['case']:<16} {r['planner']:<27} mean {r['mean']:.3f} (off {r['mean_off']:.3f}, "
            f"optimum {r['optimum_mean']:.3f}) max {r['max']:.3f} (off {r['max_off']:.3f}) "
            f"fallback {r['fallback']}"
        )


if __name__ == "__main__":
    main()

"""A wearer who moves (issue 28): the moving frame against MuJoCo, and planning on a sensed trunk.

    python benchmarks/trunk.py [--episodes 200] [--seed 0] [--states 200] [--out FILE]
        # output: benchmarks/results/trunk.{json,log}
    python benchmarks/trunk.py --latency [--latency-episodes 3] [--prior] [--sensed-guard]
        # the control step on one core, with prediction; the configs take turns, one
        # episode each per round (printed; its lines go into the log)
    python benchmarks/trunk.py --series 195
        # one bend's |M| and deviations over time, each future (printed; into the log)
    python benchmarks/trunk.py --hedge 2 [--hedge-stride 5 1]
        # the sensed futures again with wearer.sensing.hedge 2, for each hedge_stride
        # (added to --out's JSON; the table printed); with --latency or --series, a row
        # of the hedged planner for each
    python benchmarks/trunk.py --sensed-guard
        # the sensed futures again with planner.plan.sensed_guard, without and with the
        # prior's postures (added to --out's JSON; the table printed)
    python benchmarks/trunk.py --shared-prefix 12
        # the N bends furthest from the oracle, each with two other bends from its start:
        # the best plans that cannot tell them apart before the bend is read (added to
        # --out's JSON; the table printed)
    python benchmarks/trunk.py --imu-ablation predicted
        # the bends where that row of --out's JSON ends above no compensation, rerun
        # without the IMU's noise, its latency, or both (printed; into the log)
    python benchmarks/trunk.py --write-motion
        # regenerates configs/motions/bend_and_turn.csv (synthetic, seeded)

**The physics.** --states random states of the paper's four limbs (angles in +-180 deg,
rates in +-3 rad/s, accelerations in +-10 rad/s^2) and of the trunk (angles in +-0.8 rad,
rates in +-2 rad/s, accelerations in +-8 rad/s^2) about L5/S1, with a payload and a force in
the limbs' hands: M and F at T10 of the closed form and of the MJX backend against
``mujoco.mj_inverse``'s T10 sensors on the trunk's driven hinges (float64).

**Planning on a sensed trunk.** --episodes random bends during limb 2's swing, each from a
random start of limbs #1, #3, #4 (angles in [-60, 60], [-90, 30], [-60, 60] deg, rates in
+-20 deg/s, as benchmarks/planners.py draws them). A bend: flexion U[10, 60] deg, lateral
U[-20, 20] deg, axial U[-20, 20] deg, from U[0, 1] s over U[0.5, 1.5] s, held U[0, 1] s and
back. configs/bending.yaml's system and planner (the recommended one), float64, with the
planner knowing the trunk's future (``known``, the oracle), predicting it from the IMU with
the Kalman filter (``predicted``: noise 0.5 deg and 2 deg/s, latency one period, each
episode's own noise seed) and assuming it still (``still``); and without compensation (the
twin). The disturbance is known in advance, as in the paper. ``--hedge S`` runs the two
sensed futures again with ``wearer.sensing.hedge`` S (each plan scored on the expected
trunk and six hedges of it) on the same bends, rows "predicted, hedge S" and "still, hedge
S" of the table; ``--hedge-stride K ...`` with ``wearer.sensing.hedge_stride`` K each (rows
"..., hedge S, stride K", but for the config's default, :data:`DEFAULT_STRIDE`).
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__" and "--latency" in sys.argv:  # pinned before JAX starts
    os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:1])

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from srl_jax.setup.sections import SensingConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
RESULTS = ROOT / "benchmarks" / "results"
FUTURES = ("known", "predicted", "still")
DEFAULT_STRIDE = SensingConfig.model_fields["hedge_stride"].default
"""``wearer.sensing.hedge_stride``'s default (a row with it is labelled without it)."""
SENSED = ("predicted", "still")
ABOVE = 1e-9
"""Relative margin by which a mean or max |M| counts as above no compensation's."""


def hedged_config(base, hedge: float, stride: int):
    """``base`` with ``wearer.sensing.hedge`` and ``hedge_stride`` set."""
    import srl_jax

    return srl_jax.replace(
        base, {"wearer.sensing.hedge": hedge, "wearer.sensing.hedge_stride": stride}
    )


PRIOR_POSTURES = [{"flexion_deg": 35.0, "duration_s": 1.0}, {"duration_s": 1.0}]
"""``--prior``'s ``wearer.sensing.hedge_postures``: a forward bend to the middle of the
benchmark's range of flexion (10 to 60 deg) over the middle of its durations (0.5 to 1.5
s), and upright (lateral and axial at their range's middle, 0)."""


def prior_config(base):
    """``base`` with :data:`PRIOR_POSTURES` as its hedges (no ``hedge``)."""
    import srl_jax

    return srl_jax.replace(base, {"wearer.sensing.hedge_postures": PRIOR_POSTURES})


def guarded_config(base):
    """``base`` with ``planner.plan.sensed_guard`` (the peak guard kept on a sensed trunk)."""
    import srl_jax

    return srl_jax.replace(base, {"planner.plan.sensed_guard": True})


def hedge_label(hedge: float, stride: int) -> str:
    """``hedge S``, and ``, stride K`` where K is not the config's default."""
    return f"hedge {hedge:g}" + ("" if stride == DEFAULT_STRIDE else f", stride {stride}")


def physics(n: int, seed: int) -> dict:
    """Worst relative error of both backends against mj_inverse's sensors."""
    import mujoco

    import srl_jax
    from srl_jax.core.types import PointLoads
    from srl_jax.physics.dynamics import wrench_at_t10
    from srl_jax.physics.mjx_backend import mjx_system, mjx_wrench
    from srl_jax.physics.trunk import TrunkState
    from srl_jax.setup.build import trunk_pivot

    config = srl_jax.load_config(CONFIGS / "paper.yaml")
    system = srl_jax.build_system(config, dtype=jnp.float64)
    pivot = np.asarray(trunk_pivot(config))
    places = ((1, 0.811), (0, 0.5))
    xml = srl_jax.to_mjcf(system, load_sites=places, trunk_pivot=pivot)
    spec = mujoco.MjSpec.from_string(xml)
    plain = spec.compile()
    sites = tuple(plain.site(f"load{j}").id for j in range(2))
    bodies = tuple(int(plain.site_bodyid[s]) for s in sites)
    msys = mjx_system(system, load_sites=places, trunk_pivot=pivot)
    rng = np.random.default_rng(seed)
    tq, tv, ta = (rng.uniform(-x, x, (n, 3)) for x in (0.8, 2.0, 8.0))
    q, v, a = (rng.uniform(-x, x, (n, 4)) for x in (np.pi, 3.0, 10.0))
    mass, force = rng.uniform(0.0, 4.0, (n, 2)), rng.normal(0.0, 30.0, (n, 2, 3))
    trunk = TrunkState(*(jnp.asarray(x) for x in (tq, tv, ta)), jnp.broadcast_to(pivot, (n, 3)))
    frames = ("world", "limb")
    common = dict(mass=jnp.asarray(mass), force=jnp.asarray(force), trunk=trunk, frame=frames)
    closed = PointLoads(distance=jnp.broadcast_to(jnp.asarray([0.811, 0.5]), (n, 2)),
                        limb=(1, 0), site=(-1, -1), body=(-1, -1), **common)  # fmt: skip
    on_sites = PointLoads(distance=jnp.zeros((n, 2)), limb=(1, 0), site=sites, body=bodies,
                          **common)  # fmt: skip
    state = [jnp.asarray(x) for x in (q, v, a)]
    got = np.asarray(jax.jit(wrench_at_t10)(system, *state, closed))
    mjx = np.asarray(jax.jit(mjx_wrench)(msys, *state, on_sites))
    worst = {"analytic": 0.0, "mjx": 0.0}
    for k in range(n):
        ref_spec = spec.copy()
        for j, m in enumerate(mass[k]):
            site = ref_spec.site(f"load{j}")
            body = site.parent.add_body(name=f"payload{j}")
            body.pos, body.ipos = list(site.pos), [0.0, 0.0, 0.0]
            body.mass, body.inertia, body.explicitinertial = float(m), [1e-15] * 3, True
        model = ref_spec.compile()
        data = mujoco.MjData(model)
        data.qpos[:] = np.concatenate([tq[k], q[k]])
        data.qvel[:] = np.concatenate([tv[k], v[k]])
        data.qacc[:] = np.concatenate([ta[k], a[k]])
        mujoco.mj_kinematics(model, data)
        for j, frame in enumerate(frames):
            s = model.site(f"load{j}").id
            b = model.site_bodyid[s]
            f = data.site_xmat[s].reshape(3, 3) @ force[k, j] if frame == "limb" else force[k, j]
            data.xfrc_applied[b, :3] += f
            data.xfrc_applied[b, 3:] += np.cross(data.site_xpos[s] - data.xipos[b], f)
        mujoco.mj_inverse(model, data)
        t, fo = model.sensor("t10_torque").adr[0], model.sensor("t10_force").adr[0]
        expect = -np.concatenate([data.sensordata[t : t + 3], data.sensordata[fo : fo + 3]])
        scale = np.max(np.abs(expect))
        worst["analytic"] = max(worst["analytic"], float(np.max(np.abs(got[k] - expect)) / scale))
        worst["mjx"] = max(worst["mjx"], float(np.max(np.abs(mjx[k] - expect)) / scale))
    return dict(states=n, seed=seed, worst_relative=worst)


def draws(n: int, seed: int) -> list[dict]:
    """n episodes' starts (deg) and bends."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        theta = rng.uniform([-60.0, -90.0, -60.0], [60.0, 30.0, 60.0])
        omega = rng.uniform(-20.0, 20.0, 3)
        bend = dict(
            kind="bend",
            flexion_deg=float(rng.uniform(10.0, 60.0)),
            lateral_deg=float(rng.uniform(-20.0, 20.0)),
            axial_deg=float(rng.uniform(-20.0, 20.0)),
            start_s=float(rng.uniform(0.0, 1.0)),
            duration_s=float(rng.uniform(0.5, 1.5)),
            hold_s=float(rng.uniform(0.0, 1.0)),
        )
        out.append(dict(theta0_deg=theta.tolist(), omega0_deg_s=omega.tolist(), motion=bend))
    return out


def bend_config(
    base, row: dict, i: int, future: str, objective: dict | None = None, guard: bool = True
):
    """``base`` with draw i's bend and ``future`` (the IMU's noise seeded by i); with
    ``objective`` (or without ``guard``) the peak guard off."""
    import srl_jax

    sensing = dict(base.wearer.sensing.model_dump(), future=future, seed=i)
    update = {"wearer": {"motion": row["motion"], "sensing": sensing}}
    if objective is not None:
        update.update(objective=objective, **{"planner.plan.peak_guard": False})
    if not guard:
        update["planner.plan.peak_guard"] = False
    return srl_jax.replace(base, update)


def draw_episode(static, params, system, config, row: dict, i: int):
    """Draw i (``config``: its :func:`bend_config`) on a built planner: (episode, twin)."""
    import srl_jax
    import srl_jax.app.experiments
    from srl_jax.app.experiments import scenario_of

    p = params._replace(trunk=srl_jax.build_trunk(config, dtype=jnp.float64))
    theta0, omega0 = np.radians(row["theta0_deg"]), np.radians(row["omega0_deg_s"])
    scenario = scenario_of(config, theta0=theta0, omega0=omega0, dtype=jnp.float64)
    result = srl_jax.episode(static, system, p, scenario, jax.random.key(i))
    return result, srl_jax.app.experiments.uncompensated(static, system, p, scenario)


def episodes(
    base,
    rows: list[dict],
    future: str,
    objective: dict | None = None,
    guard: bool = True,
    at: list[int] | None = None,
) -> list[dict]:
    """Max and mean |M| of each draw, the layer on and its uncompensated twin.

    One compiled episode for all draws: they change only traced numbers (the start, the
    bend's angles and times, the IMU noise's key). ``at``: the draws' indices in the
    benchmark (their IMU noise's seed and key; default 0, 1, ...).
    """
    import srl_jax

    config = bend_config(base, rows[0], 0, future, objective, guard)
    static, params, system = srl_jax.build(config, dtype=jnp.float64)
    out = []
    for i, row in zip(range(len(rows)) if at is None else at, rows, strict=True):
        draw = bend_config(base, row, i, future, objective, guard)
        result, twin = draw_episode(static, params, system, draw, row, i)
        on, off = np.asarray(result.moment_norm), np.asarray(result.moment_norm_off)
        out.append(dict(max=float(on.max()), mean=float(on.mean()),
                        max_off=float(off.max()), mean_off=float(off.mean()),
                        lumbar=float(np.mean(result.lumbar_total)),
                        lumbar_off=float(np.mean(twin.lumbar_total)),
                        com_support=float(np.mean(result.com_support)),
                        com_support_off=float(np.mean(twin.com_support)),
                        margin_min=float(np.min(result.margin)),
                        margin_min_off=float(np.min(twin.margin))))  # fmt: skip
    return out


BALANCE_OBJECTIVE = {"terms": [{"kind": "t10_moment", "weight": 0.01},
                               {"kind": "com_support", "weight": 1000.0}]}  # fmt: skip
"""The balance objective of ``--balance``: the centre of mass's distance from the support's
centre (1000 N m per metre) beside a small |M| about T10."""


def series(
    base, row: dict, i: int, every: int = 25, hedge: float = 0.0, strides=(DEFAULT_STRIDE,)
) -> str:
    """One bend's |M| and its compensating limbs' deviations, every ``every`` steps.

    For each future (and no compensation): |M| (N m), then each compensating limb's angle
    minus the uncompensated twin's (deg), the band being +-``delta_max_deg``. ``hedge``:
    also the predicted trunk with ``wearer.sensing.hedge`` set to it, at each of
    ``strides`` (``hedge_stride``).
    """
    import srl_jax

    m = row["motion"]
    lines = [
        f"bend {i}: flexion {m['flexion_deg']:.1f} deg, lateral {m['lateral_deg']:.1f}, "
        f"axial {m['axial_deg']:.1f}, from {m['start_s']:.2f} s over {m['duration_s']:.2f} s, "
        f"held {m['hold_s']:.2f} s; every {every} steps from t = 0 (|M| N m; limbs' "
        "deviations from the uncompensated twin, deg)"
    ]
    runs = [(future, base, future) for future in FUTURES]
    if hedge:
        for stride in strides:
            hedged = hedged_config(base, hedge, stride)
            runs.append((hedge_label(hedge, stride), hedged, "predicted"))
    width = max(18, *(len(label) + 7 for label, _, _ in runs))
    for label, source, future in runs:
        config = bend_config(source, row, i, future)
        static, params, system = srl_jax.build(config, dtype=jnp.float64)
        result, twin = draw_episode(static, params, system, config, row, i)
        if future == FUTURES[0]:
            off = np.asarray(result.moment_norm_off)[::every]
            lines.append(f"{'no comp. |M|':>{width}} " + " ".join(f"{x:>5.1f}" for x in off))
        on = np.asarray(result.moment_norm)[::every]
        lines.append(f"{label + ' |M|':>{width}} " + " ".join(f"{x:>5.1f}" for x in on))
        dev = np.degrees(np.asarray(result.theta) - np.asarray(twin.theta))[::every]
        for j in static.compensating:
            name = config.limbs[j].name
            lines.append(
                f"{label + ' limb ' + name:>{width}} " + " ".join(f"{x:>5.1f}" for x in dev[:, j])
            )
    return "\n".join(lines)


def partners(motion: dict) -> list[dict]:
    """Two other bends of the benchmark's range that start as ``motion`` does: its flexion at
    the range's other end, its lateral and axial angles kept, then turned the other way."""
    flexion = 10.0 if motion["flexion_deg"] >= 35.0 else 60.0
    first = dict(motion, flexion_deg=flexion)
    return [first, dict(first, lateral_deg=-motion["lateral_deg"], axial_deg=-motion["axial_deg"])]


def shared_prefix(base, row: dict, i: int) -> dict:
    """The best any planner can do on bend i and its :func:`partners` without telling them
    apart before the bend starts (``srl_jax.control.offline.solve_shared_prefix``).

    The three futures share the plan until the IMU's first reading of the bend arrives (the
    first period start after ``start_s``, ``latency_steps`` late), as if it were noiseless
    and read at once; after it each future has its own plan. Each future's reference is the
    oracle's mean |M| (the planner knowing that future). The shared plans minimise the mean
    of the three ratios: every planner that cannot tell the bends apart sooner has one of
    them at least that far above its oracle. Solved from four starts (each oracle's plan,
    and no compensation); the lowest feasible one is kept. Then the least largest ratio
    (``worst=True``: the epigraph form), from each of those feasible ends: no planner that
    cannot tell the bends apart sooner keeps all three nearer their oracles than that, and
    these plans reach it (both as far as the local minima found are the global ones).
    """
    import srl_jax
    from srl_jax.app.experiments import scenario_of
    from srl_jax.control.offline import (
        VIOLATION_TOLERANCE,
        OptimumSettings,
        evaluate_plan,
        solve_shared_prefix,
    )

    motions = [row["motion"], *partners(row["motion"])]
    config = bend_config(base, row, i, "known")
    static, params, system = srl_jax.build(config, dtype=jnp.float64)
    comp = np.asarray(static.compensating)
    futures, oracles, plans = [], [], []
    for motion in motions:
        draw = dict(row, motion=motion)
        future = bend_config(base, draw, i, "known")
        result, _ = draw_episode(static, params, system, future, draw, i)
        futures.append(params._replace(trunk=srl_jax.build_trunk(future, dtype=jnp.float64)))
        oracles.append(float(np.mean(result.moment_norm)))
        plans.append(np.asarray(result.alpha)[:, comp])
    theta0, omega0 = np.radians(row["theta0_deg"]), np.radians(row["omega0_deg_s"])
    scenario = scenario_of(config, theta0=theta0, omega0=omega0, dtype=jnp.float64)
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *futures)
    sensing = base.wearer.sensing
    dt = config.planner.control_period_s
    shared = int(np.floor(row["motion"]["start_s"] / dt)) + 1 + sensing.latency_steps
    plans = np.stack(plans)
    starts = [plans[f, :shared] for f in range(len(motions))] + [np.zeros_like(plans[0, :shared])]
    refs = jnp.asarray(oracles)

    def feasible(starts, figure, worst=False):
        """(figure of the ratios, plans) of each start (prefix, suffix) that ends feasible."""
        ends = []
        for prefix, suffix in starts:
            out, ratios, violation = solve_shared_prefix(
                static, OptimumSettings(), system, stacked, scenario, refs,
                jnp.asarray(prefix), jnp.asarray(suffix), worst=worst,
            )  # fmt: skip
            if float(violation) <= VIOLATION_TOLERANCE:
                ends.append((float(figure(ratios)), np.asarray(out)))
        if not ends:
            least = " of least max" if worst else ""
            raise RuntimeError(f"bend {i}: no start reached a feasible shared plan{least}")
        return ends

    def means_of(plans):
        """Each future's mean |M| with its plan, scored as an episode scores it."""
        return [
            float(np.mean(evaluate_plan(static, system, f, scenario, jnp.asarray(a)).moment_norm))
            for f, a in zip(futures, plans, strict=True)
        ]

    found = feasible([(prefix, plans[:, shared:]) for prefix in starts], jnp.mean)
    _, best = min(found, key=lambda x: x[0])
    worst = feasible([(p[0, :shared], p[:, shared:]) for _, p in found], jnp.max, worst=True)
    _, least_plans = min(worst, key=lambda x: x[0])
    least_ratio = [m / o for m, o in zip(means_of(least_plans), oracles, strict=True)]
    means = means_of(best)
    return dict(
        bend=i,
        shared_steps=shared,
        motions=motions,
        oracle=oracles,
        shared_mean=means,
        ratio=[m / o for m, o in zip(means, oracles, strict=True)],
        bound=float(np.mean([m / o for m, o in zip(means, oracles, strict=True)])),
        starts_bounds=sorted(b for b, _ in found),
        least_max=max(least_ratio),
        least_max_ratio=least_ratio,
        starts_least_max=sorted(b for b, _ in worst),
    )


def shared_prefix_table(found: list[dict], saved: dict, dt: float) -> str:
    """One line per bend: its three futures' ratios with the shared plans, their mean (no
    planner that cannot tell them apart sooner does better on all three) and their max
    (these plans do that well on all three), the least largest ratio (no such planner keeps
    all three nearer their oracles; these plans' own), beside the sensing planners' ratio on
    the bend itself. ``dt``: the control period (s)."""
    labels = [n for n in ("predicted", "predicted, hedge 2") if n in saved["rows"][0]]
    head = (f"{'bend':>5} {'shared to':>9} {'bend':>7} {'partner 1':>10} {'partner 2':>10} "
            f"{'mean':>7} {'max':>7} {'starts (mean)':>15} {'least max':>10}")  # fmt: skip
    head += "".join(f" {n:>19}" for n in labels)
    lines = [head]
    for r in found:
        row = saved["rows"][r["bend"]]
        spread = f"{r['starts_bounds'][0]:.4f}-{r['starts_bounds'][-1]:.4f}"
        line = (f"{r['bend']:>5d} {r['shared_steps'] * dt:>8.2f}s "
                + " ".join(f"{x:>{w}.4f}" for x, w in zip(r["ratio"], (7, 10, 10), strict=True))
                + f" {r['bound']:>7.4f} {max(r['ratio']):>7.4f} {spread:>15}"
                + f" {r['least_max']:>10.4f}")  # fmt: skip
        line += "".join(f" {row[n]['mean'] / row['known']['mean']:>19.4f}" for n in labels)
        lines.append(line)
    kept = sum(r["least_max"] <= 1.05 for r in found)
    lines.append(
        f"on {kept} of {len(found)} bends' starts one plan shared until the bend is read keeps "
        f"all three within 5 % of their oracles (least max <= 1.05); on {len(found) - kept}, "
        "none found does (least max > 1.05)"
    )
    return "\n".join(lines)


def balance_summary(t10: list[dict], balance: list[dict]) -> dict:
    """Mean com_support and min margin: no compensation, |M| at T10, the balance objective."""
    off = np.asarray([r["com_support_off"] for r in balance])
    by_t10 = np.asarray([r["com_support"] for r in t10])
    by_balance = np.asarray([r["com_support"] for r in balance])
    return dict(
        episodes=len(balance),
        objective=BALANCE_OBJECTIVE,
        median_com_support_off_m=float(np.median(off)),
        median_reduction_balance_objective=float(np.median(1 - by_balance / off)),
        median_reduction_t10_objective=float(np.median(1 - by_t10 / off)),
        balance_objective_below_off=int(np.sum(by_balance < off)),
        balance_objective_below_t10=int(np.sum(by_balance < by_t10)),
        median_margin_min_off_m=float(np.median([r["margin_min_off"] for r in balance])),
        median_margin_min_balance_m=float(np.median([r["margin_min"] for r in balance])),
        median_margin_min_t10_m=float(np.median([r["margin_min"] for r in t10])),
        median_mean_moment_ratio_to_t10=float(
            np.median([b["mean"] / t["mean"] for b, t in zip(balance, t10, strict=True)])
        ),
    )


def balance_table(b: dict) -> str:
    n, pct, mm = b["episodes"], 100, 1000
    return "\n".join([
        f"the whole body's centre of mass from the support's centre (com_support, mean over "
        f"the episode) on the first {n} bends (future known), no compensation's median "
        f"{mm * b['median_com_support_off_m']:.1f} mm:",
        f"  com_support objective (1000 N m/m, 0.01 |M|): median reduction "
        f"{pct * b['median_reduction_balance_objective']:.1f} % "
        f"({b['balance_objective_below_off']} of {n} below no compensation, "
        f"{b['balance_objective_below_t10']} below the |M| objective); |M| objective: "
        f"{pct * b['median_reduction_t10_objective']:.1f} %",
        f"  median min margin of stability: no compensation "
        f"{mm * b['median_margin_min_off_m']:.1f} mm, com_support objective "
        f"{mm * b['median_margin_min_balance_m']:.1f} mm, |M| objective "
        f"{mm * b['median_margin_min_t10_m']:.1f} mm; the com_support objective's mean |M| "
        f"is {b['median_mean_moment_ratio_to_t10']:.3f} x the |M| objective's (median)",
    ])  # fmt: skip


def lumbar_summary(t10: list[dict], lumbar: list[dict]) -> dict:
    """Mean |moment at L5/S1| (wearer and robot): no compensation, |M| at T10, lumbar_total."""
    n = len(lumbar)
    off = np.asarray([r["lumbar_off"] for r in lumbar])
    by_t10 = np.asarray([r["lumbar"] for r in t10[:n]])
    by_lumbar = np.asarray([r["lumbar"] for r in lumbar])
    return dict(
        episodes=n,
        median_lumbar_off_nm=float(np.median(off)),
        median_reduction_lumbar_objective=float(np.median(1 - by_lumbar / off)),
        median_reduction_t10_objective=float(np.median(1 - by_t10 / off)),
        lumbar_objective_below_off=int(np.sum(by_lumbar < off)),
        t10_objective_below_off=int(np.sum(by_t10 < off)),
    )


def summary(runs: dict[str, list[dict]]) -> dict:
    """Per future: against the oracle's mean |M|, and episodes above no compensation."""
    oracle = np.asarray([r["mean"] for r in runs["known"]])
    off = np.asarray([r["mean_off"] for r in runs["known"]])
    peak_off = np.asarray([r["max_off"] for r in runs["known"]])
    out = {}
    for name, rows in runs.items():
        mean = np.asarray([r["mean"] for r in rows])
        peak = np.asarray([r["max"] for r in rows])
        ratio = mean / oracle
        out[name] = dict(
            median_ratio_to_oracle=float(np.median(ratio)),
            p95_ratio_to_oracle=float(np.percentile(ratio, 95)),
            worst_ratio_to_oracle=float(np.max(ratio)),
            within_5_percent=int(np.sum(ratio <= 1.05)),
            above_uncompensated_mean=int(np.sum(mean > off * (1 + ABOVE))),
            above_uncompensated_max=int(np.sum(peak > peak_off * (1 + ABOVE))),
            median_mean_reduction=float(np.median(1 - mean / off)),
        )
    ratio = off / oracle
    out["none"] = dict(
        median_ratio_to_oracle=float(np.median(ratio)),
        p95_ratio_to_oracle=float(np.percentile(ratio, 95)),
        worst_ratio_to_oracle=float(np.max(ratio)),
        within_5_percent=int(np.sum(ratio <= 1.05)),
        above_uncompensated_mean=0,
        above_uncompensated_max=0,
        median_mean_reduction=0.0,
    )
    return out


def table(results: dict) -> str:
    p = results["physics"]
    meta = results["meta"]
    names = [n for n in results["summary"] if n != "none"] + ["none"]
    width = max(13, *(len(n) + 1 for n in names))  # the unhedged table as it was
    lines = [
        f"moving frame vs mujoco.mj_inverse's T10 sensors, {p['states']} random states and "
        f"trunk motions with loads (float64): worst relative error analytic "
        f"{p['worst_relative']['analytic']:.2e}, mjx {p['worst_relative']['mjx']:.2e}",
        f"{meta['episodes']} random bends with limb 2's swing (seed {meta['seed']}), "
        "configs/bending.yaml's planner; mean |M| against the oracle's (future known)",
        f"{'planner sees':>{width}} {'median':>8} {'p95':>8} {'worst':>8} {'<= 5 %':>7} "
        f"{'above uncomp. (mean, max)':>26} {'median reduction':>17}",
    ]
    for name in names:
        s = results["summary"][name]
        label = "no comp." if name == "none" else name
        lines.append(
            f"{label:>{width}} {s['median_ratio_to_oracle']:>8.4f} "
            f"{s['p95_ratio_to_oracle']:>8.4f} "
            f"{s['worst_ratio_to_oracle']:>8.4f} {s['within_5_percent']:>7d} "
            f"{s['above_uncompensated_mean']:>13d} {s['above_uncompensated_max']:>12d} "
            f"{100 * s['median_mean_reduction']:>16.1f} %"
        )
    lum = results["lumbar"]
    lines.append(
        f"the wearer's total moment at L5/S1 (upper body and robot), mean over the episode, on "
        f"the first {lum['episodes']} bends (future known): median reduction against no "
        f"compensation {100 * lum['median_reduction_lumbar_objective']:.1f} % with the "
        f"lumbar_total objective ({lum['lumbar_objective_below_off']} of {lum['episodes']} "
        f"below), {100 * lum['median_reduction_t10_objective']:.1f} % with |M| at T10 "
        f"({lum['t10_objective_below_off']} below); no compensation's median "
        f"{lum['median_lumbar_off_nm']:.1f} N m"
    )
    return "\n".join(lines)


def _episode_timer(
    name: str,
    future: str | None,
    hedge: float = 0.0,
    stride: int = DEFAULT_STRIDE,
    prior: bool = False,
    guard: bool = False,
):
    """A config's control step, compiled: (label, run(e) -> (step times, filter time)).

    ``hedge``: the config with ``wearer.sensing.hedge`` set to it (0: as it is), and
    ``hedge_stride`` to ``stride``; ``prior``: with :data:`PRIOR_POSTURES` (:func:`prior_config`);
    ``guard``: with ``planner.plan.sensed_guard`` (:func:`guarded_config`).
    """
    import srl_jax
    from srl_jax.control.rollout import uncompensated_peak
    from srl_jax.core.types import Scenario
    from srl_jax.physics.sensing import sense_trunk

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from planners import control_step, random_states, scanned_steps, time_episode

    config = srl_jax.load_config(CONFIGS / f"{name}.yaml")
    if future is not None:
        config = srl_jax.replace(config, {"wearer.sensing.future": future})
    if hedge:
        config = hedged_config(config, hedge, stride)
    if prior:
        config = prior_config(config)
    if guard:
        config = guarded_config(config)
    static, params = srl_jax.build_planner(config)
    system = srl_jax.build_system(config)
    sensed = future not in (None, "known")
    # planners.py's step, with the nominal as seen at the step's time and the parameters
    # (the filter's trunk, once sensed) an argument.
    guarded = sensed and static.peak_guard and static.sensed_guard
    control = control_step(static, system, seen_at=True, sensed_guard=guarded)
    step, scanned = jax.jit(control), scanned_steps(control, static.n_steps)
    sense = jax.jit(lambda trunk: sense_trunk(trunk, static.n_steps, params.dt))

    def run(e: int, theta, omega) -> tuple[list[float], float | None, float]:
        scenario = Scenario.on_nominal(theta, omega, True, dtype=jnp.float32)
        p, filter_time = params, None
        if sensed:
            jax.block_until_ready(sense(params.trunk))  # compile
            start = time.perf_counter()
            p = params._replace(trunk=jax.block_until_ready(sense(params.trunk)))
            filter_time = time.perf_counter() - start
        state = srl_jax.init_layer(jax.random.key(e), 3, jnp.float32, config=static, params=p)
        dev = v = jnp.zeros(3, jnp.float32)
        peak = uncompensated_peak(static, system, p, scenario) if static.peak_guard else None
        if peak is not None and sensed:  # as the rollout: no bound on a sensed future ...
            peak = jnp.asarray(jnp.inf, jnp.float32)
        if guarded:  # ... or the step's own (the twin's largest |M| so far carried)
            state = (state, jnp.zeros((), jnp.float32))
        args = (scenario, peak, p)
        times, scan_time = time_episode(step, scanned, state, dev, v, args, static.n_steps, True)
        return times, filter_time, scan_time

    label = f"{name}.yaml" + (
        f" ({future}" + (f", {hedge_label(hedge, stride)})" if hedge else ")") if future else ""
    )
    if prior:
        label = label[:-1] + ", prior)"
    if guard:
        label = label[:-1] + ", sensed guard)"
    return label, run, static.n_steps, random_states


def latency(
    episodes_per_config: int,
    hedge: float = 0.0,
    strides=(DEFAULT_STRIDE,),
    prior: bool = False,
    guard: bool = False,
) -> str:
    """The step's median and 99th percentile (ms) on one core, with the trunk predicted.

    Each step is one jitted call from Python, as a controller would make it once a
    period; the 'in a scan' column runs the same episode's steps in one compiled call
    (``lax.scan``, median over the rounds), the step's compute without the per-call
    dispatch. The configs take turns, one episode each per round (``episodes_per_config`` rounds,
    the same random start for every config in a round), so that a spell of contention on
    a shared machine falls on all of them alike. ``hedge``: also bending.yaml's predicted
    step with ``wearer.sensing.hedge`` set to it, at each of ``strides`` (``hedge_stride``);
    ``prior``: and with :data:`PRIOR_POSTURES`; ``guard``: bending.yaml's predicted step
    with ``planner.plan.sensed_guard``, without and with the prior.
    """
    runs = [("recommended", None, 0.0), ("bending", "predicted", 0.0), ("bending", "still", 0.0),
            ("bending", "known", 0.0)]  # fmt: skip
    if hedge:
        runs.extend(("bending", "predicted", hedge, stride) for stride in strides)
    if prior:
        runs.append(("bending", "predicted", 0.0, DEFAULT_STRIDE, True))
    if guard:
        runs.append(("bending", "predicted", 0.0, DEFAULT_STRIDE, False, True))
        runs.append(("bending", "predicted", 0.0, DEFAULT_STRIDE, True, True))
    timers = [_episode_timer(*run) for run in runs]
    theta, omega = timers[0][3](episodes_per_config, 1)
    times = [[] for _ in timers]
    filters = [[] for _ in timers]
    scans = [[] for _ in timers]
    for e in range(episodes_per_config):
        for i, (_, run, _, _) in enumerate(timers):
            step_times, filter_time, scan_time = run(e, theta[e], omega[e])
            times[i].extend(step_times)
            scans[i].append(scan_time)
            if filter_time is not None:
                filters[i].append(filter_time)
    rows = []
    width = max(26, *(len(timer[0]) + 1 for timer in timers))
    for (label, _, n_steps, _), t, f, sc in zip(timers, times, filters, scans, strict=True):
        ms = 1e3 * np.asarray(t)
        filt = f" {1e3 * np.median(f) / n_steps:>14.4f}" if f else ""
        rows.append(
            f"{label:<{width}} {np.median(ms):>9.3f} {np.percentile(ms, 99):>8.3f} "
            f"{1e3 * np.median(sc):>10.3f}{filt}"
        )
    head = (
        f"# python benchmarks/trunk.py --latency --latency-episodes {episodes_per_config}"
        + (f" --hedge {hedge:g}" if hedge else "")
        + _strides_flag(hedge, strides)
        + (" --prior" if prior else "")
        + (" --sensed-guard" if guard else "")
        + "\n"
        f"the recommended planner's control step, one core, float32, jax {jax.__version__} on "
        f"{platform.node()}, {episodes_per_config} rounds of one episode per config in turn; "
        "the filter's episode (run once before the scan) per step; 'in a scan': the same "
        "steps in one compiled call, the step's compute without Python's dispatch\n"
        f"{'config':<{width}} {'median ms':>9} {'p99 ms':>8} {'in a scan':>10} "
        f"{'filter ms/step':>14}"
    )
    return head + "\n" + "\n".join(rows)


def _strides_flag(hedge: float, strides) -> str:
    """`` --hedge-stride K ...`` as the command line had it (nothing for the default)."""
    if not hedge or tuple(strides) == (DEFAULT_STRIDE,):
        return ""
    return " --hedge-stride " + " ".join(str(k) for k in strides)


def write_motion() -> Path:
    """configs/motions/bend_and_turn.csv: a synthetic stand-in for a recording (seeded)."""
    rng = np.random.default_rng(28)
    t = np.arange(0.0, 3.0 + 1e-9, 0.02)

    def smooth(x):
        x = np.clip(x, 0, 1)
        return x**3 * (10 - 15 * x + 6 * x**2)

    flexion = 35 * (smooth((t - 0.1) / 1.1) - smooth((t - 1.6) / 1.1))
    lateral = 6 * np.sin(2 * np.pi * t / 2.4)
    axial = 8 * smooth((t - 0.3) / 1.5) - 8 * smooth((t - 1.9) / 1.0)
    jitter = rng.normal(0, 0.2, (3, t.size))
    rows = np.stack([t, flexion + jitter[0], lateral + jitter[1], axial + jitter[2]], 1)
    path = CONFIGS / "motions" / "bend_and_turn.csv"
    lines = ["t_s,flexion_deg,lateral_deg,axial_deg"]
    lines += [f"{r[0]:.2f},{r[1]:.3f},{r[2]:.3f},{r[3]:.3f}" for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


SENSED_ROWS = {
    "predicted": lambda base: base,
    "predicted, prior": prior_config,
    "predicted, sensed guard": guarded_config,
    "predicted, prior, sensed guard": lambda base: guarded_config(prior_config(base)),
}
"""``--imu-ablation``'s rows of ``trunk.json``: each one's config from configs/bending.yaml."""

IMU_VARIANTS = {
    "as benchmarked": {},
    "noiseless": {"wearer.sensing.noise_deg": 0.0, "wearer.sensing.noise_deg_s": 0.0},
    "no latency": {"wearer.sensing.latency_steps": 0},
    "noiseless, no latency": {"wearer.sensing.noise_deg": 0.0,
                              "wearer.sensing.noise_deg_s": 0.0,
                              "wearer.sensing.latency_steps": 0},
}  # fmt: skip
"""``--imu-ablation``'s IMUs: the benchmark's, then without its noise, its latency, or both."""


def imu_ablation(base, out: Path, rows: list[dict], label: str) -> str:
    """The bends where ``label``'s row of ``out`` ends above no compensation (mean or
    max |M|), rerun with each of :data:`IMU_VARIANTS`: how much of the excess is the IMU's
    noise and latency, and how much is not knowing the trunk's future (which remains with a
    perfect IMU: the planner still sees the trunk only up to now)."""
    import srl_jax

    saved = json.loads(out.read_text())["rows"]

    def worse(r: dict) -> bool:  # as summary() counts it: above by more than ABOVE
        return r["mean"] > r["mean_off"] * (1 + ABOVE) or r["max"] > r["max_off"] * (1 + ABOVE)

    above = [i for i, r in enumerate(saved) if worse(r[label])]
    config = SENSED_ROWS[label](base)
    runs = {
        name: episodes(srl_jax.replace(config, change), [rows[i] for i in above], "predicted",
                       at=above)
        for name, change in IMU_VARIANTS.items()
    }  # fmt: skip
    lines = [
        f"the {len(above)} bends where {label!r} ends above no compensation (mean or max |M|),"
        " rerun with the IMU as benchmarked, without its noise, without its latency, and "
        "without either: each run's mean and max |M| over no compensation's",
        f"{'bend':>5} {'oracle':>7} " + " ".join(f"{n:>21}" for n in IMU_VARIANTS),
        f"{'':>5} {'mean':>7} " + " ".join(f"{'mean':>10} {'max':>10}" for _ in IMU_VARIANTS),
    ]
    for k, i in enumerate(above):
        known = saved[i]["known"]
        cells = " ".join(
            f"{runs[n][k]['mean'] / runs[n][k]['mean_off']:>10.4f} "
            f"{runs[n][k]['max'] / runs[n][k]['max_off']:>10.4f}"
            for n in IMU_VARIANTS
        )
        lines.append(f"{i:>5d} {known['mean'] / known['mean_off']:>7.4f} {cells}")
    for n in IMU_VARIANTS:
        still = sum(worse(r) for r in runs[n])
        lines.append(f"{n}: {still} of {len(above)} still above no compensation")
    return "\n".join(lines)


def rerun_sensed(out: Path, args, rows: list[dict], runs, flag: str) -> dict:
    """Add ``runs`` ((label, config, future), ...) on ``rows`` to ``out``'s JSON, its
    summary recomputed; ``out`` must hold the same bends (``flag`` names the option that
    asked)."""
    saved = json.loads(out.read_text())
    if (saved["meta"]["episodes"], saved["meta"]["seed"]) != (args.episodes, args.seed):
        raise SystemExit(f"{flag}: {out} holds other bends than --episodes and --seed")
    for label, config, future in runs:
        start = time.perf_counter()
        for row, run in zip(saved["rows"], episodes(config, rows, future), strict=True):
            row[label] = run
        saved["meta"][f"seconds_{label}"] = time.perf_counter() - start
    names = [n for n in saved["rows"][0] if n != "draw"]
    saved["summary"] = summary({n: [row[n] for row in saved["rows"]] for n in names})
    out.write_text(json.dumps(saved, indent=1) + "\n")
    return saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--states", type=int, default=200)
    parser.add_argument("--lumbar", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(RESULTS / "trunk.json"))
    parser.add_argument("--latency", action="store_true")
    parser.add_argument("--latency-episodes", type=int, default=3)
    parser.add_argument("--write-motion", action="store_true")
    parser.add_argument(
        "--guard-off",
        type=int,
        default=0,
        help="only the N bends where 'predicted' is furthest from the oracle (--out's rows), "
        "rerun knowing the future with the peak guard off",
    )
    parser.add_argument(
        "--shared-prefix",
        type=int,
        default=0,
        help="only the N bends where 'predicted' is furthest from the oracle (--out's rows): "
        "the best plans that cannot tell each from two other bends before it starts "
        "(added to --out's JSON)",
    )
    parser.add_argument(
        "--series",
        type=int,
        default=None,
        help="only bend N's |M| and limb deviations over time, each future (printed; with "
        "--hedge, also the predicted trunk hedged)",
    )
    parser.add_argument(
        "--hedge",
        type=float,
        default=0.0,
        help="only the sensed futures again with wearer.sensing.hedge S (added to --out's JSON)",
    )
    parser.add_argument(
        "--hedge-stride",
        type=int,
        nargs="+",
        default=[DEFAULT_STRIDE],
        help="with --hedge: wearer.sensing.hedge_stride K, a run for each K given",
    )
    parser.add_argument(
        "--prior",
        action="store_true",
        help="only the sensed futures again with PRIOR_POSTURES as wearer.sensing."
        "hedge_postures (rows '..., prior', added to --out's JSON)",
    )
    parser.add_argument(
        "--sensed-guard",
        action="store_true",
        help="only the sensed futures again with planner.plan.sensed_guard, without and with "
        "PRIOR_POSTURES (rows '..., sensed guard', added to --out's JSON)",
    )
    parser.add_argument(
        "--imu-ablation",
        default=None,
        choices=sorted(SENSED_ROWS),
        help="only the bends where this row of --out's JSON ends above no compensation, "
        "rerun without the IMU's noise, its latency, or both (printed)",
    )
    parser.add_argument(
        "--balance",
        type=int,
        default=0,
        help="only the com_support objective on the first N bends (added to --out's JSON)",
    )
    args = parser.parse_args()
    if args.write_motion:
        print(write_motion())
        return
    if args.latency:
        print(
            latency(
                args.latency_episodes, args.hedge, args.hedge_stride, args.prior, args.sensed_guard
            )
        )
        return
    jax.config.update("jax_enable_x64", True)
    import srl_jax

    base = srl_jax.load_config(CONFIGS / "bending.yaml")
    results = {"meta": dict(episodes=args.episodes, seed=args.seed, jax=jax.__version__,
                            machine=platform.node())}  # fmt: skip
    start = time.perf_counter()
    if args.shared_prefix:
        out = Path(args.out)
        saved = json.loads(out.read_text())
        ratio = [r["predicted"]["mean"] / r["known"]["mean"] for r in saved["rows"]]
        worst = list(np.argsort(ratio)[::-1][: args.shared_prefix])
        start = time.perf_counter()
        found = [shared_prefix(base, draws(args.episodes, args.seed)[i], int(i)) for i in worst]
        saved["shared_prefix"] = found
        saved["meta"]["seconds_shared_prefix"] = time.perf_counter() - start
        out.write_text(json.dumps(saved, indent=1) + "\n")
        flag = f"--shared-prefix {args.shared_prefix} --seed {args.seed}"
        print(f"# python benchmarks/trunk.py {flag}")
        print(
            f"the {args.shared_prefix} bends where 'predicted' is furthest from the oracle, each "
            "with two other bends from its start (flexion at the range's other end; lateral "
            "and axial as it, then reversed): mean |M| over each one's oracle, the plans shared "
            "until the bend is read (noiseless, one period late), then each future's own"
        )
        print(shared_prefix_table(found, saved, base.planner.control_period_s))
        return
    results["physics"] = physics(args.states, args.seed)
    results["meta"]["seconds_physics"] = time.perf_counter() - start
    rows = draws(args.episodes, args.seed)
    if args.guard_off:
        saved = json.loads(Path(args.out).read_text())
        ratio = [r["predicted"]["mean"] / r["known"]["mean"] for r in saved["rows"]]
        worst = list(np.argsort(ratio)[::-1][: args.guard_off])
        free = episodes(base, [rows[i] for i in worst], "known", guard=False)
        print(f"# python benchmarks/trunk.py --guard-off {args.guard_off} --seed {args.seed}")
        print(
            f"the {args.guard_off} bends where 'predicted' is furthest from the oracle, rerun "
            "knowing the future with the peak guard off (mean |M|, N m)"
        )
        print(f"{'bend':>5} {'oracle':>8} {'no guard':>9} {'predicted':>10} {'no comp.':>9}")
        for i, row in zip(worst, free, strict=True):
            k, p = saved["rows"][i]["known"], saved["rows"][i]["predicted"]
            print(f"{i:>5d} {k['mean']:>8.2f} {row['mean']:>9.2f} {p['mean']:>10.2f} "
                  f"{k['mean_off']:>9.2f}")  # fmt: skip
        return
    if args.imu_ablation:
        print(
            f"# python benchmarks/trunk.py --imu-ablation {args.imu_ablation!r} --seed {args.seed}"
        )
        print(imu_ablation(base, Path(args.out), rows, args.imu_ablation))
        return
    if args.series is not None:
        hedge = f" --hedge {args.hedge:g}" if args.hedge else ""
        hedge += _strides_flag(args.hedge, args.hedge_stride)
        print(f"# python benchmarks/trunk.py --series {args.series} --seed {args.seed}{hedge}")
        print(
            series(
                base, rows[args.series], args.series, hedge=args.hedge, strides=args.hedge_stride
            )
        )
        return
    if args.prior:
        runs = [(f"{future}, prior", prior_config(base), future) for future in SENSED]
        saved = rerun_sensed(Path(args.out), args, rows, runs, "--prior")
        print(f"# python benchmarks/trunk.py --prior --episodes {args.episodes} --seed {args.seed}")
        print("\n".join(table(saved).splitlines()[2:-1]))  # the futures' table
        return
    if args.sensed_guard:
        runs = [
            (f"{future}{prior}, sensed guard", guarded_config(config), future)
            for prior, config in (("", base), (", prior", prior_config(base)))
            for future in SENSED
        ]
        saved = rerun_sensed(Path(args.out), args, rows, runs, "--sensed-guard")
        print(f"# python benchmarks/trunk.py --sensed-guard --episodes {args.episodes} "
              f"--seed {args.seed}")  # fmt: skip
        print("\n".join(table(saved).splitlines()[2:-1]))  # the futures' table
        return
    if args.hedge:
        runs = [
            (f"{future}, {hedge_label(args.hedge, stride)}",
             hedged_config(base, args.hedge, stride), future)
            for stride in args.hedge_stride
            for future in SENSED
        ]  # fmt: skip
        saved = rerun_sensed(Path(args.out), args, rows, runs, "--hedge")
        strides = _strides_flag(args.hedge, args.hedge_stride)
        print(f"# python benchmarks/trunk.py --hedge {args.hedge:g}{strides} --episodes "
              f"{args.episodes} --seed {args.seed}")  # fmt: skip
        print("\n".join(table(saved).splitlines()[2:-1]))  # the futures' table
        return
    if args.balance:
        out = Path(args.out)
        saved = json.loads(out.read_text()) if out.exists() else {}
        start = time.perf_counter()
        t10 = episodes(base, rows[: args.balance], "known")
        balance = episodes(base, rows[: args.balance], "known", BALANCE_OBJECTIVE)
        saved["balance"] = balance_summary(t10, balance)
        saved.setdefault("meta", {})["seconds_balance"] = time.perf_counter() - start
        out.write_text(json.dumps(saved, indent=1) + "\n")
        print(f"# python benchmarks/trunk.py --balance {args.balance} --seed {args.seed}")
        print(balance_table(saved["balance"]))
        return
    runs = {}
    for future in FUTURES:
        start = time.perf_counter()
        runs[future] = episodes(base, rows, future)
        results["meta"][f"seconds_{future}"] = time.perf_counter() - start
    results["summary"] = summary(runs)
    start = time.perf_counter()
    lumbar_rows = episodes(base, rows[: args.lumbar], "known",
                           {"terms": [{"kind": "lumbar_total", "weight": 1.0}]})  # fmt: skip
    results["meta"]["seconds_lumbar"] = time.perf_counter() - start
    results["lumbar"] = lumbar_summary(runs["known"], lumbar_rows)
    results["rows"] = [dict(draw=d, **{f: runs[f][i] for f in FUTURES}) for i, d in enumerate(rows)]
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    print(f"# python benchmarks/trunk.py --episodes {args.episodes} --seed {args.seed} "
          f"--states {args.states} --lumbar {args.lumbar}")  # fmt: skip
    print(table(results))


if __name__ == "__main__":
    main()

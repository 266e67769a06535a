"""How the planners keep a robot model's joint ranges and actuator limits (issue 14).

    python benchmarks/limits.py [--starts 20] [--seed 0] [--out FILE]

The model is the one of ``tests/test_models.py``: configs/two_joint.xml as a published
file, with a range [-0.1, 0.12] rad on limb 1's shoulder and an actuator limit of 8 N m on
limb 3's shoulder (gravity's torque at about 14 deg of hold, inside the 20 deg band).
From --starts random starts (the tests' distribution: angles U(-0.08, 0.1) rad, limb 3's
shoulder hanging, rates U(-0.03, 0.03) rad/s), whole 250-step episodes of

* ``held``: the paper's planner (200 candidates a step, as the tests), and
* ``rh_sampling``: a receding plan of 0.2 s, 16 plans a step, searching on the window's
  model (``mjx_scoring: quadratic``, the default), and the same with every plan scored by
  inverse dynamics (``exact``),

and for each: the mean |M| with the layer on against off, the share of steps that found
no candidate within the limits (the planner's fallback), the largest force on limb 3's
shoulder over the episode against its limit (median and worst over the starts), and the
range's extremes. Printed as a table; the numbers go to --out as JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import srl_jax
from srl_jax.setup.models import joint_forces

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 8.0
RANGE = (-0.1, 0.12)


def limited_model(folder: Path) -> Path:
    """configs/two_joint.xml with the range and the limit, and its config (roles by pattern)."""
    xml = (ROOT / "configs" / "two_joint.xml").read_text()
    for joint, extra in (
        ("limb1_shoulder", f'range="{RANGE[0]} {RANGE[1]}"'),
        ("limb3_shoulder", f'actuatorfrcrange="-{LIMIT} {LIMIT}"'),
    ):
        old = f'<joint name="{joint}" type="hinge" axis="0 1 0"/>'
        assert old in xml, old
        xml = xml.replace(old, f'<joint name="{joint}" type="hinge" axis="0 1 0" {extra}/>')
    (folder / "arms.xml").write_text(xml)
    text = (ROOT / "configs" / "two_joint.yaml").read_text()
    start, end = text.index("model:"), text.index("disturbance:")
    text = (
        text[:start]
        + "model: {file: arms.xml, mount_body: harness, t10_m: [0, 0, 0]}\n"
        + "joints: {compensating: ['limb[134]_*'], fixed: ['limb2_elbow']}\n"
        + text[end:]
    )
    (folder / "arms.yaml").write_text(text)
    return folder / "arms.yaml"


PLANNERS = {
    "held": {"planner.n_candidates": 200},
    "rh_sampling": {
        "planner.kind": "rh_sampling",
        "planner.n_candidates": 16,
        "planner.plan.horizon_s": 0.2,
        "planner.plan.knot_period_s": 0.05,
    },
}
PLANNERS["rh_sampling, exact windows"] = dict(
    PLANNERS["rh_sampling"], **{"planner.mjx_scoring": "exact"}
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "limits_cpu.json"))
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    starts = []
    for _ in range(args.starts):
        theta = rng.uniform(-0.08, 0.1, 6)
        theta[2] = 0.0
        starts.append((theta, rng.uniform(-0.03, 0.03, 6)))
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        base = srl_jax.load_config(limited_model(Path(folder)))
        base = srl_jax.replace(base, {"planner.n_steps": 250})
        for name, overrides in PLANNERS.items():
            config = srl_jax.replace(base, overrides)
            system = srl_jax.build_system(config, dtype=jnp.float32)
            share, fallback, reduction, low, high = [], [], [], [], []
            for theta, omega in starts:
                on = srl_jax.simulate(config, theta0=theta, omega0=omega)
                off = srl_jax.simulate(config, theta0=theta, omega0=omega, compensate=False)
                force = np.abs(np.asarray(joint_forces(system, on)))[:, 4]
                share.append(float(force.max()) / LIMIT)
                fallback.append(float(np.asarray(on.fallback).mean()))
                mean_on, mean_off = float(on.moment_norm.mean()), float(off.moment_norm.mean())
                reduction.append(1.0 - mean_on / mean_off)
                shoulder = np.asarray(on.theta[:, 0])
                low.append(float(shoulder.min()))
                high.append(float(shoulder.max()))
            rows.append(
                dict(
                    planner=name,
                    mean_reduction=float(np.mean(reduction)),
                    fallback_share_median=float(np.median(fallback)),
                    fallback_share_max=float(np.max(fallback)),
                    force_share_median=float(np.median(share)),
                    force_share_max=float(np.max(share)),
                    starts_within_limit=int(np.sum(np.asarray(share) <= 1.0 + 1e-5)),
                    range_min=float(np.min(low)),
                    range_max=float(np.max(high)),
                )
            )
    header = (
        "| planner | mean M reduction | steps without a feasible candidate (median / max) "
        "| largest force / limit (median / max) | starts within the limit | range kept |"
    )
    print(header)
    print("| --- | ---: | ---: | ---: | ---: | --- |")
    for r in rows:
        kept = RANGE[0] - 1e-5 <= r["range_min"] and r["range_max"] <= RANGE[1] + 1e-5
        print(
            f"| {r['planner']} | {100 * r['mean_reduction']:.1f} % | "
            f"{100 * r['fallback_share_median']:.0f} % / {100 * r['fallback_share_max']:.0f} % | "
            f"{r['force_share_median']:.3f} / {r['force_share_max']:.3f} | "
            f"{r['starts_within_limit']} of {args.starts} | "
            f"{'yes' if kept else 'no'} ({r['range_min']:.4f} .. {r['range_max']:.4f} rad) |"
        )
    meta = dict(starts=args.starts, seed=args.seed, jax=jax.__version__, host=platform.node())
    Path(args.out).write_text(json.dumps(dict(meta=meta, rows=rows), indent=2) + "\n")


if __name__ == "__main__":
    main()

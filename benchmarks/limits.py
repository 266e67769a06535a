"""Which planners keep a robot model's actuator limits, over whole episodes (issue 27).

    python benchmarks/limits.py [--models two_joint backpack backpack_tool] [--starts 20] [--seed 0]
                                [--out FILE]

Two models, each from --starts random starts, whole 250-step episodes (float32):

* ``two_joint``: the model of ``tests/test_models.py``, configs/two_joint.xml as a published
  file with a range [-0.1, 0.12] rad on limb 1's shoulder and an actuator limit of 8 N m on
  limb 3's shoulder (gravity's torque at about 14 deg of hold, inside the 20 deg band).
  Starts: the tests' distribution (angles U(-0.08, 0.1) rad, limb 3's shoulder hanging,
  rates U(-0.03, 0.03) rad/s).
* ``backpack``: configs/backpack_7dof.yaml as shipped (its limits do not bind: a check of
  its planner's mean and max against the uncompensated episode's), the same starts;
* ``backpack_tool``: configs/backpack_7dof_tool.yaml, two Kinova Gen3 arms on a backpack,
  the compensating right arm holding a 3 kg tool (its shoulder asks 0.92 of its 39 N m in
  case 2-1). Starts: case 2-1's posture plus U(-15, 15) deg per joint, rates U(-10, 10)
  deg/s.

Rows, per model:

* ``uncompensated``: the layer off;
* ``held``: the paper's planner (200 candidates a step). It is refused on a model with
  actuator limits, so it runs on the same model with the limits deleted from the file, and
  its forces are measured against the limits it was not told of: what it would do;
* ``rh_sampling, 0.2 s`` (two_joint): a receding plan of 0.2 s, 16 plans a step (warned:
  its window is shorter than the episode);
* ``recommended``: configs/recommended.yaml's planner section (a window to the episode's
  end; the two-joint model's uncompensated episodes use this config too); for the
  backpacks, the config's own planner (the same, with the peak guard).

Columns: starts in which every limited joint keeps its limit at every step (the forces an
episode reports: each step's state and acceleration, fallback steps included), the worst
force over its limit (max over starts and steps), steps over a limit (summed over starts),
and the mean and max |M| against the uncompensated episode's (starts where either is
above). "Possible" counts the starts in which some episode keeps the limits (a witness that
keeping them was possible, so the offline optimum, which keeps them as constraints, has a
feasible plan); a start that no episode keeps is listed, for the offline optimum to decide
(``srl_jax.optimum`` on it; none on the committed run). Printed as a table; the numbers go
to --out as JSON (a model not run this time keeps its entry there, with its own meta);
``--print`` prints that file's tables.
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import tempfile
import time
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import yaml
from render_docs import limits_table

import srl_jax
from srl_jax.core.checks import LimitsWarning
from srl_jax.setup.config import flat_overrides
from srl_jax.setup.models import joint_forces

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 8.0
RANGE = (-0.1, 0.12)
TOLERANCE = 1e-5
"""A force is over its limit above (1 + this) x the limit (float32 round-off)."""


def _recommended_planner() -> dict:
    planner = yaml.safe_load((ROOT / "configs" / "recommended.yaml").read_text())["planner"]
    return flat_overrides(planner, "planner.")


def two_joint_model(folder: Path, limited: bool = True) -> Path:
    """configs/two_joint.xml with the range (and the limit), and its config (roles by pattern)."""
    xml = (ROOT / "configs" / "two_joint.xml").read_text()
    extras = [("limb1_shoulder", f'range="{RANGE[0]} {RANGE[1]}"')]
    if limited:
        extras.append(("limb3_shoulder", f'actuatorfrcrange="-{LIMIT} {LIMIT}"'))
    for joint, extra in extras:
        old = f'<joint name="{joint}" type="hinge" axis="0 1 0"/>'
        assert old in xml, old
        xml = xml.replace(old, f'<joint name="{joint}" type="hinge" axis="0 1 0" {extra}/>')
    name = "arms" if limited else "arms_unlimited"
    (folder / f"{name}.xml").write_text(xml)
    text = (ROOT / "configs" / "two_joint.yaml").read_text()
    start, end = text.index("model:"), text.index("disturbance:")
    text = (
        text[:start]
        + f"model: {{file: {name}.xml, mount_body: harness, t10_m: [0, 0, 0]}}\n"
        + "joints: {compensating: ['limb[134]_*'], fixed: ['limb2_elbow']}\n"
        + text[end:]
    )
    (folder / f"{name}.yaml").write_text(text)
    return folder / f"{name}.yaml"


def backpack_model(folder: Path, limited: bool = True) -> Path:
    """configs/backpack_7dof_tool.yaml (as shipped, or with every actuator limit deleted)."""
    if limited:
        return ROOT / "configs" / "backpack_7dof_tool.yaml"
    xml = (ROOT / "configs" / "backpack_7dof_tool.xml").read_text()
    (folder / "backpack_7dof_tool.xml").write_text(re.sub(r' actuatorfrcrange="[^"]*"', "", xml))
    text = (ROOT / "configs" / "backpack_7dof_tool.yaml").read_text()
    (folder / "backpack_tool_unlimited.yaml").write_text(text)
    return folder / "backpack_tool_unlimited.yaml"


def two_joint_starts(rng, n):
    out = []
    for _ in range(n):
        theta = rng.uniform(-0.08, 0.1, 6)
        theta[2] = 0.0
        out.append((theta, rng.uniform(-0.03, 0.03, 6)))
    return out


def backpack_starts(config, rng, n):
    posture, rates = (
        np.radians(getattr(config.cases["2-1"], f)) for f in ("theta0_deg", "omega0_deg_s")
    )
    return [
        (posture + np.radians(rng.uniform(-15, 15, 7)), np.radians(rng.uniform(-10, 10, 7)))
        for _ in range(n)
    ]


HELD = {
    "planner.kind": "held",
    "planner.n_candidates": 200,
    "planner.refine.steps": 0,
    "planner.plan.peak_guard": False,
}
"""The paper's planner (200 candidates a step, as the tests'), from any planner section."""

MODELS = {
    "two_joint": dict(
        build=two_joint_model,
        starts=lambda config, rng, n: two_joint_starts(rng, n),
        base=_recommended_planner(),
        planners={
            "held": HELD,
            "rh_sampling, 0.2 s": {
                "planner.kind": "rh_sampling",
                "planner.n_candidates": 16,
                "planner.plan.horizon_s": 0.2,
                "planner.plan.knot_period_s": 0.05,
            },
            "recommended": {},
        },
    ),
    "backpack": dict(
        build=lambda folder, limited=True: ROOT / "configs" / "backpack_7dof.yaml",
        starts=backpack_starts,
        planners={"recommended": {}},
    ),
    "backpack_tool": dict(
        build=backpack_model,
        starts=backpack_starts,
        planners={"held": HELD, "recommended": {}},
    ),
}


def episodes(config, starts, compensate=True):
    out = []
    for theta, omega in starts:
        result = srl_jax.simulate(config, theta0=theta, omega0=omega, compensate=compensate)
        out.append(jax.tree.map(np.asarray, result))
    return out


def row(name, results, offs, system, seconds):
    limit = np.asarray(system.torque_limit)
    limited = np.isfinite(limit)
    shares, over_steps, kept, above_mean, above_max = [], 0, [], 0, 0
    for on, off in zip(results, offs, strict=True):
        share = (np.abs(np.asarray(joint_forces(system, on))) / limit)[:, limited]
        worst = share.max(axis=1)
        shares.append(float(worst.max()))
        over_steps += int(np.sum(worst > 1.0 + TOLERANCE))
        kept.append(bool(worst.max() <= 1.0 + TOLERANCE))
        above_mean += int(on.moment_norm.mean() > off.moment_norm.mean() * (1 + 1e-6))
        above_max += int(on.moment_norm.max() > off.moment_norm.max() * (1 + 1e-6))
    pairs = zip(results, offs, strict=True)
    reduction = [1 - on.moment_norm.mean() / off.moment_norm.mean() for on, off in pairs]
    return dict(
        planner=name,
        kept=kept,
        starts_kept=int(sum(kept)),
        worst_force_share=float(max(shares)),
        median_force_share=float(np.median(shares)),
        steps_over=over_steps,
        mean_reduction=float(np.mean(reduction)),
        above_uncompensated_mean=above_mean,
        above_uncompensated_max=above_max,
        fallback_steps=int(sum(int(np.asarray(on.fallback).sum()) for on in results)),
        seconds=seconds,
    )


def run_model(name, spec, n_starts, seed):
    rng = np.random.default_rng(seed)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        common = dict(spec.get("base", {}), **{"planner.n_steps": 250})
        base = srl_jax.replace(srl_jax.load_config(spec["build"](Path(folder))), common)
        unlimited = srl_jax.replace(
            srl_jax.load_config(spec["build"](Path(folder), limited=False)), common
        )
        system = srl_jax.build_system(base, dtype=jnp.float32)
        starts = spec["starts"](base, rng, n_starts)
        start = time.perf_counter()
        offs = episodes(base, starts, compensate=False)
        rows.append(row("uncompensated", offs, offs, system, time.perf_counter() - start))
        for planner, overrides in spec["planners"].items():
            config = srl_jax.replace(unlimited if planner == "held" else base, overrides)
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", LimitsWarning)
                results = episodes(config, starts)
            rows.append(row(planner, results, offs, system, time.perf_counter() - start))
            print(f"  {name}: {planner} done ({rows[-1]['seconds']:.0f} s)", flush=True)
    witnessed = [any(r["kept"][i] for r in rows) for i in range(n_starts)]
    undecided = [i for i, w in enumerate(witnessed) if not w]
    return dict(
        model=name, starts=n_starts, possible=int(sum(witnessed)), undecided=undecided, rows=rows
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    parser.add_argument("--starts", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--print", action="store_true", help="print --out's tables only")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "limits_cpu.json"))
    args = parser.parse_args()
    out = Path(args.out)
    if args.print:
        print_tables(json.loads(out.read_text())["models"])
        return
    models = []
    for name in args.models:
        models.append(run_model(name, MODELS[name], args.starts, args.seed))
    meta = dict(seed=args.seed, jax=jax.__version__, host=platform.node(), tolerance=TOLERANCE)
    for m in models:
        m["meta"] = meta
    # The models not run this time are kept from the file (each carries its own meta).
    kept = json.loads(out.read_text()).get("models", []) if out.exists() else []
    names = {m["model"] for m in models}
    merged = [m for m in kept if m["model"] not in names and "meta" in m] + models
    order = list(MODELS)
    merged.sort(key=lambda m: order.index(m["model"]))
    out.write_text(json.dumps(dict(models=merged), indent=2) + "\n")
    print_tables(merged)


def print_tables(models: list[dict]) -> None:
    """Each model's table (all of the results file's, this run's and the kept ones)."""
    for m in models:
        print(
            f"\n{m['model']}: {m['starts']} starts; keeping the limits was possible in "
            f"{m['possible']} (some episode keeps them); left to the offline optimum: "
            f"{m['undecided'] or 'none'}"
        )
        print(limits_table(dict(models=models), m["model"]))


if __name__ == "__main__":
    main()

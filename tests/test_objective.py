"""The objective's terms against independent computations.

The moments about L5/S1 and about the floor (the CoP) come from MuJoCo's own torque
sensors on extra sites of the harness; the CoP shift is also worked by hand in static
cases; the axis weights and the jerk from NumPy; and the planners and the offline optimum
are checked to minimise the objective they are given.
"""

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import srl_jax
from srl_jax.app.experiments import scenario_of
from srl_jax.app.sweep_inputs import episode_keys
from srl_jax.app.sweeps import sweep
from srl_jax.control.rollout import paper_nominal
from srl_jax.core.types import Nominal
from srl_jax.io.report import objective_report
from srl_jax.task.objective import objective_series, objective_terms
from srl_jax.task.task import make_task

G = 9.81
BM = 84.6  # the 50th-percentile man (kg)
T10 = 1.23  # T10 height (m)
L5 = 1.061 - 0.04  # L5/S1: iliocristale height minus one lumbar level (m)


def _with(config, *terms, **fields):
    return srl_jax.replace(config, {"objective": {"terms": list(terms)}, **fields})


def _sensor_model(system, points):
    """The system's MJCF with a torque sensor on a harness site at each point (in H)."""
    xml = srl_jax.to_mjcf(system)
    sites = "".join(
        f'\n      <site name="p{i}" pos="{p[0]!r} {p[1]!r} {p[2]!r}" size="0.01"/>'
        for i, p in enumerate(points)
    )
    sensors = "".join(f'\n    <torque name="p{i}_torque" site="p{i}"/>' for i in range(len(points)))
    xml = xml.replace('rgba="0.1 0.3 1 1"/>', 'rgba="0.1 0.3 1 1"/>' + sites, 1)
    xml = xml.replace("<sensor>", "<sensor>" + sensors, 1)
    return mujoco.MjModel.from_xml_string(xml)


def _moments_about(model, theta, omega, alpha, n_points):
    """-torque sensor of each extra site: the limbs' moment on the wearer about it."""
    data = mujoco.MjData(model)
    out = []
    for q, v, a in zip(theta, omega, alpha, strict=True):
        data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
        mujoco.mj_inverse(model, data)
        row = []
        for i in range(n_points):
            adr = model.sensor(f"p{i}_torque").adr[0]
            row.append(-data.sensordata[adr : adr + 3].copy())
        out.append(row)
    return np.asarray(out)  # (K, points, 3)


@pytest.fixture(scope="module")
def terms_config(paper_config):
    return _with(
        paper_config,
        {"kind": "t10_moment", "weight": 0.5, "axis_weights": [1.0, 2.0, 0.5]},
        {"kind": "l5s1_moment", "weight": 2.0, "axis_weights": [1.0, 0.5, 2.0]},
        {"kind": "cop_shift", "weight": 300.0, "axis_weights": [1.0, 3.0, 1.0]},
        {"kind": "moment", "weight": 1.5, "point_m": [0.1, -0.2, 0.3]},
        {"kind": "jerk", "weight": 0.02},
    )


def test_wrench_terms_match_mujoco_sensors(terms_config):
    static, params = srl_jax.build_planner(terms_config, dtype=jnp.float64)
    system = srl_jax.build_system(terms_config, dtype=jnp.float64)
    points = [(0.0, 0.0, L5 - T10), (0.0, 0.0, -T10), (0.1, -0.2, 0.3)]
    np.testing.assert_allclose(np.asarray(params.objective.point)[1:], points, atol=1e-12)
    rng = np.random.default_rng(0)
    theta, omega, alpha = (rng.uniform(-lim, lim, (100, 4)) for lim in (np.pi, 3.0, 10.0))
    ref = _moments_about(_sensor_model(system, points), theta, omega, alpha, len(points))
    m_t10 = np.asarray(srl_jax.moment(system, theta, omega, alpha))
    weight = BM * G + 4 * 0.1 * BM * G  # the feet carry the wearer and his four limbs
    cop = np.stack([ref[:, 1, 1], -ref[:, 1, 0], np.zeros(100)], -1) / weight
    expected = {
        "t10_moment": 0.5 * np.linalg.norm(m_t10 * [1.0, 2.0, 0.5], axis=-1),
        "l5s1_moment": 2.0 * np.linalg.norm(ref[:, 0] * [1.0, 0.5, 2.0], axis=-1),
        "cop_shift": 300.0 * np.linalg.norm(cop * [1.0, 3.0, 1.0], axis=-1),
        "moment": 1.5 * np.linalg.norm(ref[:, 2], axis=-1),
    }
    result = SimpleNamespace(theta=theta, omega=omega, alpha=alpha)
    got = objective_terms(static, system, params, result)
    for kind, want in expected.items():
        np.testing.assert_allclose(np.asarray(got[kind]), want, rtol=1e-9, err_msg=kind)

    # The layer's per-candidate model (the terms' bases over the compensating limbs, the
    # other limbs once per step) gives the sum at the same states.
    comp = np.asarray(static.compensating)
    others = np.setdiff1d(np.arange(4), comp)
    nominal = Nominal(*(jnp.asarray(np.repeat(x[:1], 2, 0)) for x in (theta, omega, alpha)))
    rows = jnp.zeros(100, int)
    model = make_task(static, system, params, nominal).norm_at
    held = [x.copy() for x in (theta, omega, alpha)]
    for x in held:
        x[:, others] = x[0, others]
    got_model = model(rows, *(jnp.asarray(x[:, comp]) for x in held))
    want_model = sum(
        objective_terms(
            static, system, params, SimpleNamespace(theta=held[0], omega=held[1], alpha=held[2])
        )[k]
        for k in expected
    )
    np.testing.assert_allclose(np.asarray(got_model), np.asarray(want_model), rtol=1e-9)


def test_cop_shift_by_hand_static(paper_config):
    # Every limb hangs still: F = (0, 0, -4 m g), every COM 0.13 m behind T10. About the
    # floor below T10, M_y = -4 m g 0.13, so the CoP moves back by 4 m g 0.13 / W with
    # W = (BM + 4 m) g; the left and right limbs cancel sideways.
    config = _with(paper_config, {"kind": "cop_shift", "weight": 1.0})
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    m, zero = 0.1 * BM, np.zeros((1, 4))
    hanging = objective_terms(
        static, system, params, SimpleNamespace(theta=zero, omega=zero, alpha=zero)
    )
    assert float(hanging["cop_shift"][0]) == pytest.approx(4 * m * G * 0.13 / ((BM + 4 * m) * G))
    assert float(hanging["cop_shift"][0]) == pytest.approx(0.52 * 0.1 / 1.4, rel=1e-12)
    # Limb #2 swung back to 90 deg, at rest: its COM is 0.4055 m further back.
    back = np.asarray([[0.0, np.pi / 2, 0.0, 0.0]])
    swung = objective_terms(
        static, system, params, SimpleNamespace(theta=back, omega=zero, alpha=zero)
    )
    assert float(swung["cop_shift"][0]) == pytest.approx((0.52 + 0.4055) * 0.1 / 1.4, rel=1e-12)


def test_cop_shift_by_hand_sideways(paper_config):
    # Two limbs with explicit pivots, hanging: 5 kg at y = +0.2 (left), 2 kg at y = -0.2.
    # About the floor: M_x = -sum y m g = -0.6 g, so the CoP moves left by 0.6 g / W; and
    # back by 0.1 m x 7 g / W, W = (BM + 7) g. The shift (dx, dy) = (-0.7, 0.6) / (BM + 7).
    limb = {"axis": [0, 1, 0], "zero_direction": [0, 0, -1], "length": 0.5}
    config = srl_jax.replace(
        paper_config,
        {
            "limbs": [
                {"name": "a", "pivot_m": [-0.1, 0.2, 0.0], "mass_kg": 5.0, **limb},
                {"name": "b", "pivot_m": [-0.1, -0.2, 0.0], "mass_kg": 2.0, **limb},
            ],
            "disturbance": {"limb": "b"},
            "cases": {"rest": {"theta0_deg": [0.0], "omega0_deg_s": [0.0]}},
            "objective": {
                "terms": [
                    {"kind": "cop_shift", "axis_weights": [0.0, 1.0, 0.0]},
                    {"kind": "cop_shift", "axis_weights": [1.0, 0.0, 0.0]},
                ]
            },
        },
    )
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    zero = np.zeros((1, 2))
    got = objective_terms(
        static, system, params, SimpleNamespace(theta=zero, omega=zero, alpha=zero)
    )
    assert list(got) == ["cop_shift", "cop_shift_2"]
    assert float(got["cop_shift"][0]) == pytest.approx(0.6 / (BM + 7), rel=1e-12)
    assert float(got["cop_shift_2"][0]) == pytest.approx(0.7 / (BM + 7), rel=1e-12)


def test_jerk_term_and_objective_report_by_numpy(terms_config):
    result = srl_jax.simulate(terms_config, "2-1", dtype=jnp.float64)
    static, params = srl_jax.build_planner(terms_config, dtype=jnp.float64)
    system = srl_jax.build_system(terms_config, dtype=jnp.float64)
    alpha = np.asarray(result.alpha)[:, list(static.compensating)]
    jerk = np.diff(np.concatenate([np.zeros((1, 3)), alpha]), axis=0) / 0.01
    terms = objective_terms(static, system, params, result)
    np.testing.assert_allclose(terms["jerk"], 0.02 * np.linalg.norm(jerk, axis=-1), rtol=1e-9)
    report = objective_report(terms_config, result)
    series = np.asarray(objective_series(static, system, params, result))
    assert report["objective"] == pytest.approx(series.mean(), rel=1e-12)
    assert report["jerk"] == pytest.approx(float(terms["jerk"].mean()), rel=1e-12)


def test_without_an_objective_nothing_changes(paper_config):
    static, params = srl_jax.build_planner(paper_config)
    assert static.objective == () and params.objective is None
    # |M| about T10 through the objective's path: the same episode, to the bit (float64).
    plain = srl_jax.simulate(paper_config, "2-1", dtype=jnp.float64)
    same = srl_jax.simulate(_with(paper_config, {"kind": "t10_moment"}), "2-1", dtype=jnp.float64)
    np.testing.assert_array_equal(plain.alpha, same.alpha)
    assert objective_report(paper_config, plain) == {}


def test_a_heavy_jerk_weight_holds_the_acceleration(paper_config):
    # Each step scores the jerk against the previous choice (candidate 1): with a weight
    # that outweighs any moment, the layer never changes its acceleration (0 from the start).
    config = _with(paper_config, {"kind": "t10_moment"}, {"kind": "jerk", "weight": 1e4})
    result = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    comp = list(srl_jax.build_planner(config)[0].compensating)
    assert np.all(np.asarray(result.alpha)[:, comp] == 0.0)
    light = srl_jax.simulate(
        _with(paper_config, {"kind": "jerk", "weight": 1e-3}, {"kind": "t10_moment"}),
        "2-1",
        dtype=jnp.float64,
    )
    assert np.any(np.asarray(light.alpha)[:, comp] != 0.0)


def test_step_scores_are_the_objective_at_the_predicted_state(terms_config):
    static, params = srl_jax.build_planner(terms_config, dtype=jnp.float64)
    system = srl_jax.build_system(terms_config, dtype=jnp.float64)
    scenario = scenario_of(terms_config, "2-1", dtype=jnp.float64)
    t = jnp.asarray([0.5, 0.51])
    nominal = paper_nominal(static, params, scenario, t)
    comp = list(static.compensating)
    theta, omega = nominal.theta[0, comp] + 0.01, nominal.omega[0, comp] - 0.02
    previous = jnp.asarray([0.1, -0.05, 0.2])
    cand = jnp.asarray(np.random.default_rng(2).uniform(-0.3, 0.3, (20, 3)))
    scores = srl_jax.score_candidates(
        static, system, params, theta, omega, nominal, cand, previous=previous
    )
    dt = 0.01
    th1 = np.asarray(nominal.theta[1]).copy()[None].repeat(20, 0)
    om1 = np.asarray(nominal.omega[1]).copy()[None].repeat(20, 0)
    al1 = np.asarray(nominal.alpha[1]).copy()[None].repeat(20, 0)
    th1[:, comp] = theta + omega * dt + 0.5 * cand * dt**2
    om1[:, comp] = omega + cand * dt
    al1[:, comp] = cand
    state = SimpleNamespace(theta=th1, omega=om1, alpha=al1)
    terms = objective_terms(static, system, params, state)
    want = sum(v for k, v in terms.items() if k != "jerk")
    want = want + 0.02 * np.linalg.norm(cand - previous, axis=-1) / dt
    finite = np.isfinite(np.asarray(scores))
    assert finite.sum() > 10
    np.testing.assert_allclose(np.asarray(scores)[finite], np.asarray(want)[finite], rtol=1e-9)


@pytest.mark.slow
def test_the_optimum_minimises_the_same_objective(paper_config):
    # 60 steps, a short solve: the CoP optimum has a smaller CoP objective than the |M|
    # optimum's plan, and the |M| optimum a smaller mean |M| than the CoP optimum's plan.
    from srl_jax.control.offline import OptimumSettings, optimise_episode

    short = srl_jax.replace(paper_config, {"planner.n_steps": 60, "disturbance.duration_s": 0.6})
    cop = _with(short, {"kind": "cop_shift", "weight": 1000.0}, {"kind": "jerk", "weight": 0.01})
    settings = OptimumSettings(outer=20, inner=100)
    out = {}
    for name, config in (("moment", short), ("cop", cop)):
        static, params = srl_jax.build_planner(config, dtype=jnp.float64)
        system = srl_jax.build_system(config, dtype=jnp.float64)
        scenario = scenario_of(config, "2-1", dtype=jnp.float64)
        starts = jnp.zeros((1, 60, 3))
        result, value, violation = optimise_episode(
            static, system, params, scenario, starts, settings
        )
        assert float(violation) <= 1e-7
        out[name] = (result, float(value))
    cop_static, cop_params = srl_jax.build_planner(cop, dtype=jnp.float64)
    system = srl_jax.build_system(cop, dtype=jnp.float64)

    def cop_objective(result):
        return float(jnp.mean(objective_series(cop_static, system, cop_params, result)))

    assert out["cop"][1] == pytest.approx(cop_objective(out["cop"][0]), rel=1e-12)
    assert cop_objective(out["cop"][0]) < cop_objective(out["moment"][0])
    assert float(out["moment"][0].moment_norm.mean()) < float(out["cop"][0].moment_norm.mean())


@pytest.mark.slow
def test_sweep_rows_report_each_wearers_objective(small_paper):
    # With the terms of the wearer's own body too (lumbar_total's upper body, the balance
    # terms' segments and support): each subject's, not the config's wearer's.
    config = _with(
        small_paper,
        {"kind": "l5s1_moment"},
        {"kind": "cop_shift", "weight": 500.0},
        {"kind": "lumbar_total", "weight": 0.5},
        {"kind": "com_support", "weight": 300.0},
        {"kind": "margin", "weight": 100.0},
    )
    spec = dict(
        mode="random",
        episodes=4,
        seed=3,
        chunk_size=4,
        batch=2,
        axes={"subject": {"population": "ansur2_male"}, "case": {"values": ["2-1"]}},
    )
    ds = sweep(config, spec)
    assert ds.mean_objective.attrs["units"] == "N m"
    from srl_jax.setup.anthropometry import body_of_subject

    for i in range(4):
        row = ds.isel(episode=i)
        body = body_of_subject(int(row.subject))
        wearer = srl_jax.replace(config, {"human.overrides": body._asdict()})
        on = srl_jax.simulate(wearer, "2-1", key=episode_keys(3, 0, i))
        report = objective_report(wearer, on)
        np.testing.assert_allclose(float(row.mean_objective), report["objective"], rtol=1e-9)
        state = dict(theta0=np.radians([40, -70, -20]), omega0=np.radians([10, -10, 20]))
        off = srl_jax.simulate(wearer, **state, compensate=False)
        np.testing.assert_allclose(
            float(row.mean_objective_off), objective_report(wearer, off)["objective"], rtol=1e-9
        )


def test_mjx_backend_scores_the_same_objective(terms_config):
    # The MJX model of the same system (sensors at T10 only): its wrench through the terms'
    # maps gives the analytic terms, per candidate state and limb-major (a receding window's
    # layout).
    mjx_config = srl_jax.replace(terms_config, {"backend": "mjx"})
    static, params = srl_jax.build_planner(terms_config, dtype=jnp.float64)
    analytic = srl_jax.build_system(terms_config, dtype=jnp.float64)
    mjx = srl_jax.build_system(mjx_config, dtype=jnp.float64)
    rng = np.random.default_rng(5)
    nominal = Nominal(*(jnp.asarray(rng.uniform(-1, 1, (4, 4))) for _ in range(3)))
    theta, omega, alpha = (jnp.asarray(rng.uniform(-1, 1, (6, 3))) for _ in range(3))
    rows = jnp.asarray([0, 1, 2, 3, 1, 0])

    @jax.jit  # MJX op by op is slow
    def both(system, params, nominal, theta, omega, alpha):
        task = make_task(static, system, params, nominal)
        limb_major = [x[:3].T for x in (theta, omega, alpha)]
        return (
            task.norm_at(rows, theta, omega, alpha),
            task.squares(jnp.arange(3), *limb_major, limb_axis=0),
        )

    got_step, got = both(mjx, params, nominal, theta, omega, alpha)
    want_step, want = both(analytic, params, nominal, theta, omega, alpha)
    np.testing.assert_allclose(np.asarray(got_step), np.asarray(want_step), rtol=1e-9)
    assert len(got) == len(want) == 4
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-9)


def test_balance_config_runs_from_the_cli(capsys, tmp_path):
    # configs/balance.yaml as it is but for a 30-step episode (a window of 0.3 s).
    from pathlib import Path

    from srl_jax import cli

    text = (Path(__file__).parents[1] / "configs" / "balance.yaml").read_text()
    for old, new in (("n_steps: 250", "n_steps: 30"), ("horizon_s: 2.5", "horizon_s: 0.3")):
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "balance.yaml").write_text(text)
    path = tmp_path / "balance.yaml"
    assert cli.main(["simulate", "--config", str(path), "--case", "2-1"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "objective (mean)" in x)
    printed = float(line.split("objective (mean)")[1].split("N m")[0])
    terms = dict(item.rsplit(" ", 1) for item in line.split("N m: ")[1].split(", "))
    assert list(terms) == ["t10_moment", "l5s1_moment", "cop_shift", "jerk"]
    # The same episode (the CLI computes in float64), its objective by hand from the
    # physics' M and F: |M|; the moment about L5/S1 with the axial part halved; 500 x the
    # CoP shift (M about the floor below T10 over the weight the feet carry); 0.02 x the
    # compensating limbs' jerk. The config's weights, axis weights and points, not the
    # objective module's.
    config = srl_jax.load_config(path)
    result = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    state = (result.theta, result.omega, result.alpha)
    m, f = (np.asarray(fn(system, *state)) for fn in (srl_jax.moment, srl_jax.force))
    l5 = np.array([0.0, 0.0, L5 - T10])
    about_l5 = (m - np.cross(l5, f)) * [1.0, 1.0, 0.5]
    about_floor = m - np.cross([0.0, 0.0, -T10], f)
    weight = (BM + float(np.sum(system.mass))) * G
    shift = np.stack([about_floor[:, 1], -about_floor[:, 0]], -1) / weight
    alpha = np.asarray(result.alpha)[:, list(result.compensating.nonzero()[0])]
    jerk = np.linalg.norm(np.diff(alpha, axis=0, prepend=0.0), axis=-1) / 0.01
    want = {
        "t10_moment": np.linalg.norm(m, axis=-1).mean(),
        "l5s1_moment": np.linalg.norm(about_l5, axis=-1).mean(),
        "cop_shift": 500.0 * np.linalg.norm(shift, axis=-1).mean(),
        "jerk": 0.02 * jerk.mean(),
    }
    report = srl_jax.objective_report(config, result)
    for kind, value in want.items():
        np.testing.assert_allclose(report[kind], value, rtol=1e-9, err_msg=kind)
        np.testing.assert_allclose(float(terms[kind]), value, rtol=1e-3, err_msg=kind)
    np.testing.assert_allclose(printed, sum(want.values()), rtol=1e-4)

"""Robot models as they come: sensors inserted, roles by pattern, limits kept, fast scoring.

The inserted T10 sensors are checked against the hand-made harness of
``configs/two_joint.xml`` and the closed form (a mount body turned and moved); a URDF by
hand; the fast (quadratic) MJX scoring against inverse dynamics per candidate; the joint
ranges and actuator limits by property tests; the Kinova Gen3 backpack example end to end.
"""

import dataclasses
import functools
import types
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from helpers import planner_section
from hypothesis import example, given, settings
from hypothesis import strategies as st

import srl_jax
from srl_jax.app.experiments import scenario_of
from srl_jax.control.rollout import paper_nominal
from srl_jax.core.checks import LimitsWarning, ModelError
from srl_jax.physics.mjx_backend import mjx_outputs, mjx_system_from_model
from srl_jax.setup.models import (
    device_model,
    inertia_warnings,
    joint_forces,
    joint_roles,
    torque_report,
)

outputs = jax.jit(mjx_outputs)

ROOT = Path(__file__).resolve().parents[1]

TWO_JOINT = ROOT / "configs" / "two_joint.xml"
LIMIT = 8.0  # N m, limb 3's shoulder in the property test
RECOMMENDED_PLANNER = planner_section(ROOT / "configs" / "recommended.yaml")


def _hand_made(path):
    """-sensors of the file's own t10 site (the hand-made harness), by MuJoCo on the CPU."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    t, f = model.sensor("t10_torque").adr[0], model.sensor("t10_force").adr[0]

    def wrench(q, v, a):
        data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
        mujoco.mj_inverse(model, data)
        return -np.concatenate([data.sensordata[t : t + 3], data.sensordata[f : f + 3]])

    return wrench


@pytest.mark.parametrize("mount", ["harness", None])
def test_inserted_sensors_equal_the_hand_made_harness(mount):
    # The same file, its own harness site ignored: srl_jax's site on the harness (or, with
    # no mount body, on the world's one child, the harness) reads the same wrench.
    model, sensors = device_model(TWO_JOINT, mount, (0.0, 0.0, 0.0))
    system = mjx_system_from_model(model, sensors)
    ref = _hand_made(TWO_JOINT)
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-lim, lim, (20, 8)) for lim in (np.pi, 3.0, 10.0))
    got = np.asarray(outputs(system, jnp.asarray(q), jnp.asarray(v), jnp.asarray(a)))
    want = np.array([ref(*x) for x in zip(q, v, a, strict=True)])
    np.testing.assert_allclose(got[:, :6], want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_a_turned_and_moved_mount_body_reads_in_h(paper_config, tmp_path):
    # The paper's limbs written in the frame of a harness turned 90 deg about z and moved;
    # T10 given in that frame. The sensors report in H: the closed form's M and F.
    system = srl_jax.build_system(paper_config, dtype=jnp.float64)
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # H <- harness
    offset = np.array([0.1, -0.2, 0.3])  # the harness origin in H
    local = srl_jax.System(
        pivot=jnp.asarray((np.asarray(system.pivot) - offset) @ rot),
        axis=jnp.asarray(np.asarray(system.axis) @ rot),
        zero_direction=jnp.asarray(np.asarray(system.zero_direction) @ rot),
        com_distance=system.com_distance,
        mass=system.mass,
        gravity=system.gravity,
    )
    xml = srl_jax.to_mjcf(local).replace(
        '<body name="harness" pos="0 0 0">',
        '<body name="harness" pos="0.1 -0.2 0.3" euler="0 0 1.5707963267948966">',
    )
    path = tmp_path / "turned.xml"
    path.write_text(xml)
    model, sensors = device_model(path, "harness", tuple(-offset @ rot))
    mjx = mjx_system_from_model(model, sensors)
    rng = np.random.default_rng(1)
    q, v, a = (jnp.asarray(rng.uniform(-lim, lim, (20, 4))) for lim in (np.pi, 3.0, 10.0))
    got = np.asarray(outputs(mjx, q, v, a))[:, :6]
    want = np.concatenate(
        [np.asarray(srl_jax.moment(system, q, v, a)), np.asarray(srl_jax.force(system, q, v, a))],
        -1,
    )
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


URDF = """<robot name="one_arm">
  <link name="base"><inertial><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0 0 -0.3"/><mass value="2.0"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"><inertial><mass value="0.4"/>
    <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="-0.1 0.2 0.0"/><axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.0" effort="30" velocity="1"/></joint>
  <joint name="wrist" type="revolute"><parent link="arm"/><child link="tool"/>
    <origin xyz="0 0 -0.6"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="5" velocity="1"/></joint>
</robot>
"""


def test_a_urdf_by_hand(tmp_path):
    # At rest, hanging: F = -(1 + 2 + 0.4) g z, and about T10 (0.05 m in front of the base
    # link's origin) M = sum r x m g: r_x = -0.05 (base), -0.15 (arm, tool); r_y = 0, 0.2.
    path = tmp_path / "one_arm.urdf"
    path.write_text(URDF)
    model, sensors = device_model(path, "base", (0.05, 0.0, 0.0))
    system = mjx_system_from_model(model, sensors)
    assert system.joint_names == ("shoulder", "wrist")
    assert system.torque_limit == (30.0, 5.0) and system.joint_range[1] == (-2.0, 2.0)
    zero = jnp.zeros(2)
    out = np.asarray(outputs(system, zero, zero, zero))
    g = 9.81
    m_x = -g * (0.2 * 2.0 + 0.2 * 0.4)  # -g sum m r_y
    m_y = g * (-0.05 * 1.0 - 0.15 * 2.4)  # g sum m r_x
    np.testing.assert_allclose(out[:3], [m_x, m_y, 0.0], atol=1e-9)
    np.testing.assert_allclose(out[3:6], [0.0, 0.0, -3.4 * g], atol=1e-9)
    # The shoulder carries arm and tool hanging straight below it: no torque about y.
    np.testing.assert_allclose(out[6:], [0.0, 0.0], atol=1e-9)
    assert any("'tool'" in w and "placeholder" in w for w in inertia_warnings(model))


def test_joint_forces_against_mj_inverse(tmp_path):
    # Each joint's force (the outputs after the wrench) against MuJoCo's own inverse
    # dynamics on the CPU, at random states where every torque is far from zero (hanging
    # still, above, they all vanish, and a swapped column would pass).
    path = tmp_path / "one_arm.urdf"
    path.write_text(URDF)
    model, sensors = device_model(path, "base", (0.05, 0.0, 0.0))
    system = mjx_system_from_model(model, sensors)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    q, v, a = (rng.uniform(-lim, lim, (20, 2)) for lim in (1.0, 2.0, 5.0))
    got = np.asarray(outputs(system, jnp.asarray(q), jnp.asarray(v), jnp.asarray(a)))[:, 6:]
    want = []
    for x in zip(q, v, a, strict=True):
        data.qpos[:], data.qvel[:], data.qacc[:] = x
        mujoco.mj_inverse(model, data)
        want.append(data.qfrc_inverse.copy())
    want = np.asarray(want)
    assert np.abs(want).min() > 1e-3 and np.abs(want[:, 0] - want[:, 1]).min() > 1e-3
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_inertia_warnings_name_the_body(tmp_path):
    xml = """<mujoco><worldbody><body name="frame">
      <body name="light"><joint axis="0 1 0"/>
        <inertial pos="0 0 -0.1" mass="0.4" diaginertia="1 1 1"/></body>
      <body name="ghost" pos="0 0.2 0"><joint axis="0 1 0"/><geom size="0.01" mass="0"/>
        <body name="ok"><inertial pos="0 0 -0.1" mass="1" diaginertia="0.01 0.01 0.01"/>
        </body></body>
    </body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    found = inertia_warnings(model)
    assert len(found) == 2
    assert "'light'" in found[0] and "1.58 m" in found[0]
    assert "'ghost'" in found[1] and "mass 0" in found[1]


def test_joint_roles_by_pattern():
    names = ["l_j1", "l_j2", "r_j1", "r_j2", "r_grip"]
    roles = joint_roles(names, "l_j1", ("r_j*",), ("*",))
    assert roles == [
        ("l_j1", "compensating"),
        ("l_j2", "fixed"),
        ("r_j1", "compensating"),
        ("r_j2", "compensating"),
        ("r_grip", "fixed"),
    ]
    with pytest.raises(ModelError, match="r_grip match no pattern"):
        joint_roles(names, "l_j1", ("r_j*",), ("l_*",))
    with pytest.raises(ModelError, match="pattern 'x_\\*' names no joint"):
        joint_roles(names, "l_j1", ("x_*",), ("*",))


def test_model_problems_are_config_errors(tmp_path):
    text = (ROOT / "configs" / "backpack_7dof.yaml").read_text()
    (tmp_path / "backpack_7dof.xml").write_text(
        (ROOT / "configs" / "backpack_7dof.xml").read_text()
    )
    cases = {
        "mount_body: backpack ": ("mount_body: rucksack ", "'rucksack' is not a body"),
        'fixed: ["left_*"]': ('fixed: ["left_A*1"]', "match no pattern"),
        "t10_m: [0.13, 0.0, -0.209]": ("mjcf: backpack_7dof.xml", "exactly one of"),
    }
    for old, (new, message) in cases.items():
        assert old in text
        (tmp_path / "bad.yaml").write_text(text.replace(old, new))
        with pytest.raises(srl_jax.ConfigError, match=message):
            srl_jax.load_config(tmp_path / "bad.yaml")
    free = tmp_path / "free.xml"
    free.write_text(
        "<mujoco><worldbody><body name='b'><freejoint name='f'/>"
        "<geom size='0.1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(ModelError, match="moves on joint 'f'"):
        device_model(free, "b", (0.0, 0.0, 0.0))


def _two_joint_model(folder, limited=True):
    """configs/two_joint.yaml's model given as a published file: patterns, limits added."""
    xml = TWO_JOINT.read_text()
    # A range on limb 1's shoulder and an actuator limit on limb 3's shoulder.
    xml = xml.replace(
        '<joint name="limb1_shoulder" type="hinge" axis="0 1 0"/>',
        '<joint name="limb1_shoulder" type="hinge" axis="0 1 0" range="-0.1 0.12"/>',
    )
    if limited:
        xml = xml.replace(
            '<joint name="limb3_shoulder" type="hinge" axis="0 1 0"/>',
            '<joint name="limb3_shoulder" type="hinge" axis="0 1 0" '
            f'actuatorfrcrange="-{LIMIT} {LIMIT}"/>',
        )
    (folder / "arms.xml").write_text(xml)
    text = (ROOT / "configs" / "two_joint.yaml").read_text()
    start, end = text.index("model:"), text.index("disturbance:")
    text = (
        text[:start]
        + (
            "model: {file: arms.xml, mount_body: harness, t10_m: [0, 0, 0]}\n"
            "joints: {compensating: ['limb[134]_*'], fixed: ['limb2_elbow']}\n"
        )
        + text[end:]
    )
    (folder / "arms.yaml").write_text(text)
    config = srl_jax.load_config(folder / "arms.yaml")
    return srl_jax.replace(config, {"planner.n_candidates": 200, "planner.n_steps": 250})


@pytest.fixture(scope="module")
def two_joint_file(tmp_path_factory):
    """The two-joint model with a range on limb 1's shoulder and LIMIT on limb 3's."""
    return _two_joint_model(tmp_path_factory.mktemp("two_joint"))


@pytest.fixture(scope="module")
def two_joint_ranged(tmp_path_factory):
    """The same with the range only (no actuator limit: the held planner may plan it)."""
    return _two_joint_model(tmp_path_factory.mktemp("two_joint_ranged"), limited=False)


def test_fast_scoring_equals_inverse_dynamics_per_candidate(two_joint_file):
    # Float64: fast (quadratic) and exact scoring to 1e-9; float32 fast scoring of the
    # same inputs to 1e-4 of the float64 exact scores.
    def scorers(dtype, scoring):
        static, params = srl_jax.build_planner(two_joint_file, dtype=dtype)
        system = srl_jax.build_system(two_joint_file, dtype=dtype)
        static = dataclasses.replace(static, mjx_scoring=scoring)
        fn = jax.jit(functools.partial(srl_jax.score_candidates, static, system, params))
        return static, params, fn

    rng = np.random.default_rng(3)
    with jax.enable_x64(True):
        static, params, fast_fn = scorers(jnp.float64, "quadratic")
        ref_fn = scorers(jnp.float64, "exact")[2]
        scenario = scenario_of(two_joint_file, "1-1", dtype=jnp.float64)
        comp = list(static.compensating)
        cases = []
        for t in (0.3, 1.7):
            nominal = paper_nominal(static, params, scenario, jnp.asarray([t, t + 0.01]))
            theta = nominal.theta[0, comp] + rng.uniform(-0.1, 0.1, 6)
            omega = nominal.omega[0, comp] + rng.uniform(-0.2, 0.2, 6)
            args = (theta, omega, nominal, jnp.asarray(rng.uniform(-0.35, 0.35, (64, 6))))
            fast, ref = np.asarray(fast_fn(*args)), np.asarray(ref_fn(*args))
            assert np.isfinite(ref).sum() > 10
            np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(ref))
            ok = np.isfinite(ref)
            np.testing.assert_allclose(fast[ok], ref[ok], rtol=1e-9)
            cases.append((jax.tree.map(np.asarray, args), ref))
    fast32 = scorers(jnp.float32, "quadratic")[2]
    for args, ref in cases:
        fast = np.asarray(fast32(*jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), args)))
        np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(ref))
        ok = np.isfinite(ref)
        np.testing.assert_allclose(fast[ok], ref[ok], rtol=1e-4)


def _limits_hold(config, theta, omega, *, every_step=False, limited=True):
    """One episode from a random start: the range, the band and the actuator limit hold.

    Limb 1's shoulder never leaves [-0.1, 0.12] rad (the band alone would allow more).
    Limb 3's shoulder's actuator limit (LIMIT, gravity's torque at about 14 deg of hold,
    inside the 20 deg band) holds at every step's start (the forces the episode reports)
    and its period's end:

    * ``every_step``: at every step, fallback steps included (a window to the episode's
      end, from a start whose uncompensated episode keeps the limit: the guarantee's
      premise, checked too);
    * else at every step that found a plan within the limit, the others counted (a short
      window can be left with none: ``benchmarks/limits.py`` measures how often).
    """
    theta = np.asarray(theta)
    theta[2] = 0.0  # limb 3's shoulder starts hanging, where LIMIT can hold it
    start = dict(theta0=theta, omega0=np.asarray(omega) * 0.1)
    result = srl_jax.simulate(config, **start)
    shoulder = np.asarray(result.theta[:, 0])
    assert shoulder.min() >= -0.1 - 1e-5 and shoulder.max() <= 0.12 + 1e-5
    dev = np.asarray(result.theta - result.theta_nominal)[:, [0, 2, 4]]
    assert np.abs(dev).max() <= np.radians(20.0) + 1e-5
    if not limited:
        return result
    system = srl_jax.build_system(config, dtype=jnp.float32)
    if every_step:
        checked_steps = np.ones(len(result.t) - 1, bool)
        off = srl_jax.simulate(config, **start, compensate=False)
        assert np.abs(np.asarray(joint_forces(system, off))[:, 4]).max() <= LIMIT
    else:
        checked_steps = ~np.asarray(result.fallback)[:-1]
        assert checked_steps.sum() >= 50
    # Step k's acceleration at its period's start and end (the report's compiled forces:
    # the same shapes, the last row repeated at the end).
    for ahead in (0, 1):
        theta, omega = (
            x if ahead == 0 else np.concatenate([x[1:], x[-1:]])
            for x in map(np.asarray, (result.theta, result.omega))
        )
        checked = types.SimpleNamespace(theta=theta, omega=omega, alpha=result.alpha)
        forces = np.abs(np.asarray(joint_forces(system, checked))[:, 4])
        assert forces[:-1][checked_steps].max() <= LIMIT * (1 + 1e-5)
        if every_step and ahead == 0:
            assert forces.max() <= LIMIT * (1 + 1e-5)  # the last step too
    report = torque_report(system, result)
    assert [r["joint"] for r in report] == ["limb3_shoulder"]
    return result


def test_optimum_keeps_ranges_and_actuator_limits(two_joint_file):
    # The offline optimum's constraints come from the episode's Task (issue 26), as the
    # planners': limb 1's shoulder range and limb 3's shoulder actuator limit are among
    # them, each checked against the episode's own angles and MuJoCo's inverse dynamics
    # (mj_inverse on the published file) on a plan that breaks both.
    from srl_jax.control.offline import OptimumSettings, episode_problem
    from srl_jax.control.rollout import evaluate_plan

    steps = 30
    config = srl_jax.replace(two_joint_file, {"planner.n_steps": steps})
    analytic = srl_jax.replace(
        srl_jax.load_config(ROOT / "configs" / "paper.yaml"), {"planner.n_steps": steps}
    )
    no_braking = OptimumSettings(terminal_braking=False)
    with jax.enable_x64(True):
        static, params, system = srl_jax.build(config, dtype=jnp.float64)
        c = len(static.compensating)
        # Limb 1's shoulder near its range's top, rising; limb 3's shoulder held out at
        # 0.35 rad, where gravity asks more than LIMIT; the plan: the nominal's.
        theta0 = np.zeros(c)
        theta0[[0, 2]] = 0.11, 0.35
        omega0 = np.zeros(c)
        omega0[0] = 0.1
        scenario = scenario_of(config, theta0=theta0, omega0=omega0, dtype=jnp.float64)

        # Compiled, each model's nominal episode and its constraints at the nominal plan
        # (op by op, the analytic half alone compiled some 800 small kernels).
        @functools.partial(jax.jit, static_argnums=(0, 1))
        def nominal_constraints(static, settings, system, params, scenario):
            result = evaluate_plan(static, system, params, scenario)
            plan = result.alpha[:, np.asarray(static.compensating)]
            problem = episode_problem(static, settings, system, params, scenario)
            return result, problem.constraints(plan)

        result, g = nominal_constraints(static, no_braking, system, params, scenario)
        g = np.asarray(g)
        a_static, a_params, a_system = srl_jax.build(analytic, dtype=jnp.float64)
        a_scenario = scenario_of(analytic, "1-1", dtype=jnp.float64)
        a_comp = np.asarray(a_static.compensating)
        _, a_g = nominal_constraints(a_static, OptimumSettings(), a_system, a_params, a_scenario)
    # The analytic model: the band, the box and the terminal braking condition, no more.
    assert a_g.shape == (4 * steps * len(a_comp) + 2 * len(a_comp),)

    band_and_box = 4 * steps * c
    ranges = g[band_and_box : band_and_box + 2 * steps * c].reshape(2, steps, c)
    theta = np.asarray(result.theta)[1:, 0]  # limb 1's shoulder at steps 1..T-1
    np.testing.assert_allclose(ranges[0, :-1, 0], theta - 0.12, atol=1e-12)
    np.testing.assert_allclose(ranges[1, :-1, 0], -0.1 - theta, atol=1e-12)
    assert ranges[0, :, 0].max() > 0.0  # the plan leaves the range

    forces = g[band_and_box + 2 * steps * c :]
    assert forces.shape == (steps,)  # one limited joint
    model = mujoco.MjModel.from_xml_path(str(Path(config.source).parent / "arms.xml"))
    data = mujoco.MjData(model)
    want = []
    for k in range(steps):
        data.qpos[:], data.qvel[:], data.qacc[:] = (
            np.asarray(x[k]) for x in (result.theta, result.omega, result.alpha)
        )
        mujoco.mj_inverse(model, data)
        want.append(abs(data.qfrc_inverse[4]) / LIMIT - 1.0)
    np.testing.assert_allclose(forces, want, atol=1e-9)
    assert max(want) > 0.0  # the plan exceeds the limit


_starts = dict(
    theta=st.lists(st.floats(-0.08, 0.1), min_size=6, max_size=6),
    omega=st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6),
)


def test_the_held_planner_refuses_actuator_limits(two_joint_file):
    # It looks one period ahead and can leave a joint where gravity alone asks more than
    # its limit (benchmarks/limits.py): one line naming the planner that keeps them.
    from srl_jax.control.layer import check_limits_kept
    from srl_jax.core.checks import InputError

    with pytest.raises(InputError) as caught:
        srl_jax.simulate(two_joint_file, "1-1")
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("planner.kind: value 'held' is not allowed on a model with")
    assert "limb3_shoulder 8" in message and "'rh_hybrid'" in message
    # A receding window shorter than the episode is planned, with a warning that says
    # what it does not keep; one to the episode's end is not warned about.
    for horizon_s, warned in ((0.2, True), (2.5, False)):
        config = srl_jax.replace(
            two_joint_file,
            {"planner.kind": "rh_sampling", "planner.plan.horizon_s": horizon_s},
        )
        static, _, system = srl_jax.build(config)
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            check_limits_kept(static, system, static.n_steps)
        assert [w.category for w in seen] == ([LimitsWarning] if warned else [])
        if warned:
            assert str(seen[0].message).startswith("planner.plan.horizon_s: a window of 20")


@settings(max_examples=2, deadline=None)
@given(**_starts)
def test_the_held_planner_keeps_the_ranges(two_joint_ranged, theta, omega):
    _limits_hold(two_joint_ranged, theta, omega, limited=False)


@pytest.mark.slow
@settings(max_examples=1, deadline=None)
@given(**_starts)
# From rest, a 0.2 s window applied 8.39 N m at a step with no plan within the limit.
@example(theta=[0.0] * 6, omega=[0.0] * 6)
def test_a_window_to_the_end_keeps_the_limits_at_every_step(two_joint_file, theta, omega):
    # The recommended planner (configs/recommended.yaml's section): its shifted previous
    # plan keeps the limit over the rest of the episode once a plan has, and at the first
    # step the nominal continuation (the uncompensated episode, within the limit here) does.
    config = srl_jax.replace(two_joint_file, RECOMMENDED_PLANNER)
    result = _limits_hold(config, theta, omega, every_step=True)
    assert float(result.moment_norm.mean()) <= float(result.moment_norm_off.mean()) * (1 + 1e-6)


@pytest.mark.slow
@settings(max_examples=1, deadline=None)
@given(**_starts)
# A start from which a plan's first period ended 7e-5 over the limit at its acceleration
# (then unchecked: only the periods' starts were).
@example(theta=[0.0] * 6, omega=[0.25, 0.0, 0.287109375, 0.0, 0.0, 0.0])
def test_receding_plans_keep_the_limits(two_joint_file, theta, omega):
    # A receding plan of 0.2 s (16 plans a step): the range is a second band of its safety
    # filter, and a plan over an actuator limit in its window (or on braking after it) is
    # infeasible. Its window ends before the episode does, so the limit is checked at the
    # steps that found a plan within it (warned: test_the_held_planner_refuses_...).
    config = srl_jax.replace(
        two_joint_file,
        {
            "planner.kind": "rh_sampling",
            "planner.n_candidates": 16,
            "planner.plan.horizon_s": 0.2,
            "planner.plan.knot_period_s": 0.05,
        },
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=LimitsWarning)
        _limits_hold(config, theta, omega)


def _window_tasks(config, case):
    """A window's tasks and steps on the window model, in float64 (under ``jax.enable_x64``).

    Returns a namespace: the config's planner (``static``, ``params``), ``case``'s nominal
    ``episode``, ``task_at(k, theta, omega, peak=None)``: step k's window task
    (:func:`srl_jax.task.window.window_task`) on the window model fitted once to that
    episode, as the rollout fits it, and ``inputs_at(k, theta, omega, key, plan)``: the
    :class:`~srl_jax.planners.base.StepInputs` of the config's planner at that step (no
    peak bound; call both inside a jitted function).
    """
    from srl_jax.core.types import Nominal
    from srl_jax.physics.mjx_scoring import window_model
    from srl_jax.planners.base import StepInputs
    from srl_jax.task.task import make_task
    from srl_jax.task.window import window_task

    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    periods = static.horizon
    scenario = scenario_of(config, case, dtype=jnp.float64)
    rows = jnp.arange(static.n_steps + periods + 1, dtype=jnp.float64) * params.dt
    episode = paper_nominal(static, params, scenario, rows)
    fitted = jax.jit(functools.partial(window_model, static))(system, params, episode)

    def nominal_at(k):
        return Nominal(*(jax.lax.dynamic_slice_in_dim(x, k, periods + 1) for x in episode[:3]))

    def task_at(k, theta, omega, peak=None):
        return window_task(
            make_task(static, system, params, nominal_at(k)),
            theta,
            omega,
            static.n_steps - k,
            model=fitted.rows(k, periods + 1),
            peak=peak,
        )

    def inputs_at(k, theta, omega, key, plan):
        previous = jnp.zeros(len(static.compensating), jnp.float64)
        window = fitted.rows(k, periods + 1)
        return StepInputs(
            static, system, params, key, previous, plan, theta, omega, nominal_at(k),
            jnp.asarray(static.n_steps - k), window,
        )  # fmt: skip

    return types.SimpleNamespace(
        static=static, params=params, episode=episode, task_at=task_at, inputs_at=inputs_at
    )


def test_a_receding_step_keeps_the_range_and_descends_where_no_plan_keeps_the_limits(
    two_joint_file,
):
    # A receding step's filter keeps limb 1's shoulder in its range (a second band), and a
    # step (planners/receding.py) where no plan it scores keeps the bounds applies the plan
    # that exceeds them least, then descends from it on their smooth squared excess
    # (WindowTask.smooth_excess), kept if the check (evaluate's excess: the largest joint
    # force over its limit, minus 1, or |M| over the peak bound) finds it within them or
    # exceeding them less. rh_sampling, 16 plans, a 0.2 s window, float64; a whole episode
    # of it keeps both in the slow tier (test_receding_plans_keep_the_limits).
    from srl_jax.planners import make_planner
    from srl_jax.planners.plans import interpolation_tables, n_knots

    config = srl_jax.replace(
        two_joint_file,
        {"planner.kind": "rh_sampling", "planner.n_candidates": 16, "planner.plan.horizon_s": 0.2},
    )
    with jax.enable_x64(True):
        window = _window_tasks(config, "1-1")
        static, params, episode, task_at = (
            window.static,
            window.params,
            window.episode,
            window.task_at,
        )
        periods, comp, k = static.horizon, list(static.compensating), 120
        planner = make_planner(static)
        knots = n_knots(periods, static.knot_periods)
        b = interpolation_tables(periods, static.knot_periods, knots, static.interpolation)[0]

        @jax.jit
        def scored(theta, omega, plans, peak):
            task = task_at(k, theta, omega, peak)
            smooth = jax.vmap(lambda r: task.smooth_excess(task.project(r)))(plans)
            evaluated = jax.vmap(task.evaluate)(plans)
            return smooth, evaluated.excess, evaluated.top, evaluated.r

        @jax.jit
        def one_step(theta, omega):
            plan = planner.init(params, len(comp), jnp.float64)
            choice, plan = planner.step(window.inputs_at(k, theta, omega, jax.random.key(0), plan))
            applied = jnp.asarray(b)[plan.phase] @ plan.knots  # and the nominal's: zeros
            plans = jnp.stack([applied, jnp.zeros_like(applied)])
            applied, nominal = jax.vmap(task_at(k, theta, omega).evaluate_exact)(plans).excess
            return choice.fallback, applied, nominal

        # The descent and the check must see the same bounds: the actuator limit at the
        # period starts and at the first period's end (at its acceleration), and the peak
        # guard's bound on |M|. When the descent saw the limits at the period starts only,
        # it reached plans it took for within them that the check found over the peak, and
        # benchmarks/limits.py's start 14 of the tool-in-hand backpack fell back at 67
        # steps. Random plans with limb 3's shoulder where gravity's torque nears its limit
        # (41 of the 64 over a bound, 25 of them over the peak only, 23 within):
        rng = np.random.default_rng(5)
        theta = episode.theta[k, comp] + np.asarray([0.02, 0.02, 0.225, 0.02, 0.02, 0.02])
        omega = episode.omega[k, comp] + rng.uniform(-0.03, 0.03, 6)
        plans = jnp.asarray(rng.uniform(-0.35, 0.35, (64, periods, 6)))
        _, limits_only, top, _ = (np.asarray(x) for x in scored(theta, omega, plans, jnp.inf))
        peak = float(np.median(top))  # a bound half the plans exceed
        smooth, excess, _, _ = (np.asarray(x) for x in scored(theta, omega, plans, peak))
        over, within = excess > 1e-6, excess < -1e-6
        assert over.sum() >= 8 and within.sum() >= 8
        assert np.any(over & (limits_only < -1e-6))  # over the peak only: both must see it
        assert np.any(over & (limits_only > 1e-6))  # and over the limits
        assert np.all(smooth[over] > 0.0)  # the descent sees every bound the check finds over
        assert np.all(smooth[within] == 0.0)  # and none that the check keeps

        # Limb 1's shoulder 8 mrad below its range's top (0.12 rad), rising at 0.06 rad/s:
        # the filter brakes every plan inside the range (without the range, the filtered
        # plans all passed 0.12 rad, to 0.1257), as unfiltered they all would.
        rising = np.array(theta), np.array(omega)
        rising[0][0], rising[1][0] = 0.112, 0.06
        filtered = np.asarray(scored(*rising, plans, jnp.inf)[3])
        dt, alpha_nominal = float(params.dt), np.asarray(episode.alpha[k : k + periods, comp[0]])

        def shoulder(r):  # (64, P) limb 1's shoulder at the window's period ends (rad)
            a = alpha_nominal + r[:, :, 0]
            v = rising[1][0] + dt * (np.cumsum(a, 1) - a)
            return rising[0][0] + np.cumsum(v * dt + 0.5 * a * dt**2, 1)

        assert shoulder(filtered).max() <= 0.12 + 1e-9
        assert np.all(shoulder(np.asarray(plans)).max(1) > 0.12)

        # One step at two states of that shoulder 0.3 rad past its nominal, where gravity's
        # torque alone exceeds the limit: moving with the nominal, where the descent gains
        # nothing, and swinging back at 0.2 rad/s, where it gains. The nominal continuation
        # is always among the plans a step scores: the applied plan exceeds the limit no
        # more than it does (here the least). Where the step applied the plan exceeding
        # most (then descended), the first state's excess was 0.236 (the least: 0.196);
        # without the descent, the second state's was 0.196 (with it: 0.098).
        # benchmarks/planted_mutations.py plants both.
        theta = episode.theta[k, comp] + np.asarray([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
        steps = {}
        for rate in (0.0, -0.2):
            omega = episode.omega[k, comp] + np.asarray([0.0, 0.0, rate, 0.0, 0.0, 0.0])
            fallback, applied, nominal = (float(x) for x in one_step(theta, omega))
            assert fallback and applied > 0.0 and nominal > 0.0  # no plan within the limit
            steps[rate] = applied, nominal
    assert steps[0.0][0] <= steps[0.0][1] + 1e-9  # the least exceeding, not another
    assert steps[-0.2][0] <= steps[-0.2][1] - 0.05  # and the descent lowered it


def _limit_shares(system, result):
    """(T, joints) every step's joint forces over their actuator limits (inf: no limit)."""
    return np.abs(np.asarray(joint_forces(system, result))) / np.asarray(system.torque_limit)


def test_the_backpack_example_is_as_published():
    # configs/backpack_7dof.yaml as a new user gets it: the roles, Kinova's published limits
    # and inertias (no warning), the recommended planner with the peak guard. Its episodes
    # run in benchmarks/limits.py (20 random starts: limits kept and never above the
    # uncompensated mean or max in all, results/limits_cpu.log); the command line runs the
    # same 14-joint model, with a tool in the hand, in the test below.
    config = srl_jax.load_config(ROOT / "configs" / "backpack_7dof.yaml")
    assert len(config.limb_names) == 14 and config.compensating_limbs == tuple(range(7, 14))
    assert config.disturbing_limb == 1 and config.fixed_limbs == (0, 2, 3, 4, 5, 6)
    assert config.planner.kind == "rh_hybrid" and config.planner.plan.peak_guard
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the published inertias raise no warning
        system = srl_jax.build_system(config)
    assert system.torque_limit == (39.0,) * 4 + (9.0,) * 3 + (39.0,) * 4 + (9.0,) * 3
    tool = srl_jax.load_config(ROOT / "configs" / "backpack_7dof_tool.yaml")
    assert tool.planner == config.planner and tool.cases == config.cases


@pytest.mark.slow
def test_the_tool_in_hand_keeps_the_actuator_limits_at_every_step(capsys):
    # configs/backpack_7dof_tool.yaml: the backpack's file with a 3 kg tool in the right
    # hand and nothing else changed, where the right arm's limits bind (case 2-1 starts at
    # 0.92 of the shoulder's 39 N m). From case 2-1 every step's joint forces keep within
    # the limits, fallback steps included, and mean and max |M| are never above the
    # uncompensated episode's. benchmarks/limits.py runs 20 random starts of this config
    # (results/limits_cpu.log: kept in all 20, never above uncompensated in any); one compiled
    # episode serves every run here (compensate=False is the uncompensated one).
    published = (ROOT / "configs" / "backpack_7dof.xml").read_text().splitlines()
    tool = (ROOT / "configs" / "backpack_7dof_tool.xml").read_text().splitlines()
    added = [line for line in tool if line not in published]
    assert any('name="right_tool"' in line for line in added)
    assert any('mass="3.0"' in line for line in added)
    assert all(line in tool for line in published if "<mujoco model" not in line)

    from srl_jax import cli

    # The command line first (it sets JAX's config, which clears the compiled episodes),
    # then the same compiled episode through the API.
    path = ROOT / "configs" / "backpack_7dof_tool.yaml"
    assert cli.main(["simulate", "--config", str(path), "--case", "2-1"]) == 0
    assert "largest joint force against its actuator limit" in capsys.readouterr().out
    config = srl_jax.load_config(path)
    system = srl_jax.build_system(config)
    on = srl_jax.simulate(config, "2-1")
    assert np.degrees(np.abs(np.asarray(on.theta - on.theta_nominal))).max() <= 20 + 1e-3
    ranges = np.asarray(system.joint_range)[7:]
    theta = np.asarray(on.theta)[:, 7:]
    assert np.all((theta >= ranges[:, 0] - 1e-5) & (theta <= ranges[:, 1] + 1e-5))
    off = srl_jax.simulate(config, "2-1", compensate=False)
    assert _limit_shares(system, off).max() <= 1.0  # the guarantee's premise
    shares = _limit_shares(system, on)
    assert 0.9 < shares.max() <= 1.0 + 1e-5, shares.max()  # the limits bind, and hold
    np.testing.assert_allclose(on.moment_norm_off, off.moment_norm, rtol=1e-6)
    assert float(on.moment_norm.mean()) < float(off.moment_norm.mean())
    assert float(on.moment_norm.max()) <= float(off.moment_norm.max()) * (1 + 1e-5)
    # Starts 11 and 14 of benchmarks/limits.py's (seed 0), whose uncompensated episodes go
    # over a limit. At 11 the plans first found at some steps ask too much of the motors,
    # and the gradient steps towards the limits bring them back within (measured 0.972 x
    # a limit at worst; without those steps 1.016, and 13 steps fell back). At 14 the
    # plans within the limits are over the peak guard's bound, and the steps reach one
    # within both only when they see both (blind to the peak: 1.017 x at worst and 67
    # steps fell back, benchmarks/results/limits_cpu.json at 39e000f; with both, within
    # the limits and none).
    rng = np.random.default_rng(0)
    posture = np.radians(config.cases["2-1"].theta0_deg)
    drawn = [
        (posture + np.radians(rng.uniform(-15, 15, 7)), np.radians(rng.uniform(-10, 10, 7)))
        for _ in range(15)
    ]
    for theta0, omega0 in (drawn[11], drawn[14]):
        off = srl_jax.simulate(config, theta0=theta0, omega0=omega0, compensate=False)
        assert _limit_shares(system, off).max() > 1.0
        on = srl_jax.simulate(config, theta0=theta0, omega0=omega0)
        shares = _limit_shares(system, on)
        assert shares.max() <= 1.0 + 1e-5, shares.max()
        assert float(on.moment_norm.max()) <= float(off.moment_norm.max()) * (1 + 1e-5)


def test_window_model_scores_plans_as_inverse_dynamics_does():
    # A receding window's model (fitted once per episode) against inverse dynamics per
    # plan and period, float64: exact on the nominal continuation from the nominal state
    # (the fit's centre), and close enough on random plans from random states (the band is
    # 20 deg, 30 for the elbows) to rank them as inverse dynamics does.
    from srl_jax.planners.receding import CHECKED_LIMITED

    config = srl_jax.replace(
        srl_jax.load_config(ROOT / "configs" / "two_joint.yaml"),
        {"planner.kind": "rh_sampling", "planner.plan.horizon_s": 0.2},
    )
    with jax.enable_x64(True):
        window = _window_tasks(config, "2-1")
        static, episode, task_at = window.static, window.episode, window.task_at
        periods, comp = static.horizon, list(static.compensating)

        @jax.jit
        def both(k, theta, omega, plans):
            task = task_at(k, theta, omega)
            return jax.vmap(task.evaluate)(plans), jax.vmap(task.evaluate_exact)(plans)

        rng = np.random.default_rng(1)
        for k in (0, 120):
            at = episode.theta[k, comp], episode.omega[k, comp]
            # (32 copies of the nominal plan: the random plans' shape, one compiled program)
            fast, exact = both(k, *at, jnp.zeros((32, periods, 6)))
            np.testing.assert_allclose(fast.cost, exact.cost, rtol=1e-12)
            # Random states and plans: the model, a quadratic through points at the band's
            # edge, is off by well under 1 % of the cost in the median, and what the
            # planner relies on holds: among the plans it ranks best (CHECKED_LIMITED,
            # then scored exactly) is one within 0.1 % of the exactly best plan.
            theta = at[0] + rng.uniform(-0.3, 0.3, 6)
            omega = at[1] + rng.uniform(-0.2, 0.2, 6)
            plans = jnp.asarray(rng.uniform(-0.5, 0.5, (32, periods, 6)))
            fast, exact = both(k, theta, omega, plans)
            fast, exact = np.asarray(fast.cost), np.asarray(exact.cost)
            assert np.all(np.isfinite(exact))
            relative = np.abs(fast - exact) / exact
            assert np.median(relative) < 1e-2 and relative.max() < 2e-2
            top = np.argsort(fast)[:CHECKED_LIMITED]
            assert exact[top].min() <= 1.001 * exact.min()
            assert relative.max() > 1e-6  # a model, not inverse dynamics again

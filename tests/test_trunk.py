"""A wearer who moves (issue 28): the trunk turning about L5/S1, sensed and predicted.

The reference is MuJoCo's own: the trunk a body on three driven hinges at the pivot, the
harness and the limbs below it, M and F read off the T10 sensors of ``mj_inverse``.
"""

import dataclasses
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import ROOT

import srl_jax
from srl_jax.control.rollout import paper_nominal
from srl_jax.core.types import PointLoads
from srl_jax.physics.dynamics import moment_about_t10, wrench_at_t10
from srl_jax.physics.loads import load_wrench, with_trunk
from srl_jax.physics.mjx_backend import mjx_outputs, mjx_system
from srl_jax.physics.sensing import imu_readings, sense_trunk
from srl_jax.physics.trunk import TrunkState, angular_motion, rotation, trunk_at, trunk_motion
from srl_jax.setup.build import build_trunk
from srl_jax.setup.config import ConfigError, load_config

CONFIGS = ROOT / "configs"
PIVOT = np.array([0.0, 0.0, -0.209])


def _mujoco_wrench(model, q, v, a, xfrc=None):
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
    if xfrc is not None:
        data.xfrc_applied[:] = xfrc
    mujoco.mj_inverse(model, data)
    t, f = model.sensor("t10_torque").adr[0], model.sensor("t10_force").adr[0]
    return -np.concatenate([data.sensordata[t : t + 3], data.sensordata[f : f + 3]]), data


def test_angular_velocity_is_that_of_the_rotation():
    """w in H from the Cardan rates equals vee(R^T dR/dt), by differentiating R itself."""
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, v, a = (jnp.asarray(rng.uniform(-1, 1, 3)) for _ in range(3))
        r, dr = jax.jvp(rotation, (q,), (v,))
        skew = r.T @ dr
        w = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        state = TrunkState(q, v, a, jnp.zeros(3))
        got, alpha = angular_motion(state)
        np.testing.assert_allclose(got, w, atol=1e-14)

        def w_of(t, q=q, v=v, a=a):
            qt, vt = q + v * t + 0.5 * a * t**2, v + a * t
            rt, drt = jax.jvp(rotation, (qt,), (vt,))
            m = rt.T @ drt
            return jnp.array([m[2, 1], m[0, 2], m[1, 0]])

        numeric = jax.jvp(w_of, (0.0,), (1.0,))[1]
        np.testing.assert_allclose(alpha, numeric, atol=1e-12)


def test_rotation_order_and_signs():
    """Flexion tips the head forward, lateral bending to the right, axial turns the front left."""
    up, front = np.array([0, 0, 1.0]), np.array([1.0, 0, 0])
    assert (np.asarray(rotation(jnp.array([0.3, 0, 0]))) @ up)[0] > 0  # forward (+x)
    assert (np.asarray(rotation(jnp.array([0, 0.3, 0]))) @ up)[1] < 0  # right (-y)
    assert (np.asarray(rotation(jnp.array([0, 0, 0.3]))) @ front)[1] > 0  # left (+y)
    q = jnp.array([0.4, -0.2, 0.7])
    rx = np.asarray(rotation(jnp.array([0, -0.2, 0])))
    ry = np.asarray(rotation(jnp.array([0.4, 0, 0])))
    rz = np.asarray(rotation(jnp.array([0, 0, 0.7])))
    np.testing.assert_allclose(rotation(q), ry @ rx @ rz, atol=1e-15)


def test_moving_frame_matches_mujoco_on_both_backends(paper_config):
    """Closed form and MJX against mj_inverse on the trunk's hinges: 30 random states and
    trunk motions, with payloads and forces in both frames, within 1e-9 (float64)."""
    system = srl_jax.build_system(paper_config, dtype=jnp.float64)
    places = ((1, 0.811), (0, 0.5))
    frames = ("world", "limb")
    xml = srl_jax.to_mjcf(system, load_sites=places, trunk_pivot=PIVOT)
    model = mujoco.MjModel.from_xml_string(xml)
    assert [model.joint(j).name for j in range(3)] == [
        "trunk_flexion",
        "trunk_lateral",
        "trunk_axial",
    ]
    msys = mjx_system(system, load_sites=places, trunk_pivot=PIVOT)
    assert msys.n_limbs == 4 and msys.trunk_dofs == 3
    names = ["load0", "load1"]
    sites = tuple(model.site(n).id for n in names)
    bodies = tuple(int(model.site_bodyid[s]) for s in sites)
    rng = np.random.default_rng(28)
    count = 30
    tq = rng.uniform(-0.8, 0.8, (count, 3))
    tv, ta = rng.uniform(-2, 2, (count, 3)), rng.uniform(-8, 8, (count, 3))
    q = rng.uniform(-np.pi, np.pi, (count, 4))
    v, a = rng.uniform(-3, 3, (count, 4)), rng.uniform(-10, 10, (count, 4))
    mass = rng.uniform(0.0, 4.0, (count, 2))
    force = rng.normal(0.0, 30.0, (count, 2, 3))
    trunk = TrunkState(*(jnp.asarray(x) for x in (tq, tv, ta)), jnp.broadcast_to(PIVOT, (count, 3)))
    common = dict(mass=jnp.asarray(mass), force=jnp.asarray(force), trunk=trunk, frame=frames)
    closed = PointLoads(
        distance=jnp.broadcast_to(jnp.asarray([d for _, d in places]), (count, 2)),
        limb=(1, 0),
        site=(-1, -1),
        body=(-1, -1),
        **common,
    )
    on_sites = PointLoads(
        distance=jnp.zeros((count, 2)), limb=(1, 0), site=sites, body=bodies, **common
    )
    only_trunk = with_trunk(None, trunk)
    state = [jnp.asarray(x) for x in (q, v, a)]
    got = np.asarray(jax.jit(wrench_at_t10)(system, *state, closed))
    bare = np.asarray(jax.jit(wrench_at_t10)(system, *state, only_trunk))
    out = np.asarray(jax.jit(mjx_outputs)(msys, *state, on_sites))
    worst = 0.0
    spec = mujoco.MjSpec.from_string(xml)
    for k in range(count):
        full = (np.concatenate([tq[k], q[k]]), np.concatenate([tv[k], v[k]]))
        acc = np.concatenate([ta[k], a[k]])
        plain, _ = _mujoco_wrench(model, *full, acc)
        worst = max(worst, np.max(np.abs(bare[k] - plain)) / np.max(np.abs(plain)))
        # Payloads welded at their sites, forces applied there (the world frame: world).
        ref_spec = spec.copy()
        for name, m in zip(names, mass[k], strict=True):
            site = ref_spec.site(name)
            body = site.parent.add_body(name=f"payload_{name}")
            body.pos, body.ipos = list(site.pos), [0.0, 0.0, 0.0]
            body.mass, body.inertia, body.explicitinertial = float(m), [1e-15] * 3, True
        ref = ref_spec.compile()
        data = mujoco.MjData(ref)
        data.qpos[:], data.qvel[:] = full
        mujoco.mj_kinematics(ref, data)
        xfrc = np.zeros((ref.nbody, 6))
        for name, frame, f in zip(names, frames, force[k], strict=True):
            s = ref.site(name).id
            b = ref.site_bodyid[s]
            f = data.site_xmat[s].reshape(3, 3) @ f if frame == "limb" else f
            xfrc[b, :3] += f
            xfrc[b, 3:] += np.cross(data.site_xpos[s] - data.xipos[b], f)
        expect, _ = _mujoco_wrench(ref, *full, acc, xfrc)
        scale = np.max(np.abs(expect))
        worst = max(worst, np.max(np.abs(got[k] - expect)) / scale)
        worst = max(worst, np.max(np.abs(out[k, :6] - expect)) / scale)
    assert worst < 1e-9, worst


@pytest.mark.slow
def test_joint_forces_with_a_moving_trunk_replay_through_mujoco(paper_config):
    """MJX's joint forces on a moving trunk: forward dynamics with them (and the trunk's
    own hinge forces) gives back the limbs' accelerations."""
    system = srl_jax.build_system(paper_config, dtype=jnp.float64)
    xml = srl_jax.to_mjcf(system, trunk_pivot=PIVOT)
    model = mujoco.MjModel.from_xml_string(xml)
    msys = mjx_system(system, trunk_pivot=PIVOT)
    rng = np.random.default_rng(5)
    outputs = jax.jit(mjx_outputs)
    for _ in range(5):
        full = [rng.uniform(-1, 1, 7) for _ in range(3)]
        trunk = TrunkState(*(jnp.asarray(x[:3]) for x in full), jnp.asarray(PIVOT))
        out = np.asarray(
            outputs(msys, *(jnp.asarray(x[3:]) for x in full), with_trunk(None, trunk))
        )
        _, data = _mujoco_wrench(model, *full)
        np.testing.assert_allclose(out[6:], data.qfrc_inverse[3:], rtol=1e-10, atol=1e-10)


def test_a_trunk_held_at_an_angle_is_the_still_trunk_with_gravity_turned(paper_config):
    """Exactly (bit for bit): zero rates and accelerations leave only R^T g."""
    system = srl_jax.build_system(paper_config, dtype=jnp.float64)
    rng = np.random.default_rng(1)
    q = jnp.asarray(rng.uniform(-np.pi, np.pi, (50, 4)))
    v, a = jnp.asarray(rng.uniform(-3, 3, (50, 4))), jnp.asarray(rng.uniform(-9, 9, (50, 4)))
    for angle in ([0.7, 0.0, 0.0], [0.3, -0.4, 0.9]):
        angle = jnp.asarray(angle)
        held = TrunkState(angle, jnp.zeros(3), jnp.zeros(3), jnp.asarray(PIVOT))
        turned = system._replace(gravity=rotation(angle).T @ system.gravity)
        got = moment_about_t10(system, q, v, a, with_trunk(None, held))
        np.testing.assert_array_equal(got, moment_about_t10(turned, q, v, a))
        # The planners' fast model (still basis plus the frame's part) agrees to round-off.
        extra = load_wrench(system, with_trunk(None, held), q, v, a)[..., :3]
        np.testing.assert_allclose(moment_about_t10(system, q, v, a) + extra, got, atol=1e-12)


def test_the_recommended_bending_config_runs_and_is_never_worse(paper_config):
    """configs/bending.yaml, case 2-1 with the trunk predicted: mean |M| at or below no
    compensation; every step's |M| equals the moving-frame sums in NumPy at the true trunk."""
    config = load_config(CONFIGS / "bending.yaml")
    result = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    assert float(result.moment_norm.mean()) < float(result.moment_norm_off.mean())
    np.testing.assert_allclose(np.rad2deg(np.max(result.trunk[:, 0])), 40.0, atol=1e-9)
    _, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    truth = trunk_motion(params.trunk, result.t)
    np.testing.assert_allclose(result.trunk, truth.angle, atol=1e-12)
    moment = _numpy_moment(system, truth, result.theta, result.omega, result.alpha)
    np.testing.assert_allclose(result.moment, moment, atol=1e-10)


def _numpy_moment(system, trunk, theta, omega, alpha):
    """SPEC section 3 in a frame turning about the pivot, written out in NumPy."""
    p, u, d = (np.asarray(x) for x in (system.pivot, system.axis, system.zero_direction))
    e = np.cross(u, d)
    l, m, g0 = np.asarray(system.com_distance), np.asarray(system.mass), np.asarray(system.gravity)
    out = []
    for k in range(theta.shape[0]):
        q, qd, qdd = (np.asarray(x[k]) for x in (trunk.angle, trunk.rate, trunk.acceleration))
        c = np.asarray(trunk.pivot[k])
        cx, sx, cy, sy, cz, sz = (
            np.cos(q[1]),
            np.sin(q[1]),
            np.cos(q[0]),
            np.sin(q[0]),
            np.cos(q[2]),
            np.sin(q[2]),
        )
        ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        w = rz.T @ rx.T @ (qd[0] * np.array([0, 1.0, 0])) + rz.T @ (qd[1] * np.array([1.0, 0, 0]))
        w = w + qd[2] * np.array([0, 0, 1.0])
        h = 1e-6  # alpha by a central difference of w along the motion
        ws = []
        for s in (-h, h):
            qs, qds = q + qd * s + 0.5 * qdd * s * s, qd + qdd * s
            r = np.asarray(trunk_state_w(qs, qds))
            ws.append(r)
        alpha_t = (ws[1] - ws[0]) / (2 * h)
        g = (ry @ rx @ rz).T @ g0
        total = np.zeros(3)
        th, om, al = (np.asarray(x[k]) for x in (theta, omega, alpha))
        for i in range(len(m)):
            radial = np.cos(th[i]) * d[i] + np.sin(th[i]) * e[i]
            tangent = -np.sin(th[i]) * d[i] + np.cos(th[i]) * e[i]
            r = p[i] + l[i] * radial
            v = l[i] * om[i] * tangent
            a = l[i] * al[i] * tangent - l[i] * om[i] ** 2 * radial
            rho = r - c
            acc = a + np.cross(alpha_t, rho) + np.cross(w, np.cross(w, rho)) + 2 * np.cross(w, v)
            total += np.cross(r, m[i] * (g - acc))
        out.append(total)
    return np.asarray(out)


def trunk_state_w(q, qd):
    """w (3,) in H of Cardan angles q and rates qd (the test's own NumPy)."""
    cx, sx, cz, sz = np.cos(q[1]), np.sin(q[1]), np.cos(q[2]), np.sin(q[2])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz.T @ rx.T @ np.array([0, qd[0], 0]) + rz.T @ np.array([qd[1], 0, 0]) + [0, 0, qd[2]]


def test_no_wearer_block_and_a_zero_bend_give_todays_episode(paper_config):
    """A config without ``wearer`` is today's; a bend of 0 deg goes through the moving
    frame's code and gives the same episode (a still trunk's terms are exact zeros)."""
    config = srl_jax.replace(paper_config, {"planner.n_steps": 60, "planner.n_candidates": 300})
    base = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    assert base.trunk is None
    zero = srl_jax.replace(config, {"wearer": {"motion": {"kind": "bend", "flexion_deg": 0.0}}})
    moved = srl_jax.simulate(zero, "2-1", dtype=jnp.float64)
    np.testing.assert_allclose(moved.moment_norm, base.moment_norm, rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved.theta, base.theta, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(moved.trunk, np.zeros((60, 3)))


def test_bend_sway_and_recorded_motions(paper_config):
    """Each kind's angles, and rates and accelerations that are their derivatives."""
    cases = {
        "bend": {"kind": "bend", "flexion_deg": 30, "lateral_deg": -10, "start_s": 0.3,
                 "duration_s": 0.8, "hold_s": 0.4},
        "sway": {"kind": "sway", "amplitude_deg": [10, 5, 0], "period_s": [1.5, 2.0, 2.0]},
    }  # fmt: skip
    t = jnp.linspace(0.0, 2.5, 251)
    for name, motion in cases.items():
        config = srl_jax.replace(paper_config, {"wearer": {"motion": motion}})
        schedule = build_trunk(config, dtype=jnp.float64)
        state = trunk_motion(schedule, t)
        rate = jax.vmap(jax.jacfwd(lambda s, m=schedule: trunk_motion(m, s).angle))(t)
        acc = jax.vmap(jax.jacfwd(lambda s, m=schedule: trunk_motion(m, s).rate))(t)
        np.testing.assert_allclose(state.rate, rate, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(state.acceleration, acc, atol=1e-7, err_msg=name)
    bend = trunk_motion(
        build_trunk(
            srl_jax.replace(paper_config, {"wearer": {"motion": cases["bend"]}}), dtype=jnp.float64
        ),
        jnp.asarray([0.0, 0.3, 1.1, 1.5, 2.3, 2.5]),
    )
    np.testing.assert_allclose(np.rad2deg(bend.angle[:, 0]), [0, 0, 30, 30, 0, 0], atol=1e-9)
    np.testing.assert_allclose(np.rad2deg(bend.angle[2, 1]), -10, atol=1e-9)
    config = load_config(CONFIGS / "bending.yaml")
    recorded = srl_jax.replace(config, {"wearer": config.cases["recorded"].wearer.model_dump()})
    schedule = build_trunk(recorded, dtype=jnp.float64)
    csv = np.loadtxt(CONFIGS / "motions" / "bend_and_turn.csv", delimiter=",", skiprows=1)
    state = trunk_motion(schedule, jnp.asarray(csv[:, 0]))
    # Smoothed by 0.05 s: within a degree of the file's samples, whose jitter is 0.2 deg.
    assert np.max(np.abs(np.rad2deg(state.angle) - csv[:, 1:])) < 1.0
    assert state.angle.shape == (csv.shape[0], 3)


def test_a_float32_trunk_is_sensed_in_float32(paper_config):
    """A float32 schedule is filtered (dynamax's filter runs in JAX's default float: in
    float32 under x64 it failed on its own log-likelihood's carry), its estimates come back
    in float32 and track the trunk better than its readings do, as in float64."""
    config = srl_jax.replace(
        paper_config,
        {"wearer": {"motion": {"kind": "bend", "flexion_deg": 40, "start_s": 0.2},
                    "sensing": {"future": "predicted"}}},
    )  # fmt: skip
    schedule = build_trunk(config, dtype=jnp.float32)
    dt = jnp.asarray(0.01, jnp.float32)
    sensed = sense_trunk(schedule, 250, dt)
    assert sensed.estimate.dtype == jnp.float32 and sensed.estimate_lag.dtype == jnp.float32
    truth = trunk_motion(schedule, jnp.maximum(jnp.arange(250) - 1, 0) * dt).angle
    readings = imu_readings(schedule, 250, dt)[:, :3]
    error = np.asarray(sensed.estimate[50:, :, 0] - truth[50:], np.float64)
    noise = np.asarray(readings[50:] - truth[50:], np.float64)
    assert np.sqrt(np.mean(error**2)) < np.sqrt(np.mean(noise**2))


def test_the_filter_tracks_the_trunk_and_the_planner_sees_only_the_past(paper_config):
    """The IMU's readings are the truth latency steps late plus noise; the filter's error
    is below the readings'; a planner's window at t_k depends on nothing after t_k."""
    config = srl_jax.replace(
        paper_config,
        {
            "wearer": {
                "motion": {"kind": "bend", "flexion_deg": 40, "start_s": 0.2, "duration_s": 1.0},
                "sensing": {"future": "predicted", "noise_deg": 0.5, "noise_deg_s": 2.0,
                            "latency_steps": 3},
            }
        },
    )  # fmt: skip
    schedule = build_trunk(config, dtype=jnp.float64)
    dt = jnp.asarray(0.01)
    n = 250
    readings = np.asarray(imu_readings(schedule, n, dt))
    seen = np.maximum(np.arange(n) - 3, 0) * 0.01
    truth = trunk_motion(schedule, jnp.asarray(seen))
    clean = np.concatenate([truth.angle, truth.rate], -1)
    noise = readings - clean
    assert 0.3 < np.rad2deg(noise[:, :3].std()) < 0.7 and 1.2 < np.rad2deg(noise[:, 3:].std()) < 2.8
    sensed = sense_trunk(schedule, n, dt)
    assert float(sensed.estimate_lag) == pytest.approx(0.03)
    error = np.asarray(sensed.estimate[:, :, 0]) - np.asarray(truth.angle)
    assert np.sqrt(np.mean(error[50:] ** 2)) < np.sqrt(np.mean(noise[50:, :3] ** 2))
    # The window at step k from its estimate alone: changing the motion after t_k changes
    # no reading up to k, so no estimate up to k.
    k = 60
    later = srl_jax.replace(config, {"wearer.motion.hold_s": 5.0})  # differs only after 1.2 s
    other = sense_trunk(build_trunk(later, dtype=jnp.float64), n, dt)
    np.testing.assert_array_equal(other.estimate[:k], sensed.estimate[:k])
    window = trunk_at(sensed, 0.6 + jnp.arange(5) * 0.01, seen_at=jnp.asarray(0.6), dt=0.01)
    assert window.angle.shape == (5, 3)
    still = srl_jax.replace(config, {"wearer.sensing.future": "still"})
    held = trunk_at(
        sense_trunk(build_trunk(still, dtype=jnp.float64), n, dt),
        0.6 + jnp.arange(5) * 0.01,
        seen_at=jnp.asarray(0.6),
        dt=0.01,
    )
    np.testing.assert_array_equal(held.angle, jnp.broadcast_to(held.angle[0], (5, 3)))
    np.testing.assert_array_equal(held.rate, np.zeros((5, 3)))


def test_hedged_futures_are_the_expected_trunk_and_a_start_either_way_on_each_axis():
    """``sensing.hedge``'s seven futures: the expected trunk first, then on each axis in
    turn the filter's model carried from a rate of +hedge x rate_std started at the
    estimate, then the same at -hedge x rate_std; rate and acceleration the angle's
    derivatives (the moving frame's Euler and Coriolis terms see a consistent motion)."""
    from srl_jax.physics.trunk import hedged_futures

    config = srl_jax.replace(load_config(CONFIGS / "bending.yaml"), {"wearer.sensing.hedge": 1.5})
    schedule = build_trunk(config, dtype=jnp.float64)
    rng = np.random.default_rng(3)
    lead = jnp.asarray(np.sort(rng.uniform(0.0, 2.0, 40)))
    expected = TrunkState(*(jnp.asarray(rng.normal(0, 0.3, (40, 3))) for _ in range(3)),
                          jnp.broadcast_to(jnp.asarray(PIVOT), (40, 3)))  # fmt: skip
    futures = jax.jit(hedged_futures)(schedule, expected, lead)
    assert futures.angle.shape == (7, 40, 3)
    fields = ("angle", "rate", "acceleration")
    for name in (*fields, "pivot"):
        np.testing.assert_array_equal(getattr(futures, name)[0], getattr(expected, name))
    step, tau = 1.5 * np.radians(30.0), 0.5  # hedge x rate_std_deg_s (default 30), rate_time_s
    decay = np.exp(-np.asarray(lead) / tau)
    offsets = (step * tau * (1 - decay), step * decay, -step / tau * decay)
    moved = {
        name: np.asarray(getattr(futures, name)[1:] - getattr(expected, name)) for name in fields
    }
    for i in range(6):
        axis, sign = i % 3, 1.0 if i < 3 else -1.0
        for name, offset in zip(fields, offsets, strict=True):
            np.testing.assert_allclose(
                moved[name][i, :, axis], sign * offset, rtol=1e-12, atol=1e-15
            )
            np.testing.assert_array_equal(np.delete(moved[name][i], axis, -1), 0.0)
    # The offsets' rate and acceleration are the angle's and the rate's derivatives.
    h = 1e-6
    ahead = hedged_futures(schedule, expected, lead + h)
    behind = hedged_futures(schedule, expected, lead - h)
    for k in range(2):
        name = fields[k]
        derivative = np.asarray(getattr(ahead, name)[1:] - getattr(behind, name)[1:]) / (2 * h)
        np.testing.assert_allclose(derivative, moved[fields[k + 1]], atol=1e-6)
    np.testing.assert_array_equal(futures.pivot, np.broadcast_to(PIVOT, (7, 40, 3)))


def test_a_posture_hedge_moves_from_the_expected_trunk_to_the_posture():
    """``sensing.hedge_postures``: each posture's future leaves the expected trunk at the
    estimate (lead 0) and is at the posture, still, once its move's duration has passed;
    rate and acceleration the angle's derivatives; after the six of ``hedge``."""
    from srl_jax.physics.trunk import hedged_futures

    postures = [{"flexion_deg": 35.0, "duration_s": 1.0}, {"axial_deg": 10.0, "duration_s": 0.4}]
    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {"wearer.sensing.hedge": 1.0, "wearer.sensing.hedge_postures": postures},
    )
    schedule = build_trunk(config, dtype=jnp.float64)
    rng = np.random.default_rng(5)
    lead = jnp.asarray(np.concatenate([[0.0], np.sort(rng.uniform(0.0, 1.5, 39))]))
    w = jnp.asarray([1.3, 0.7, 2.1])

    def expected_at(t):  # a smooth expected motion, its rate and acceleration its derivatives
        x = w * t[:, None]
        pivot = jnp.broadcast_to(jnp.asarray(PIVOT), (t.shape[0], 3))
        return TrunkState(0.2 * jnp.sin(x), 0.2 * w * jnp.cos(x), -0.2 * w**2 * jnp.sin(x), pivot)

    expected = expected_at(lead)
    futures = jax.jit(hedged_futures)(schedule, expected, lead)
    assert futures.angle.shape == (9, 40, 3)
    plain = hedged_futures(
        dataclasses.replace(schedule, postures=jnp.zeros((0, 4))), expected, lead
    )
    np.testing.assert_allclose(futures.angle[:7], plain.angle, atol=1e-15)  # the seven as before
    h = 1e-6
    ahead, behind = (hedged_futures(schedule, expected_at(lead + dh), lead + dh) for dh in (h, -h))
    for p, posture in enumerate(postures):
        f, up, down = (jax.tree.map(lambda x, i=7 + p: np.asarray(x[i]), x)
                       for x in (futures, ahead, behind))  # fmt: skip
        target = np.radians([posture.get(k, 0.0) for k in ("flexion_deg", "lateral_deg",
                                                             "axial_deg")])  # fmt: skip
        np.testing.assert_allclose(f.angle[0], expected.angle[0], atol=1e-15)
        done = np.asarray(lead) >= posture["duration_s"]
        assert done.any() and (~done).any()
        np.testing.assert_allclose(f.angle[done], np.broadcast_to(target, f.angle[done].shape),
                                   atol=1e-15)  # fmt: skip
        np.testing.assert_allclose(f.rate[done], 0.0, atol=1e-15)
        inner = (np.asarray(lead) > h) & (np.abs(np.asarray(lead) - posture["duration_s"]) > h)
        for name, derivative in (("angle", "rate"), ("rate", "acceleration")):
            fd = (getattr(up, name) - getattr(down, name)) / (2 * h)
            np.testing.assert_allclose(fd[inner], getattr(f, derivative)[inner], atol=1e-6)


@pytest.mark.slow
def test_a_hedged_window_scores_a_plan_by_its_mean_cost_over_the_futures():
    """configs/bending.yaml's window at 0.5 s with ``sensing.hedge`` 1 and two
    ``hedge_postures``: a plan's cost is the mean of its costs on the nine futures (the
    expected trunk, that trunk starting to move either way on each axis, and moving to each
    posture), each computed here on that future's own Task, row-major (another code path
    than the window's), the expected one's over every period start and each hedge's over
    every ``hedge_stride``-th (5); the smooth cost and its gradient likewise. Its filtered
    plan and feasibility are the expected window's (the limbs' own). Without the hedge, the
    expected window alone."""
    from srl_jax.physics.trunk import hedged_futures
    from srl_jax.task.task import make_task
    from srl_jax.task.window import SMOOTHING_NM, hedged_window, window_task

    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {"planner.plan.horizon_s": 0.1, "wearer.sensing.hedge": 1.0,
         "wearer.sensing.hedge_postures": [{"flexion_deg": 35.0, "duration_s": 1.0},
                                           {"lateral_deg": -10.0, "duration_s": 0.8}]},
    )  # fmt: skip
    static, params, system = srl_jax.build(config, dtype=jnp.float64)
    params = params._replace(trunk=sense_trunk(params.trunk, static.n_steps, params.dt))
    assert params.trunk.hedges == 8
    scenario = srl_jax.app.experiments.scenario_of(config, "2-1", dtype=jnp.float64)
    comp = jnp.asarray(static.compensating)
    t_k, periods, dt = 0.5, static.horizon, params.dt
    rng = np.random.default_rng(4)
    plans = jnp.asarray(rng.normal(0.0, 0.3, (6, periods, len(static.compensating))))
    stride = params.trunk.hedge_stride
    assert 1 < stride < periods

    def states(r, dev0, v0):  # the deviation and relative rate (P, c) of accelerations r
        v = v0 + dt * (jnp.cumsum(r, 0) - r)
        step = v * dt + 0.5 * r * dt**2
        return dev0 + jnp.cumsum(step, 0) - step, v

    @jax.jit
    def windows(plans):
        times = t_k + jnp.arange(periods + 1) * dt
        nominal = paper_nominal(static, params, scenario, times, seen_at=jnp.asarray(t_k))
        theta = nominal.theta[0, comp] + jnp.asarray([0.05, -0.02, 0.1])
        omega = nominal.omega[0, comp] + jnp.asarray([0.1, 0.0, -0.2])
        nom = [x[:periods, comp] for x in nominal[:3]]

        def make(nom):
            return make_task(static, system, params, nom)

        def window(task, futures=1, stride=1):
            return window_task(task, theta, omega, 250 - 50, futures=futures, stride=stride)

        def reference(task, r, smooth, every):  # () the plan's cost on one future's Task
            dev, v = states(r, theta - nom[0][0], omega - nom[1][0])
            rows = jnp.arange(0, periods, every)
            squares = task.squares(rows, *(x[rows] for x in (nom[0] + dev, nom[1] + v, nom[2] + r)))
            return sum(jnp.sqrt(x + (SMOOTHING_NM**2 if smooth else 0.0)) for x in squares).mean()

        hedged = hedged_window(make, window, nominal, params)
        lead = jnp.arange(periods + 1) * dt + params.trunk.estimate_lag
        futures = hedged_futures(params.trunk, nominal.load.trunk, lead)
        tasks = [
            make(nominal._replace(load=dataclasses.replace(nominal.load, trunk=moving)))
            for moving in (jax.tree.map(lambda x, i=i: x[i], futures) for i in range(9))
        ]
        evaluated = jax.vmap(hedged.evaluate)(plans)
        smooth = jax.vmap(hedged.smooth_cost)(plans)
        expected = window(tasks[0])
        own = jax.vmap(expected.evaluate)(plans)

        def each(r, smooth):  # (9,) the plan's costs on the futures, here
            every = [1] + [stride] * 8
            return jnp.stack(
                [reference(t, r, smooth, e) for t, e in zip(tasks, every, strict=True)]
            )

        exact = jax.vmap(lambda r: each(r, False))(evaluated.r)
        smoothed = jax.vmap(lambda r: each(r, True))(plans)
        plain = hedged_window(make, window, nominal, params._replace(trunk=dataclasses.replace(
            params.trunk, hedge=0.0, postures=jnp.zeros((0, 4)))))  # fmt: skip
        unhedged = (jax.vmap(plain.evaluate)(plans), jax.vmap(plain.smooth_cost)(plans))
        gradients = (  # the window's, and the reference's
            jax.vmap(jax.grad(hedged.smooth_cost))(plans),
            jax.vmap(jax.grad(lambda r: each(r, True).mean()))(plans),
        )
        return (
            evaluated,
            smooth,
            own,
            exact,
            smoothed,
            unhedged,
            jax.vmap(expected.smooth_cost)(plans),
            gradients,
        )

    evaluated, smooth, own, exact, smoothed, (plain, plain_smooth), own_smooth, grads = windows(
        plans
    )
    exact, smoothed = np.asarray(exact), np.asarray(smoothed)
    assert np.all(np.isfinite(exact)) and bool(np.all(evaluated.ok))
    assert np.min(np.ptp(exact, axis=1)) > 0.1  # the futures differ by more than 0.1 N m
    np.testing.assert_allclose(evaluated.cost, exact.mean(1), rtol=1e-12)
    np.testing.assert_allclose(smooth, smoothed.mean(1), rtol=1e-12)
    scale = np.max(np.abs(grads[1]))
    assert scale > 0.0
    np.testing.assert_allclose(grads[0], grads[1], rtol=1e-9, atol=1e-12 * scale)
    np.testing.assert_array_equal(evaluated.r, own.r)
    np.testing.assert_array_equal(evaluated.ok, own.ok)
    np.testing.assert_allclose(own.cost, exact[:, 0], rtol=1e-12)  # the reference's own check
    np.testing.assert_array_equal(plain.cost, own.cost)
    np.testing.assert_array_equal(plain_smooth, own_smooth)


def _bend_195(hedge: float):
    """benchmarks/trunk.py's bend 195 (seed 0) on configs/bending.yaml, the trunk predicted
    (the IMU's noise seeded 195, as the benchmark seeds it), with ``sensing.hedge``."""
    motion = {"kind": "bend", "flexion_deg": 59.03577889274897, "lateral_deg": 8.27430623341208,
              "axial_deg": 8.932617077779568, "start_s": 0.9764469526488561,
              "duration_s": 0.6846513196472632, "hold_s": 0.8989235452350448}  # fmt: skip
    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {"wearer.motion": motion, "wearer.sensing.seed": 195, "wearer.sensing.hedge": hedge},
    )
    theta0 = np.radians([-12.79574221153134, -75.77708933930367, -50.267787253160606])
    omega0 = np.radians([-1.2083998756616268, -14.56223455107175, -9.314984901093052])
    return config, theta0, omega0


@pytest.mark.slow
def test_the_receding_planner_plans_on_the_hedged_futures():
    """A short receding episode of bend 195 with ``sensing.hedge`` 2 takes other plans than
    without (the step scores on the hedged window, not the expected trunk's alone), and
    keeps the band; its twin is the same."""
    results = {}
    for hedge in (0.0, 2.0):
        config, theta0, omega0 = _bend_195(hedge)
        config = srl_jax.replace(
            config,
            {"planner.n_steps": 120, "planner.plan.horizon_s": 0.3, "planner.refine.steps": 1,
             "disturbance.duration_s": 1.2, "wearer.motion.start_s": 0.3},
        )  # fmt: skip
        results[hedge] = srl_jax.simulate(
            config, theta0=theta0, omega0=omega0, compensate=True, dtype=jnp.float64
        )
    plain, hedged = results[0.0], results[2.0]
    np.testing.assert_array_equal(hedged.moment_norm_off, plain.moment_norm_off)
    assert float(np.max(np.abs(hedged.theta - plain.theta))) > 1e-3  # rad
    comp = list(_bend_195(0.0)[0].compensating_limbs)
    deviation = np.abs(np.asarray(hedged.theta - hedged.theta_nominal))[:, comp]
    assert float(deviation.max()) <= np.radians(20.0) + 1e-6


@pytest.mark.slow
def test_hedging_the_trunks_future_keeps_bend_195_below_no_compensation():
    """The benchmark's worst bend for the predicted trunk (docs/trunk.md): without the hedge
    the sensing planner's mean |M| ends above no compensation's (it readies the limbs for
    a trunk that stays still); with ``sensing.hedge`` 2 it ends below, as do the max."""
    means = {}
    for hedge in (0.0, 2.0):
        config, theta0, omega0 = _bend_195(hedge)
        static, params, system = srl_jax.build(config, dtype=jnp.float64)
        params = params._replace(trunk=build_trunk(config, dtype=jnp.float64))
        scenario = srl_jax.app.experiments.scenario_of(
            config, theta0=theta0, omega0=omega0, dtype=jnp.float64
        )
        result = srl_jax.episode(static, system, params, scenario, jax.random.key(195))
        on, off = np.asarray(result.moment_norm), np.asarray(result.moment_norm_off)
        means[hedge] = (on.mean(), off.mean(), on.max(), off.max())
    assert means[0.0][0] > means[0.0][1]  # 34.3 against 27.9 N m (trunk.log)
    assert means[2.0][0] < means[2.0][1] and means[2.0][2] < means[2.0][3]
    assert means[2.0][1] == means[0.0][1]  # the same twin


def test_a_disturbance_seen_only_as_it_happens(paper_config):
    """``disturbance_future: predicted``: the planner's window holds the limb's current
    rate; the episode moves the limb on its true motion and reports its true moment."""
    config = srl_jax.replace(
        paper_config,
        {"wearer": {"sensing": {"disturbance_future": "predicted"}}, "planner.n_steps": 100},
    )
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    assert static.disturbance_future == "predicted"
    from srl_jax.core.types import Scenario

    scenario = Scenario.on_nominal(jnp.zeros(3), jnp.zeros(3))
    t = 0.5 + jnp.arange(4) * 0.01
    window = paper_nominal(static, params, scenario, t, seen_at=jnp.asarray(0.5))
    truth = paper_nominal(static, params, scenario, t)
    d = static.disturbing
    np.testing.assert_allclose(window.theta[0, d], truth.theta[0, d], atol=1e-15)
    np.testing.assert_allclose(window.omega[:, d], truth.omega[0, d], atol=1e-15)
    assert float(window.alpha[1, d]) == 0.0 and float(window.alpha[0, d]) > 0.0
    assert float(window.theta[3, d]) < float(truth.theta[3, d])  # it was speeding up
    result = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    base = srl_jax.simulate(srl_jax.replace(paper_config, {"planner.n_steps": 100}), "2-1",
                            dtype=jnp.float64)  # fmt: skip
    np.testing.assert_array_equal(result.theta[:, d], base.theta[:, d])
    np.testing.assert_array_equal(result.moment_norm_off, base.moment_norm_off)
    assert float(result.moment_norm.mean()) < float(result.moment_norm_off.mean())


@pytest.mark.parametrize(
    ("lines", "message"),
    [
        (["0,0,0,0", "0.5,1,0,0", "0.4,2,0,0"], "line 4: time 0.4 s is not allowed"),
        (["0,0,0,0", "1,nan,0,0", "3,0,0,0"], "line 3: ['1', 'nan', '0', '0'] is not allowed"),
        (["0,0,0,0", "1,0,50,0", "3,0,0,0"], "line 3: lateral 50 deg is not allowed"),
        (["0,0,0,0", "1,0,0,0"], "it covers 0 to 1 s; allowed: a recording from 0 s"),
        (["0,0,0"], "line 2: ['0', '0', '0'] is not allowed"),
    ],
)
def test_a_bad_motion_file_is_refused_in_one_line(tmp_path, paper_config, lines, message):
    path = tmp_path / "motion.csv"
    path.write_text("t_s,flexion_deg,lateral_deg,axial_deg\n" + "\n".join(lines) + "\n")
    config_path = tmp_path / "config.yaml"
    text = (CONFIGS / "paper.yaml").read_text()
    config_path.write_text(text + "\nwearer:\n  motion: {kind: recorded, file: motion.csv}\n")
    with pytest.raises(ConfigError) as error:
        load_config(config_path)
    text = str(error.value)
    assert "\n" not in text and "wearer.motion.file" in text and message in text, text


def test_wearer_inputs_are_checked(paper_config):
    bad = [
        ({"wearer": {"sensing": {"future": "predicted"}}}, "not allowed without wearer.motion"),
        ({"wearer": {"motion": {"kind": "bend", "flexion_deg": 120}}}, "flexion_deg"),
        ({"wearer": {"motion": {"kind": "bend", "start_s": 3.0}}}, "outside the episode"),
        ({"wearer": {"motion": {"kind": "sway", "file": "x.csv"}}}, "only for it"),
    ]
    for update, message in bad:
        with pytest.raises(ConfigError) as error:
            srl_jax.replace(paper_config, update)
        assert message in str(error.value) and "\n" not in str(error.value), str(error.value)


def _hand_made_trunk(xml: str, pivot) -> str:
    """two_joint.xml with its harness on the trunk's three hinges, written by hand."""
    c = " ".join(f"{x:.17g}" for x in pivot)
    m = " ".join(f"{-x:.17g}" for x in pivot)
    start = xml.index('    <body name="harness"')
    end = xml.index("  </worldbody>")
    return (
        xml[:start] + f'<body name="trunk" pos="{c}"><joint name="tf" axis="0 1 0"/>'
        '<joint name="tl" axis="1 0 0"/><joint name="ta" axis="0 0 1"/>'
        f'<inertial pos="0 0 0" mass="1e-13" diaginertia="1e-13 1e-13 1e-13"/>'
        f'<frame pos="{m}">' + xml[start:end] + "</frame></body>" + xml[end:]
    )


# Both halves (the model in memory and read from disk) are in the slow tier.
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["mjcf", "file"])
def test_a_users_mjcf_model_on_a_moving_trunk_matches_mujoco(tmp_path, kind):
    """configs/two_joint.yaml's model (as it is, ``mjcf``, or through ``file`` with the T10
    sites srl_jax adds) with a bend: the trunk's hinges come first, the joints and their
    roles are the model's, and the wrench at T10 and the joint forces at random states and
    trunk motions equal mj_inverse on the same file with the harness put on three hinges by
    hand (1e-9, float64)."""
    model_config = load_config(CONFIGS / "two_joint.yaml")
    update = {"wearer": {"motion": {"kind": "bend", "flexion_deg": 30, "lateral_deg": -10}}}
    if kind == "file":
        update["model"] = {"file": str(CONFIGS / "two_joint.xml"), "mount_body": "harness",
                           "t10_m": [0.0, 0.0, 0.0]}  # fmt: skip
    config = srl_jax.replace(model_config, update)
    msys = srl_jax.build_system(config, dtype=jnp.float64)
    still = srl_jax.build_system(srl_jax.replace(config, {"wearer": {}}), dtype=jnp.float64)
    assert msys.trunk_dofs == 3 and still.trunk_dofs == 0
    assert msys.joint_names == still.joint_names and msys.n_limbs == still.n_limbs == 8
    assert msys.torque_limit == still.torque_limit and msys.joint_range == still.joint_range
    pivot = np.asarray(srl_jax.setup.build.trunk_pivot(config))
    np.testing.assert_allclose(pivot, PIVOT, atol=1e-12)
    reference = mujoco.MjModel.from_xml_string(
        _hand_made_trunk((CONFIGS / "two_joint.xml").read_text(), pivot)
    )
    rng = np.random.default_rng(17)
    count = 12
    tq, tv, ta = (rng.uniform(-x, x, (count, 3)) for x in (0.8, 2.0, 8.0))
    q, v, a = (rng.uniform(-x, x, (count, 8)) for x in (np.pi, 3.0, 10.0))
    trunk = TrunkState(*(jnp.asarray(x) for x in (tq, tv, ta)), jnp.broadcast_to(PIVOT, (count, 3)))
    outputs, state = jax.jit(mjx_outputs), [jnp.asarray(x) for x in (q, v, a)]
    out = np.asarray(outputs(msys, *state, with_trunk(None, trunk)))
    for k in range(count):
        full = [np.concatenate([x[k], y[k]]) for x, y in ((tq, q), (tv, v), (ta, a))]
        expect, data = _mujoco_wrench(reference, *full)
        scale = np.max(np.abs(expect))
        np.testing.assert_allclose(out[k, :6], expect, atol=1e-9 * scale, err_msg=str(k))
        np.testing.assert_allclose(out[k, 6:], data.qfrc_inverse[3:], atol=1e-9, err_msg=str(k))
    # A trunk held at an angle is the still model with gravity turned into H (exactly).
    angle = jnp.asarray([0.5, -0.2, 0.3])
    zero = jnp.zeros((count, 3))
    held = TrunkState(zero + angle, zero, zero, trunk.pivot)
    gravity = rotation(angle).T @ jnp.asarray(still.model.opt.gravity)
    turned = dataclasses.replace(
        still, model=still.model.replace(opt=still.model.opt.replace(gravity=gravity))
    )
    np.testing.assert_allclose(
        outputs(msys, *state, with_trunk(None, held)), outputs(turned, *state), atol=1e-10
    )
    if kind == "mjcf":  # srl-jax render draws the model bent (the trunk's angles first)
        from srl_jax.io.render import render_posture

        upright, bent = render_posture(
            config, [np.zeros(8)] * 2, width=96, height=72, trunk=[[0.0] * 3, [0.6, 0.0, 0.0]]
        )
        assert np.abs(upright.astype(int) - bent.astype(int)).mean() > 0.5


@pytest.mark.slow
def test_mjx_backend_episode_on_a_moving_trunk_matches_the_closed_form(paper_config):
    """The held planner on both backends during a bend: the same episode to round-off (a
    long check: the moving frame's physics on both backends is the first test's)."""
    update = {
        "planner.n_steps": 20,
        "planner.n_candidates": 16,
        "wearer": {"motion": {"kind": "bend", "flexion_deg": 30, "lateral_deg": 10,
                              "duration_s": 0.3}},
    }  # fmt: skip
    config = srl_jax.replace(paper_config, update)
    closed = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    mjx = srl_jax.simulate(srl_jax.replace(config, {"backend": "mjx"}), "2-1", dtype=jnp.float64)
    np.testing.assert_allclose(mjx.moment, closed.moment, atol=1e-8)
    np.testing.assert_allclose(mjx.theta, closed.theta, atol=1e-8)


@pytest.mark.slow
def test_mjx_hedged_receding_episode_on_a_sensed_trunk_matches_the_closed_form():
    """configs/bending.yaml's receding planner on a predicted trunk with a posture hedge,
    the hedge scored at every period start (``hedge_stride`` 1, as the MJX path scores it)
    and ``sensed_guard`` on: the MJX model (exact scoring, each future's window mapped
    over) and the closed form (the futures' blocks of rows) give the same episode."""
    case = {"theta0_deg": [40, -70, -20], "omega0_deg_s": [10, -10, 20], "compensate": True}
    motion = {"kind": "bend", "flexion_deg": 30, "lateral_deg": 10, "start_s": 0.02,
              "duration_s": 0.2}  # fmt: skip
    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {"cases": {"2-1": case}, "planner.n_steps": 30, "planner.plan.horizon_s": 0.2,
         "planner.refine.steps": 1, "disturbance.duration_s": 0.4,
         "planner.plan.sensed_guard": True, "wearer.motion": motion,
         "wearer.sensing.hedge_postures": [{"flexion_deg": 35.0, "duration_s": 0.3}],
         "wearer.sensing.hedge_stride": 1},
    )  # fmt: skip
    closed = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    mjx = srl_jax.simulate(
        srl_jax.replace(config, {"backend": "mjx", "planner.mjx_scoring": "exact"}),
        "2-1",
        dtype=jnp.float64,
    )
    np.testing.assert_allclose(mjx.moment, closed.moment, atol=1e-8)
    np.testing.assert_allclose(mjx.theta, closed.theta, atol=1e-8)
    assert float(np.max(np.abs(np.asarray(closed.theta - closed.theta_nominal)))) > 1e-3


@pytest.mark.slow
def test_paper_study_runs_each_cases_own_wearer():
    """configs/bending.yaml's cases with their own motion run as their own batch: each
    equals simulate() of that case."""
    config = load_config(CONFIGS / "bending.yaml")
    small = srl_jax.replace(
        config,
        {
            "planner.kind": "held",
            "planner.plan.peak_guard": False,
            "planner.n_steps": 30,
            "mass_sweep_percent_bm": [10],
            "planner.n_candidates": 16,
            "cases": {k: v for k, v in config.model_dump()["cases"].items()
                      if k in ("1-1", "2-1", "lateral", "recorded")},
        },
    )  # fmt: skip
    study = srl_jax.paper_study(small, dtype=jnp.float64, progress=False)
    for case in ("lateral", "recorded"):
        alone = srl_jax.simulate(small, case, dtype=jnp.float64)
        np.testing.assert_allclose(
            study["results"][10][case].moment_norm, alone.moment_norm, atol=1e-9, err_msg=case
        )
    assert not np.allclose(study["results"][10]["lateral"].trunk, study["results"][10]["2-1"].trunk)
    assert Path(CONFIGS / "motions" / "bend_and_turn.csv").exists()


# The bend's sweeps below: 4 random episodes of case 2-1, in one chunk of two batches.
_BEND_SWEEP = dict(mode="random", episodes=4, seed=3, chunk_size=4, batch=2, base_case="2-1")


@pytest.mark.slow
def test_sweep_axes_of_the_bend_and_the_imu():
    """A sweep over the bend's flexion and start, the IMU's latency and the wearers of a
    population (each turning about his own L5/S1): each row is simulate() at its values and
    body (slow tier; the refusals are the test below)."""
    from srl_jax.setup.anthropometry import body_of_subject

    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {"planner.n_steps": 60, "planner.plan.horizon_s": 0.6},
    )
    spec = dict(
        _BEND_SWEEP,
        axes={
            "bend_flexion_deg": {"low": 10.0, "high": 50.0},
            "bend_start_s": {"low": 0.0, "high": 0.3},
            "imu_latency_steps": {"values": [0.0, 3.0]},
            "subject": {"population": "ansur2_male"},
        },
    )
    ds = srl_jax.sweep(config, spec, dtype=jnp.float64)
    for i in (0, 3):
        row = ds.isel(episode=i)
        cfg = srl_jax.replace(
            config,
            {
                "wearer.motion.flexion_deg": float(row.bend_flexion_deg),
                "wearer.motion.start_s": float(row.bend_start_s),
                "wearer.sensing.latency_steps": int(row.imu_latency_steps),
                "human.overrides": body_of_subject(int(row.subject))._asdict(),
            },
        )
        key = srl_jax.app.sweep_inputs.episode_keys(3, 0, i)
        on = srl_jax.simulate(cfg, "2-1", key=key, dtype=jnp.float64)
        np.testing.assert_allclose(float(row.mean_moment_nm), np.mean(on.moment_norm), rtol=1e-9)
        np.testing.assert_allclose(float(row.max_moment_nm), np.max(on.moment_norm), rtol=1e-9)
    assert int(ds.isel(episode=0).subject) != int(ds.isel(episode=3).subject)


def test_a_sweep_axis_the_config_cannot_take_is_refused():
    """The bend's and the IMU's sweep axes, refused in one line where the config has no
    bend, the value is out of range, or the future is known (nothing is compiled)."""
    config, spec = load_config(CONFIGS / "bending.yaml"), _BEND_SWEEP
    paper = load_config(CONFIGS / "paper.yaml")
    with pytest.raises(ConfigError, match="axes.bend_flexion_deg: not allowed: .* 'bend'"):
        srl_jax.sweep(paper, {**spec, "axes": {"bend_flexion_deg": {"low": 1.0, "high": 2.0}}})
    with pytest.raises(ConfigError, match="axes.bend_flexion_deg: value 120 is not allowed"):
        srl_jax.sweep(config, {**spec, "axes": {"bend_flexion_deg": {"values": [10.0, 120.0]}}})
    known = srl_jax.replace(config, {"wearer.sensing.future": "known"})
    with pytest.raises(ConfigError, match="axes.imu_noise_deg: not allowed: .* knows"):
        srl_jax.sweep(known, {**spec, "axes": {"imu_noise_deg": {"values": [0.5, 1.0]}}})


def test_balance_series_match_mujoco(paper_config):
    """The whole body's centre of mass and its velocity, and the moment at L5/S1 of what is
    above it, against MuJoCo: the wearer's segments as bodies (the upper body's on the
    trunk, the lower body's on the world), subtree_com / subtree_linvel of the world, and a
    torque sensor at the trunk's pivot (it reads minus the moment, as at T10)."""
    from srl_jax.physics.balance import balance_series
    from srl_jax.setup.balance import body_model
    from srl_jax.setup.build import body_of, t10_height, trunk_pivot

    config = srl_jax.replace(paper_config, {"wearer": {"balance": {}}})
    system = srl_jax.build_system(config, dtype=jnp.float64)
    body = body_of(config)
    pivot = np.asarray(trunk_pivot(config))
    model_body = body_model(body, t10_height(config, body), pivot, dtype=jnp.float64)
    assert float(jnp.sum(model_body.upper_mass) + jnp.sum(model_body.lower_mass)) == (
        pytest.approx(body.body_mass, rel=1e-3)
    )
    spec = mujoco.MjSpec.from_string(
        srl_jax.to_mjcf(system, load_sites=((1, 0.811),), trunk_pivot=pivot)
    )
    trunk_body = spec.body("trunk")
    for j, (r, m) in enumerate(
        zip(np.asarray(model_body.upper_point), np.asarray(model_body.upper_mass), strict=True)
    ):
        b = trunk_body.add_body(name=f"upper{j}")
        b.pos, b.ipos = list(r - pivot), [0.0, 0.0, 0.0]
        b.mass, b.inertia, b.explicitinertial = float(m), [1e-12] * 3, True
    for j, (r, m) in enumerate(
        zip(np.asarray(model_body.lower_point), np.asarray(model_body.lower_mass), strict=True)
    ):
        b = spec.worldbody.add_body(name=f"lower{j}")
        b.pos, b.ipos = list(r), [0.0, 0.0, 0.0]
        b.mass, b.inertia, b.explicitinertial = float(m), [1e-12] * 3, True
    payload = spec.site("load0").parent.add_body(name="payload")
    payload.pos, payload.ipos = list(spec.site("load0").pos), [0.0, 0.0, 0.0]
    payload.mass, payload.inertia, payload.explicitinertial = 2.0, [1e-15] * 3, True
    trunk_body.add_site(name="l5s1", pos=[0.0, 0.0, 0.0])
    spec.add_sensor(name="l5s1_torque", type=mujoco.mjtSensor.mjSENS_TORQUE, objname="l5s1",
                    objtype=mujoco.mjtObj.mjOBJ_SITE)  # fmt: skip
    model = spec.compile()
    rng = np.random.default_rng(9)
    count = 12
    tq, tv, ta = (rng.uniform(-x, x, (count, 3)) for x in (0.6, 1.5, 5.0))
    q, v, a = (rng.uniform(-x, x, (count, 4)) for x in (np.pi, 2.0, 6.0))
    trunk = TrunkState(*(jnp.asarray(x) for x in (tq, tv, ta)), jnp.broadcast_to(pivot, (count, 3)))
    load = PointLoads(mass=jnp.full((count, 1), 2.0), force=jnp.zeros((count, 1, 3)),
                      distance=jnp.full((count, 1), 0.811), trunk=trunk, limb=(1,), site=(-1,),
                      body=(-1,), frame=("world",))  # fmt: skip
    got = balance_series(system, model_body, *(jnp.asarray(x) for x in (q, v, a)), load)
    worst = dict(com=0.0, vel=0.0, lumbar=0.0)
    for k in range(count):
        data = mujoco.MjData(model)
        data.qpos[:] = np.concatenate([tq[k], q[k]])
        data.qvel[:] = np.concatenate([tv[k], v[k]])
        data.qacc[:] = np.concatenate([ta[k], a[k]])
        mujoco.mj_inverse(model, data)
        mujoco.mj_subtreeVel(model, data)
        adr = model.sensor("l5s1_torque").adr[0]
        worst["com"] = max(worst["com"], np.max(np.abs(got.com[k] - data.subtree_com[0])))
        worst["vel"] = max(
            worst["vel"], np.max(np.abs(got.com_velocity[k] - data.subtree_linvel[0]))
        )
        lumbar = -data.sensordata[adr : adr + 3]
        worst["lumbar"] = max(
            worst["lumbar"], np.max(np.abs(got.lumbar_total[k] - lumbar)) / np.max(np.abs(lumbar))
        )
    assert worst["com"] < 1e-9 and worst["vel"] < 1e-9 and worst["lumbar"] < 1e-9, worst
    # The margin: the extrapolated centre of mass against the foot rectangle, by hand.
    offset = np.asarray(got.com[:, :2] - model_body.support_center)
    w0 = np.sqrt(9.81 / (np.asarray(got.com[:, 2]) - float(model_body.floor)))
    x = offset + np.asarray(got.com_velocity[:, :2]) / w0[:, None]
    inside = np.asarray(model_body.support_half) - np.abs(x)
    expect = np.where(
        inside.min(1) > 0, inside.min(1), -np.linalg.norm(np.maximum(-inside, 0), axis=1)
    )
    np.testing.assert_allclose(got.margin, expect, atol=1e-12)
    np.testing.assert_allclose(got.com_support, np.linalg.norm(offset, axis=1), atol=1e-12)


def test_the_episode_reports_the_wearers_balance(capsys, monkeypatch):
    """The balance series in the Result, its dataset (with units), the report's figures
    and the CLI's line; a still wearer with ``wearer.balance`` reports them too."""
    from srl_jax import cli
    from srl_jax.app import experiments
    from srl_jax.io.report import balance_metrics

    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {"planner.n_steps": 120, "planner.plan.horizon_s": 0.5, "wearer.sensing.future": "known"},
    )
    result = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    off = srl_jax.simulate(config, "2-1", compensate=False, dtype=jnp.float64)
    ds = result.to_xarray(config)
    for name, units in (("com_support", "m"), ("margin", "m"), ("lumbar_total", "N m")):
        assert ds[name].attrs["units"] == units
        np.testing.assert_array_equal(ds[name].values, np.asarray(getattr(result, name)))
    np.testing.assert_allclose(ds["trunk"].values, np.degrees(np.asarray(result.trunk)))
    figures = balance_metrics(result, 0.05)
    margin = np.asarray(result.margin)
    assert figures["time_below_margin_s"] == pytest.approx(np.sum(margin < 0.05) * 0.01)
    assert figures["max_lumbar_total_nm"] == pytest.approx(float(np.max(result.lumbar_total)))
    # Bending forward moves the centre of mass and narrows the margin.
    assert float(np.max(off.com_support)) > 1.2 * float(off.com_support[0])
    assert float(np.min(off.margin)) < float(off.margin[0]) - 0.01
    still = srl_jax.replace(config, {"wearer": {"balance": {"margin_threshold_m": 0.2}}})
    upright = srl_jax.simulate(still, "2-1", compensate=False, dtype=jnp.float64)
    assert upright.trunk is None and upright.margin is not None
    # `srl-jax simulate` on bending.yaml's lateral case prints the trunk's and the balance's
    # lines. Its episode is this test's (the whole recommended config compiled again took a
    # third of the test's time; test_the_recommended_bending_config_runs_and_is_never_worse
    # runs that config): what is checked is the CLI's path from its arguments to the lines.
    calls = []

    def episode_of(config_, case, **kwargs):
        calls.append((config_.name, case, kwargs["dtype"]))
        return result

    monkeypatch.setattr(experiments, "simulate", episode_of)
    assert (
        cli.main(["simulate", "--config", str(CONFIGS / "bending.yaml"), "--case", "lateral"]) == 0
    )
    assert calls == [("bending", "lateral", np.dtype("float64"))]  # the command's default
    out = capsys.readouterr().out
    assert "trunk: bend to flexion 0, lateral 25" in out and "balance: centre of mass" in out
    assert f"max {float(np.max(result.lumbar_total)):.1f}" in out


def _held_bending(update: dict):
    """configs/bending.yaml's held planner on 30 steps of a 0.2 s bend known in advance."""
    base = {
        "planner.kind": "held",
        "planner.n_candidates": 16,
        "planner.n_steps": 30,
        "planner.plan.peak_guard": False,
        "wearer.sensing.future": "known",
        "wearer.motion.start_s": 0.0,
        "wearer.motion.duration_s": 0.2,
    }
    return srl_jax.replace(load_config(CONFIGS / "bending.yaml"), {**base, **update})


def _task_window(static, system, params):
    """The Task along 6 rows of case 2-1's nominal from 0.1 s; 4 rows of it; the
    compensating limbs."""
    from srl_jax.core.types import Scenario
    from srl_jax.task.task import make_task

    scenario = Scenario.on_nominal(jnp.radians(jnp.array([40.0, -70, -20])), jnp.zeros(3))
    nominal = paper_nominal(static, params, scenario, 0.1 + jnp.arange(6) * 0.01)
    task = make_task(static, system, params, nominal)
    return nominal, task, jnp.asarray([0, 2, 5, 5]), jnp.asarray(static.compensating)


def _window_states(static, system, params, th, om, al):
    """The :func:`_task_window` Task, its 4 rows, and every limb's (theta, omega, alpha) and
    the loads at them, the compensating limbs at (th, om, al) (call it inside a jitted
    function: op by op, the window's Task compiles some 160 small kernels)."""
    nominal, task, rows, comp = _task_window(static, system, params)
    full = [x[rows].at[:, comp].set(y) for x, y in zip(nominal[:3], (th, om, al), strict=True)]
    load = jax.tree.map(lambda x: x[rows], nominal.load)
    return task, rows, full, load


@pytest.mark.parametrize("objective", [False, True])
def test_the_tasks_stage_cost_has_the_moving_trunk_in_both_layouts(objective):
    """Task.squares on a bending trunk, row-major (the held step) and limb-major (the
    receding window, its per-row lanes of the frame's basis), with a payload on a
    compensating limb: each term's square equals the physics' wrench at the true trunk.
    The bend turns about all three axes, so that the trunk's angular velocity has parts
    in the limbs' swing plane (without them the Coriolis features w c^2, w c s, w s^2
    vanish for the paper's limbs, whose axes are the flexion axis), and the limbs' zero
    directions are tilted off the vertical (hanging straight down, the still basis's
    coefficient of cos theta in |M| is zero, and the lanes' copy of it goes untested)."""
    from srl_jax.physics.backend import system_wrench
    from srl_jax.task.objective import term_vectors

    update = {
        "payloads": [{"limb": "3", "mass_kg": 2.0, "at": 0.5, "pick_s": 0.0}],
        "wearer.motion.lateral_deg": 15.0,
        "wearer.motion.axial_deg": -20.0,
    }
    if objective:
        update["objective"] = {
            "terms": [{"kind": "t10_moment", "weight": 1.0},
                      {"kind": "l5s1_moment", "weight": 0.3, "axis_weights": [1.0, 0.5, 2.0]},
                      {"kind": "cop_shift", "weight": 0.2}]
        }  # fmt: skip
    static, params, system = srl_jax.build(_held_bending(update), dtype=jnp.float64)
    tilted = jnp.asarray([0.6, 0.0, -0.8])  # still perpendicular to the axes (+y)
    system = system._replace(zero_direction=jnp.broadcast_to(tilted, system.axis.shape))
    rng = np.random.default_rng(5)
    rows = jnp.asarray(rng.integers(0, 6, 30))
    th, om, al = (jnp.asarray(rng.normal(0, 1.0, (30, 3))) for _ in range(3))

    @jax.jit  # one program for both layouts and the physics (op by op: 290 small kernels)
    def layouts(rows, th, om, al):
        nominal, task, _, comp = _task_window(static, system, params)
        row_major = task.squares(rows, th, om, al)
        limb_major = task.squares(rows, th.T, om.T, al.T, limb_axis=0)
        full = [x[rows].at[:, comp].set(y) for x, y in zip(nominal[:3], (th, om, al), strict=True)]
        load = jax.tree.map(lambda x: x[rows], nominal.load)
        wrench = system_wrench(system, *full, load)
        if static.objective:
            vectors = term_vectors(static.objective, params.objective, system, wrench)
            expect = tuple(jnp.sum(vectors**2, -1).T)
        else:
            expect = (jnp.sum(wrench[:, :3] ** 2, -1),)
        return row_major, limb_major, expect, load.trunk.rate

    row_major, limb_major, expect, rate = layouts(rows, th, om, al)
    assert float(jnp.min(jnp.max(jnp.abs(rate), 0))) > 0.05  # every axis
    assert len(row_major) == len(limb_major) == len(expect)
    for a, b, c in zip(row_major, limb_major, expect, strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(c), rtol=1e-11)
        np.testing.assert_allclose(np.asarray(b), np.asarray(c), rtol=1e-11)


@pytest.mark.parametrize("backend", ["analytic", pytest.param("mjx", marks=pytest.mark.slow)])
def test_the_lumbar_total_term_is_the_balance_series_on_every_path(backend):
    """``lumbar_total``: the report's term equals |the L5/S1 series| (checked against
    MuJoCo above); the planners' fast model (closed form) and MJX's inverse dynamics give
    the same values at the same states as the report's series."""
    from srl_jax.task.objective import objective_terms, objective_terms_at

    base = _held_bending(
        {"objective": {"terms": [{"kind": "lumbar_total", "weight": 1.0},
                                 {"kind": "t10_moment", "weight": 0.5}]}}
    )  # fmt: skip
    config = srl_jax.replace(base, {"backend": backend})
    static, params, system = srl_jax.build(config, dtype=jnp.float64)
    if backend == "analytic":
        result = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
        terms = jax.jit(functools.partial(objective_terms, static, system, params))(result)
        np.testing.assert_allclose(terms["lumbar_total"], result.lumbar_total, atol=1e-10)
    # The Task at a window of rows, compensating limbs off their nominal; each part one
    # compiled program (op by op, the window's Task compiled some 160 small kernels).
    nominal, rows = jax.jit(lambda: _task_window(static, system, params)[::2])()
    comp = jnp.asarray(static.compensating)
    rng = np.random.default_rng(2)
    th, om, al = (
        nominal.theta[rows][:, comp] + rng.normal(0, 0.2, (4, 3)),
        nominal.omega[rows][:, comp] + rng.normal(0, 0.5, (4, 3)),
        jnp.asarray(rng.normal(0, 1.0, (4, 3))),
    )

    @jax.jit
    def window_norm(th, om, al):
        task, rows, full, load = _window_states(static, system, params, th, om, al)
        slow = sum(objective_terms_at(static, system, params, *full, load).values())
        return task.norm_at(rows, th, om, al), slow

    np.testing.assert_allclose(*window_norm(th, om, al), rtol=1e-10, err_msg=backend)


@pytest.mark.slow
def test_the_lumbar_total_objective_lowers_the_wearers_lumbar_moment():
    """configs/bending.yaml, case 2-1, the recommended planner minimising lumbar_total:
    the wearer's mean total L5/S1 moment below no compensation's (benchmarks/trunk.py
    measures it on random bends)."""
    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {
            "planner.plan.peak_guard": False,
            "planner.n_steps": 150,
            "planner.plan.horizon_s": 1.5,
            "wearer.sensing.future": "known",
            "objective": {"terms": [{"kind": "lumbar_total", "weight": 1.0}]},
        },
    )
    on = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    off = srl_jax.simulate(config, "2-1", compensate=False, dtype=jnp.float64)
    assert float(np.mean(on.lumbar_total)) < 0.95 * float(np.mean(off.lumbar_total))


@pytest.mark.parametrize("backend", ["analytic", pytest.param("mjx", marks=pytest.mark.slow)])
def test_the_balance_terms_are_the_balance_series_on_every_path(backend):
    """``com_support`` and ``margin`` as objective terms: the report's terms are the
    weighted balance series (checked against MuJoCo's subtree_com above), the margin's the
    shortfall below the threshold; the Task's balance part at compensating states equals
    the report's at the same full states on both backends; the held step's cost of a
    candidate is the stage cost at its predicted states (closed form)."""
    from srl_jax.task.objective import objective_terms, objective_terms_at
    from srl_jax.task.step import step_problem

    base = _held_bending(
        {
            "wearer.balance": {"margin_threshold_m": 0.1},
            "objective": {"terms": [{"kind": "t10_moment", "weight": 0.5},
                                    {"kind": "com_support", "weight": 300.0},
                                    {"kind": "margin", "weight": 200.0}]},
        },
    )  # fmt: skip
    config = srl_jax.replace(base, {"backend": backend})
    static, params, system = srl_jax.build(config, dtype=jnp.float64)
    if backend == "analytic":
        result = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
        terms = jax.jit(functools.partial(objective_terms, static, system, params))(result)
        np.testing.assert_allclose(terms["com_support"], 300.0 * result.com_support, atol=1e-12)
        shortfall = np.maximum(0.1 - np.asarray(result.margin), 0.0)
        np.testing.assert_allclose(terms["margin"], 200.0 * shortfall, atol=1e-12)
        assert np.any(shortfall > 0) and np.any(shortfall == 0)
        assert np.max(np.asarray(result.com_support)) > 0.02
    # Each part one compiled program (op by op, the window's Task and the step's problem
    # compiled some 220 small kernels).
    nominal, rows = jax.jit(lambda: _task_window(static, system, params)[::2])()
    comp = jnp.asarray(static.compensating)
    rng = np.random.default_rng(3)
    th, om = (
        nominal.theta[rows][:, comp] + rng.normal(0, 0.3, (4, 3)),
        nominal.omega[rows][:, comp] + rng.normal(0, 1.0, (4, 3)),
    )

    @jax.jit
    def window_balance(th, om):
        task, rows, full, load = _window_states(static, system, params, th, om, jnp.zeros_like(th))
        slow = objective_terms_at(static, system, params, *full, load)
        return task.balance_at(rows, th, om), slow["com_support"] + slow["margin"]

    np.testing.assert_allclose(*window_balance(th, om), rtol=1e-10)
    if backend == "mjx":
        return

    # The held step's cost: the stage cost (every term, the jerk none) at the states.
    @jax.jit
    def step_cost(th0, om0, alpha):
        step_nominal = jax.tree.map(lambda x, n=static.horizon + 1: x[:n], nominal)
        problem = step_problem(static, system, params, th0, om0, step_nominal)
        theta_j = th0 + om0 * problem.tau[:, None] + 0.5 * alpha * problem.tau[:, None] ** 2
        omega_j = om0 + alpha * problem.tau[:, None]
        steps = jnp.arange(1, 1 + problem.tau.shape[0])
        full = [
            x[steps].at[:, comp].set(y)
            for x, y in zip(nominal[:3], (theta_j, omega_j, jnp.broadcast_to(alpha, theta_j.shape)),
                            strict=True)
        ]  # fmt: skip
        load = jax.tree.map(lambda x, steps=steps: x[steps], nominal.load)
        stage = sum(objective_terms_at(static, system, params, *full, load).values())
        return problem.cost(alpha), jnp.mean(stage)

    np.testing.assert_allclose(
        *step_cost(th[0], om[0], jnp.asarray(rng.normal(0, 0.2, 3))), rtol=1e-10
    )


@pytest.mark.slow
def test_a_com_support_objective_keeps_the_centre_of_mass_over_the_feet():
    """configs/bending.yaml, case 2-1, the recommended planner minimising com_support beside
    a small |M| term during the 40 deg forward bend's first 0.8 s: the centre of mass's mean
    distance from the support's centre is below no compensation's and below the |M|
    objective's (benchmarks/trunk.py measures it on random bends)."""
    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {
            "planner.plan.peak_guard": False,
            "planner.n_steps": 80,
            "planner.plan.horizon_s": 0.8,
            "wearer.sensing.future": "known",
            "objective": {"terms": [{"kind": "t10_moment", "weight": 0.01},
                                    {"kind": "com_support", "weight": 1000.0}]},
        },
    )  # fmt: skip
    on = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    off = srl_jax.simulate(config, "2-1", compensate=False, dtype=jnp.float64)
    plain = srl_jax.simulate(srl_jax.replace(config, {"objective": None}), "2-1", dtype=jnp.float64)
    mean = {k: float(np.mean(r.com_support)) for k, r in (("on", on), ("off", off), ("m", plain))}
    assert mean["on"] < 0.97 * mean["off"] and mean["on"] < mean["m"], mean


@pytest.mark.slow
def test_the_episode_figure_shows_the_trunk_and_the_balance():
    """srl_jax.plot: |M|, then the trunk's three angles, then the centre of mass against the
    support and the margin, then the limbs; each line holds the result's own data."""
    import matplotlib

    matplotlib.use("Agg")
    config = srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {"planner.kind": "held", "planner.n_candidates": 32, "planner.n_steps": 60,
         "planner.plan.peak_guard": False, "wearer.sensing.future": "known"},
    )  # fmt: skip
    result = srl_jax.simulate(config, "2-1")
    fig = result.plot(config)
    assert len(fig.axes) == 3 + 3
    trunk = {line.get_label(): line.get_ydata() for line in fig.axes[1].get_lines()}
    np.testing.assert_allclose(
        trunk["flexion (forward +)"], np.degrees(result.trunk[:, 0]), rtol=1e-6
    )
    balance = {line.get_label(): line.get_ydata() for line in fig.axes[2].get_lines()}
    np.testing.assert_allclose(balance["margin of stability"], result.margin)
    np.testing.assert_allclose(
        balance["centre of mass from the support's centre"], result.com_support
    )


@pytest.mark.slow
def test_plans_shared_until_the_bend_is_read_cost_what_knowing_it_saves():
    """``solve_shared_prefix`` (docs/trunk.md's "What no planner can know"): two futures,
    the trunk bending far to the left or a little to the right, one plan until halfway.
    The result keeps every constraint, is scored as the episode scores it, is no better
    than each future's own optimum, and no worse than the best shared plan tried (either
    future's own optimum applied to both); and not knowing costs (its mean ratio above 1).
    With ``worst=True`` (from the mean's plans) the largest ratio is the least: below the
    mean's plans' largest, at least the mean's bound, the two futures' ratios equal (both
    bind), every constraint kept, scored as the episode scores it."""
    from srl_jax.app.experiments import scenario_of
    from srl_jax.control.offline import (
        VIOLATION_TOLERANCE,
        OptimumSettings,
        evaluate_plan,
        solve_optimum,
        solve_shared_prefix,
    )

    bending = load_config(CONFIGS / "bending.yaml")
    bend = {"kind": "bend", "start_s": 0.05, "duration_s": 0.3, "hold_s": 0.1}
    configs = [
        srl_jax.replace(
            bending,
            {
                "planner.n_steps": 30,
                "planner.alpha_max_deg_s2": 300.0,
                "wearer": {"motion": dict(bend, lateral_deg=side), "sensing": {"future": "known"}},
            },
        )  # fmt: skip
        for side in (20.0, -5.0)
    ]
    static, params, system = srl_jax.build(configs[0], dtype=jnp.float64)
    futures = [params._replace(trunk=build_trunk(c, dtype=jnp.float64)) for c in configs]
    theta0, omega0 = np.radians([40.0, -70.0, -20.0]), np.radians([10.0, -10.0, 20.0])
    scenario = scenario_of(configs[0], theta0=theta0, omega0=omega0, dtype=jnp.float64)
    settings, zeros = OptimumSettings(), jnp.zeros((30, 3))
    own = [solve_optimum(static, settings, system, p, scenario, zeros) for p in futures]
    refs = jnp.asarray([float(value) for _, value, _ in own])

    def ratios_of(plans):
        norms = [evaluate_plan(static, system, p, scenario, a).moment_norm for p, a in
                 zip(futures, plans, strict=True)]  # fmt: skip
        return np.asarray([float(jnp.mean(n)) for n in norms]) / np.asarray(refs)

    stacked = jax.tree.map(lambda *x: jnp.stack(x), *futures)
    plans, ratios, violation = solve_shared_prefix(
        static, settings, system, stacked, scenario, refs, zeros[:15], jnp.zeros((2, 15, 3))
    )
    assert float(violation) <= VIOLATION_TOLERANCE
    np.testing.assert_array_equal(plans[0, :15], plans[1, :15])
    np.testing.assert_allclose(ratios_of(plans), ratios, rtol=1e-9)
    tried = min(ratios_of([plan, plan]).mean() for plan, _, _ in own)
    bound = float(np.mean(ratios))
    assert 1.01 < bound <= tried + 1e-9, (bound, tried)

    least, worst, violation = solve_shared_prefix(
        static, settings, system, stacked, scenario, refs, plans[0, :15], plans[:, 15:],
        worst=True,
    )  # fmt: skip
    assert float(violation) <= VIOLATION_TOLERANCE
    np.testing.assert_array_equal(least[0, :15], least[1, :15])
    np.testing.assert_allclose(ratios_of(least), worst, rtol=1e-9)
    assert bound - 1e-9 <= float(np.max(worst)) < float(np.max(ratios)) - 1e-3, (worst, ratios)
    np.testing.assert_allclose(worst[0], worst[1], rtol=1e-6)


def _window_at(static, params, scenario, k):
    """Step k's nominal window, as the rollout's planner sees it at t_k."""
    t_k = k * params.dt
    rows = t_k + jnp.arange(static.horizon + 1) * params.dt
    return paper_nominal(static, params, scenario, rows, seen_at=t_k)


def _still_bend_config(n_steps: int = 60):
    """configs/bending.yaml on a short episode (its window to the end) with a bend of 0 deg
    and a noiseless IMU: the sensed trunk is the true one, still."""
    return srl_jax.replace(
        load_config(CONFIGS / "bending.yaml"),
        {"planner.n_steps": n_steps, "planner.plan.horizon_s": n_steps * 0.01,
         "disturbance.duration_s": n_steps * 0.01, "wearer.motion.flexion_deg": 0.0,
         "wearer.sensing.noise_deg": 0.0, "wearer.sensing.noise_deg_s": 0.0},
    )  # fmt: skip


def test_the_sensed_guards_bound_is_the_uncompensated_peak_where_the_sensing_is_exact():
    """``plan.sensed_guard``'s bound at step k (the largest |M| of the uncompensated twin at
    every step so far, and over step k's window as predicted) is the uncompensated
    episode's peak at every step when the sensed trunk is the true one. On a fast bend it
    is what the planner can know: at step 0 the twin's peak as predicted then (the trunk
    still), and at no step the twin's true peak, which the filter's prediction (no
    acceleration of the trunk's own) does not see."""
    from srl_jax.control.rollout import sensed_peak, uncompensated_peak

    for flexion in (0.0, 40.0):
        config = srl_jax.replace(
            _still_bend_config(), {"wearer.motion.flexion_deg": flexion,
                                   "wearer.motion.start_s": 0.1, "wearer.motion.duration_s": 0.3}
        )  # fmt: skip
        static, params, system = srl_jax.build(config, dtype=jnp.float64)
        params = params._replace(trunk=sense_trunk(params.trunk, static.n_steps, params.dt))
        scenario = srl_jax.app.experiments.scenario_of(config, "2-1", dtype=jnp.float64)
        peak_at = sensed_peak(static, system, params, scenario)
        window = functools.partial(_window_at, static, params, scenario)
        bound = jax.jit(jax.vmap(lambda k, f=peak_at, w=window: f(k, w(k))))
        now, ahead = (np.asarray(x) for x in bound(jnp.arange(static.n_steps)))
        bounds = np.maximum(np.maximum.accumulate(now), ahead)
        peak = float(uncompensated_peak(static, system, params, scenario))
        twin = srl_jax.app.experiments.uncompensated(static, system, params, scenario)
        if flexion == 0.0:
            np.testing.assert_allclose(bounds, peak, rtol=1e-12)
            np.testing.assert_allclose(now, twin.moment_norm, rtol=1e-12)
        else:  # the filter sees the bend late and predicts its rate decaying
            assert float(np.max(np.abs(now - twin.moment_norm))) > 1e-3
            np.testing.assert_allclose(bounds[0], peak, rtol=1e-12)  # as seen at step 0
            assert float(np.max(bounds)) < float(np.max(twin.moment_norm))


@pytest.mark.slow
def test_the_sensed_guard_keeps_the_known_futures_guard_where_the_sensing_is_exact():
    """A predicted trunk with ``sensed_guard`` plans as the oracle with the peak guard where
    the IMU sees the trunk exactly and the trunk stays still: the bound at every step is
    the uncompensated episode's peak (above), the window's trunk the true one."""
    config = _still_bend_config()
    known = srl_jax.replace(config, {"wearer.sensing.future": "known"})
    guarded = srl_jax.replace(config, {"planner.plan.sensed_guard": True})
    a = srl_jax.simulate(known, "2-1", dtype=jnp.float64)
    b = srl_jax.simulate(guarded, "2-1", dtype=jnp.float64)
    np.testing.assert_allclose(b.moment_norm, a.moment_norm, rtol=0, atol=1e-9)
    assert float(b.moment_norm.max()) <= float(b.moment_norm_off.max()) * (1 + 1e-9)


@pytest.mark.parametrize("backend", ["analytic", pytest.param("mjx", marks=pytest.mark.slow)])
def test_the_peak_guard_of_a_hedged_window_is_on_the_expected_future(backend):
    """With hedges, a plan is within the guard's bound if its |M| under the expected trunk
    is (a hedge's uncompensated twin may be above a bound known of the expected future):
    its ``top`` is still the largest over every future. On both backends: the MJX hedges,
    mapped over, are each a window the receding planner's ``window`` makes with
    ``guarded`` False."""
    from srl_jax.task.task import make_task
    from srl_jax.task.window import hedged_window, window_task

    posture = {"flexion_deg": 60.0, "duration_s": 0.3}
    update = {"planner.plan.horizon_s": 0.3, "wearer.sensing.hedge_postures": [posture]}
    if backend == "mjx":
        update.update({"backend": "mjx", "planner.mjx_scoring": "exact"})
    config = srl_jax.replace(load_config(CONFIGS / "bending.yaml"), update)
    static, params, system = srl_jax.build(config, dtype=jnp.float64)
    params = params._replace(trunk=sense_trunk(params.trunk, static.n_steps, params.dt))
    scenario = srl_jax.app.experiments.scenario_of(config, "2-1", dtype=jnp.float64)
    comp = jnp.asarray(static.compensating)
    t_k, periods = 0.5, static.horizon
    plans = jnp.asarray(np.random.default_rng(5).normal(0.0, 0.3, (4, periods, 3)))

    @functools.partial(jax.jit, static_argnums=1)
    def evaluate(peak, hedged):
        times = t_k + jnp.arange(periods + 1) * params.dt
        nominal = paper_nominal(static, params, scenario, times, seen_at=jnp.asarray(t_k))
        theta, omega = nominal.theta[0, comp], nominal.omega[0, comp]

        def window(task, futures=1, stride=1, guarded=True):  # as the receding planner's
            bound = peak if guarded is True else jnp.where(guarded, peak, jnp.inf)
            return window_task(task, theta, omega, 200, peak=bound, futures=futures, stride=stride)

        def make(nom):
            return make_task(static, system, params, nom)

        if not hedged:
            return jax.vmap(window(make(nominal)).evaluate)(plans)
        return jax.vmap(hedged_window(make, window, nominal, params).evaluate)(plans)

    huge = jnp.asarray(1e9)
    expected, every = evaluate(huge, False).top, evaluate(huge, True).top
    assert np.all(every > 1.05 * expected)  # the posture's future loads the trunk more
    between = jnp.asarray(1.01 * float(np.max(expected)))
    assert bool(np.all(evaluate(between, True).ok))
    np.testing.assert_array_equal(evaluate(between, True).top, every)
    below = jnp.asarray(0.99 * float(np.min(expected)))
    assert not bool(np.any(evaluate(below, True).ok))

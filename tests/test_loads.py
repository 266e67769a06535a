"""Loads in the limbs' hands (issue 29): payloads and contact forces, both backends.

The reference is MuJoCo's own: a payload is a body welded at its site (a point mass), a
contact force is ``xfrc_applied`` at the site, and M and F are read off the T10 sensors of
``mj_inverse``; the joints' forces are checked by forward dynamics (applied with the loads,
they give back the accelerations).
"""

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import ROOT

import srl_jax
from srl_jax.control.rollout import paper_nominal
from srl_jax.core.types import PointLoads, Scenario
from srl_jax.physics.loads import load_levels, loads_at
from srl_jax.physics.mjx_backend import mjx_outputs, mjx_system, mjx_system_from_model
from srl_jax.setup.config import ConfigError, load_config

CONFIGS = ROOT / "configs"


def _reference(xml: str, names, mass):
    """The MuJoCo model of ``xml`` with a body of each positive mass welded at its site."""
    spec = mujoco.MjSpec.from_string(xml)
    for name, m in zip(names, mass, strict=True):
        if m > 0:
            site = spec.site(name)
            body = site.parent.add_body(name=f"payload_{name}")
            body.pos, body.ipos = list(site.pos), [0.0, 0.0, 0.0]
            body.mass, body.inertia, body.explicitinertial = float(m), [1e-15] * 3, True
    return spec.compile()


def _sensed(model, names, frames, force, q, v, a):
    """(M, F) (6,) at T10 by mj_inverse with the forces applied, and the xfrc_applied."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
    mujoco.mj_kinematics(model, data)
    for name, frame, f in zip(names, frames, force, strict=True):
        site = model.site(name).id
        body = model.site_bodyid[site]
        f = data.site_xmat[site].reshape(3, 3) @ f if frame == "limb" else np.asarray(f)
        data.xfrc_applied[body, :3] += f
        data.xfrc_applied[body, 3:] += np.cross(data.site_xpos[site] - data.xipos[body], f)
    mujoco.mj_inverse(model, data)
    t, fo = model.sensor("t10_torque").adr[0], model.sensor("t10_force").adr[0]
    wrench = -np.concatenate([data.sensordata[t : t + 3], data.sensordata[fo : fo + 3]])
    return wrench, data.xfrc_applied.copy()


def _replayed_acceleration(model, q, v, qfrc, xfrc):
    """qacc of forward dynamics with the actuators' forces and the loads applied."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q, v
    data.qfrc_applied[:], data.xfrc_applied[:] = qfrc, xfrc
    mujoco.mj_forward(model, data)
    return data.qacc.copy()


def test_payloads_and_forces_match_mujoco_on_both_backends(paper_config):
    """The closed form and MJX against welded bodies and applied forces, 30 random states."""
    system = srl_jax.build_system(paper_config, dtype=jnp.float64)
    places = ((1, 0.811), (0, 0.5), (2, 0.7), (3, 0.2))  # (limb, distance from the pivot)
    frames = ("world", "limb", "world", "limb")
    names = [f"load{j}" for j in range(len(places))]
    xml = srl_jax.to_mjcf(system, load_sites=places)
    plain = mujoco.MjModel.from_xml_string(xml)
    sites = tuple(plain.site(n).id for n in names)
    bodies = tuple(int(plain.site_bodyid[s]) for s in sites)
    msys = mjx_system(system, load_sites=places)
    rng = np.random.default_rng(29)
    count = 30
    mass = rng.uniform(0.0, 5.0, (count, 4)) * (rng.uniform(size=(count, 4)) < 0.7)
    force = rng.normal(0.0, 30.0, (count, 4, 3)) * (rng.uniform(size=(count, 4, 1)) < 0.7)
    q = rng.uniform(-np.pi, np.pi, (count, 4))
    v, a = rng.uniform(-3, 3, (count, 4)), rng.uniform(-10, 10, (count, 4))
    common = dict(mass=jnp.asarray(mass), force=jnp.asarray(force), frame=frames)
    closed = PointLoads(
        distance=jnp.broadcast_to(jnp.asarray([d for _, d in places]), (count, 4)),
        limb=tuple(i for i, _ in places),
        site=(-1,) * 4,
        body=(-1,) * 4,
        **common,
    )
    on_sites = PointLoads(
        distance=jnp.zeros((count, 4)), limb=closed.limb, site=sites, body=bodies, **common
    )
    state = [jnp.asarray(x) for x in (q, v, a)]
    got = np.concatenate(
        [srl_jax.moment(system, *state, closed), srl_jax.force(system, *state, closed)], -1
    )
    out = np.asarray(jax.jit(mjx_outputs)(msys, *state, on_sites))
    worst, worst_acc = 0.0, 0.0
    for k in range(count):
        reference = _reference(xml, names, mass[k])
        expect, xfrc = _sensed(reference, names, frames, force[k], q[k], v[k], a[k])
        scale = np.max(np.abs(expect))
        worst = max(worst, np.max(np.abs(got[k] - expect)) / scale)
        worst = max(worst, np.max(np.abs(out[k, :6] - expect)) / scale)
        replay = _replayed_acceleration(reference, q[k], v[k], out[k, 6:], xfrc)
        worst_acc = max(worst_acc, np.max(np.abs(replay - a[k])) / np.max(np.abs(a[k])))
    assert worst < 1e-9, worst
    assert worst_acc < 1e-9, worst_acc


@pytest.mark.slow
def test_loads_at_the_sites_of_an_mjcf_model_match_mujoco():
    """A user's MJCF (configs/two_joint.xml) with its tip sites: MJX against MuJoCo."""
    config = srl_jax.replace(
        load_config(CONFIGS / "two_joint.yaml"),
        {
            "payloads": [
                {"limb": "limb2_shoulder", "mass_kg": 2.5, "at": "limb2_tip", "pick_s": 0}
            ],
            "contacts": [
                {
                    "limb": "limb1_elbow",
                    "force_n": [10.0, -20.0, 30.0],
                    "frame": "limb",
                    "at": "limb1_tip",
                    "start_s": 0.0,
                    "end_s": 1.0,
                }
            ],
        },
    )
    _, params = srl_jax.build_planner(config, dtype=jnp.float64)
    path = str(CONFIGS / "two_joint.xml")
    model = mujoco.MjModel.from_xml_path(path)
    msys = mjx_system_from_model(model, [("t10_force", "t10_torque")])
    load = loads_at(params.loads, jnp.asarray(0.5))
    assert load.site == (model.site("limb2_tip").id, model.site("limb1_tip").id)
    names, frames = ["limb2_tip", "limb1_tip"], ["world", "limb"]
    reference = _reference(Path(path).read_text(), names[:1], [2.5])
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, (10, 8))
    v, a = rng.uniform(-3, 3, (10, 8)), rng.uniform(-10, 10, (10, 8))
    outs = np.asarray(jax.jit(mjx_outputs)(msys, *(jnp.asarray(x) for x in (q, v, a)), load))
    force = [np.zeros(3), np.array([10.0, -20.0, 30.0])]
    for qk, vk, ak, out in zip(q, v, a, outs, strict=True):
        expect, xfrc = _sensed(reference, names, frames, force, qk, vk, ak)
        assert np.max(np.abs(out[:6] - expect)) < 1e-9 * np.max(np.abs(expect))
        replay = _replayed_acceleration(reference, qk, vk, out[6:], xfrc)
        assert np.max(np.abs(replay - ak)) < 1e-9 * np.max(np.abs(ak))


def test_a_schedule_picks_places_and_ramps():
    config = srl_jax.replace(
        load_config(CONFIGS / "paper.yaml"),
        {
            "payloads": [{"limb": "2", "mass_kg": 2.0, "pick_s": 0.5, "place_s": 1.5}],
            "contacts": [
                {
                    "limb": "1",
                    "force_n": [-40.0, 0.0, 0.0],
                    "start_s": 0.5,
                    "end_s": 2.0,
                    "ramp_s": 0.2,
                    "known": False,
                }
            ],
        },
    )
    _, params = srl_jax.build_planner(config, dtype=jnp.float64)
    t = jnp.asarray([0.0, 0.49, 0.5, 0.55, 0.6, 0.7, 1.0, 1.49, 1.5, 1.95, 2.0, 2.4])
    level = np.asarray(load_levels(params.loads, t))
    np.testing.assert_array_equal(level[:, 0], [0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0])
    # The ramp: 0 at the start, half way at its middle, full after it, falling before the end.
    np.testing.assert_allclose(
        level[:, 1], [0, 0, 0, 0.103515625, 0.5, 1, 1, 1, 1, 0.103515625, 0, 0]
    )
    load = loads_at(params.loads, t)
    np.testing.assert_allclose(np.asarray(load.mass), 2.0 * level[:, :1] * [1, 0])
    np.testing.assert_allclose(np.asarray(load.force)[:, 1, 0], -40.0 * level[:, 1])
    # A load the planner does not know in advance stays as it was when last seen.
    seen = loads_at(params.loads, t, seen_at=jnp.asarray(0.4))
    np.testing.assert_array_equal(np.asarray(seen.mass), np.asarray(load.mass))  # known
    np.testing.assert_array_equal(np.asarray(seen.force)[:, 1], 0.0)


def _runs(config, case="2-1"):
    on = srl_jax.simulate(config, case, dtype=jnp.float64)
    off = srl_jax.simulate(config, case, compensate=False, dtype=jnp.float64)
    return on, off


def test_zero_loads_give_todays_results_to_the_bit():
    """A payload of zero mass and a zero force, on the disturbing and a compensating limb."""
    base = load_config(CONFIGS / "recommended.yaml")
    zero = srl_jax.replace(
        base,
        {
            "payloads": [
                {"limb": "2", "mass_kg": 0.0, "pick_s": 0.5},
                {"limb": "1", "mass_kg": 0.0, "at": 0.3, "pick_s": 0.2, "place_s": 1.0},
            ],
            "contacts": [
                {
                    "limb": "3",
                    "force_n": [0.0, 0.0, 0.0],
                    "frame": "limb",
                    "start_s": 0.5,
                    "end_s": 2.0,
                    "ramp_s": 0.1,
                }
            ],
        },
    )
    a, b = (srl_jax.simulate(c, "2-1", dtype=jnp.float64) for c in (base, zero))
    for field in ("alpha", "moment", "moment_norm_off", "cost"):
        np.testing.assert_array_equal(np.asarray(getattr(a, field)), np.asarray(getattr(b, field)))


def _by_hand(system, load_rows, result):
    """|M| of every step from the SPEC's sums in NumPy, each load a point mass and a force."""
    p, u, d = (np.asarray(x) for x in (system.pivot, system.axis, system.zero_direction))
    l, m, g = np.asarray(system.com_distance), np.asarray(system.mass), np.asarray(system.gravity)
    out = []
    for k in range(result.t.shape[0]):
        th, om, al = (np.asarray(x[k]) for x in (result.theta, result.omega, result.alpha))
        total = np.zeros(3)
        points = [(i, l[i], m[i], np.zeros(3)) for i in range(len(m))]
        for j, i in enumerate(load_rows.limb):
            f = np.asarray(load_rows.force[k, j])
            points.append((i, float(load_rows.distance[k, j]), float(load_rows.mass[k, j]), f))
        for i, s, mass, f in points:
            e = np.cross(u[i], d[i])
            radial = np.cos(th[i]) * d[i] + np.sin(th[i]) * e
            tangent = -np.sin(th[i]) * d[i] + np.cos(th[i]) * e
            a = s * al[i] * tangent - s * om[i] ** 2 * radial
            total += np.cross(p[i] + s * radial, mass * (g - a) + f)
        out.append(np.linalg.norm(total))
    return np.asarray(out)


@pytest.mark.parametrize("name", [pytest.param("handover", marks=pytest.mark.slow), "drilling"])
def test_the_scenarios_load_the_trunk_and_are_never_worse(name):
    """configs/handover.yaml and drilling.yaml: the loads are in every series, by hand."""
    config = load_config(CONFIGS / f"{name}.yaml")
    plain = load_config(CONFIGS / "recommended.yaml")
    system = srl_jax.build_system(config, dtype=jnp.float64)
    _, params = srl_jax.build_planner(config, dtype=jnp.float64)
    for case in ("1-1", "2-1"):
        on, off = _runs(config, case)
        load = loads_at(params.loads, on.t)
        np.testing.assert_allclose(
            np.asarray(on.moment_norm), _by_hand(system, load, on), rtol=1e-12
        )
        np.testing.assert_allclose(
            np.asarray(off.moment_norm), _by_hand(system, load, off), rtol=1e-12
        )
        np.testing.assert_allclose(
            np.asarray(on.moment_norm_off), np.asarray(off.moment_norm), rtol=1e-12
        )
        for stat in (np.max, np.mean):
            assert stat(np.asarray(on.moment_norm)) <= stat(np.asarray(off.moment_norm)) + 1e-9
        # The loads change the uncompensated episode from the first event on, not before.
        bare = srl_jax.simulate(plain, case, compensate=False, dtype=jnp.float64)
        first = int(round(0.5 / 0.01))
        np.testing.assert_allclose(
            np.asarray(off.moment_norm[:first]), np.asarray(bare.moment_norm[:first]), rtol=1e-12
        )
        held = np.abs(np.asarray(off.moment_norm - bare.moment_norm)[first + 10 : 190])
        assert np.mean(held) > 1.0, np.mean(held)


@pytest.mark.slow
def test_an_unknown_payload_is_seen_only_when_it_is_picked_up():
    """known: false: the planner's choices before the pick are those without any payload."""
    base = srl_jax.replace(
        load_config(CONFIGS / "paper.yaml"), {"planner.n_candidates": 256, "planner.horizon": 10}
    )
    payload = {"limb": "2", "mass_kg": 3.0, "pick_s": 1.0}
    known = srl_jax.replace(base, {"payloads": [payload]})
    unknown = srl_jax.replace(base, {"payloads": [{**payload, "known": False}]})
    runs = {
        name: srl_jax.simulate(c, "2-1", dtype=jnp.float64)
        for name, c in (("none", base), ("known", known), ("unknown", unknown))
    }
    pick, ahead = 100, slice(90, 100)
    # Unknown, the payload is in no window before the pick: the same choices as without one.
    np.testing.assert_array_equal(
        np.asarray(runs["unknown"].alpha[:pick]), np.asarray(runs["none"].alpha[:pick])
    )
    assert not np.array_equal(
        np.asarray(runs["unknown"].alpha[pick:]), np.asarray(runs["none"].alpha[pick:])
    )
    np.testing.assert_array_equal(
        np.asarray(runs["unknown"].cost[:pick]), np.asarray(runs["none"].cost[:pick])
    )
    # Known, the planner (10 periods ahead) sees it coming: its predicted cost of every step
    # whose window reaches the pick has the payload in it.
    known_cost, none_cost = (np.asarray(runs[n].cost) for n in ("known", "none"))
    np.testing.assert_array_equal(known_cost[:90], none_cost[:90])
    assert np.all(known_cost[ahead] > none_cost[ahead] + 0.5)
    np.testing.assert_array_equal(
        np.asarray(runs["unknown"].moment_norm_off), np.asarray(runs["known"].moment_norm_off)
    )
    # The window of a step before the pick: the unknown payload is not in it.
    static, params = srl_jax.build_planner(unknown, dtype=jnp.float64)
    scenario = Scenario.on_nominal(jnp.zeros(3), jnp.zeros(3), dtype=jnp.float64)
    rows = jnp.asarray([0.98, 0.99, 1.0, 1.01])
    window = paper_nominal(static, params, scenario, rows, seen_at=rows[0])
    np.testing.assert_array_equal(np.asarray(window.load.mass), 0.0)
    now = paper_nominal(static, params, scenario, rows + 0.02, seen_at=rows[0] + 0.02)
    np.testing.assert_array_equal(np.asarray(now.load.mass), 3.0)


@pytest.mark.parametrize(
    ("update", "message"),
    [
        (
            {"payloads": [{"limb": "2", "mass_kg": 2.0, "pick_s": 2.5}]},
            "payloads[0].pick_s: value 2.5 is outside the episode; allowed: 0 to 2.5 s "
            "(250 steps of 0.01 s)",
        ),
        (
            {"payloads": [{"limb": "2", "mass_kg": 2.0, "pick_s": 1.0, "place_s": 0.5}]},
            "place_s: value 0.5 is not allowed; allowed: after pick_s (1 s)",
        ),
        ({"payloads": [{"limb": "2", "mass_kg": -1.0, "pick_s": 1.0}]}, "mass_kg"),
        (
            {"payloads": [{"limb": "2", "mass_kg": 1.0, "at": 0.9, "pick_s": 1.0}]},
            "payloads[0].at: value 0.9 is beyond the limb; allowed: 'tip' or 0 to 0.811 m "
            "(limb '2''s length)",
        ),
        (
            {"payloads": [{"limb": "9", "mass_kg": 1.0, "pick_s": 1.0}]},
            "payloads[0].limb: '9' is not a limb; allowed: ['1', '2', '3', '4']",
        ),
        (
            {"contacts": [{"limb": "1", "force_n": [1.0, 0, 0], "start_s": 1.0, "end_s": 3.0}]},
            "contacts[0].end_s: value 3 is outside the episode",
        ),
        (
            {
                "contacts": [
                    {
                        "limb": "1",
                        "force_n": [1.0, 0, 0],
                        "at": "hand",
                        "start_s": 0.0,
                        "end_s": 1.0,
                    }
                ]
            },
            "contacts[0].at: site 'hand' is not allowed without an MJCF 'model'",
        ),
    ],
)
def test_wrong_loads_are_refused_in_one_line(update, message):
    with pytest.raises(ConfigError) as error:
        config = srl_jax.replace(load_config(CONFIGS / "paper.yaml"), update)
        srl_jax.build_planner(config)
    text = str(error.value)
    assert message in text and "\n" not in text, text


def test_a_site_the_model_lacks_is_refused_in_one_line():
    config = srl_jax.replace(
        load_config(CONFIGS / "two_joint.yaml"),
        {"payloads": [{"limb": "limb1_elbow", "mass_kg": 1.0, "at": "nowhere", "pick_s": 0.5}]},
    )
    with pytest.raises(ConfigError) as error:
        srl_jax.build_planner(config)
    text = str(error.value)
    assert "payloads[0].at: site 'nowhere' is not in the model; allowed: ['t10', " in text
    assert "\n" not in text
    on_other = srl_jax.replace(
        config,
        {"payloads": [{"limb": "limb1_elbow", "mass_kg": 1.0, "at": "limb3_tip", "pick_s": 0.5}]},
    )
    with pytest.raises(ConfigError, match="site 'limb3_tip' is not moved by joint 'limb1_elbow'"):
        srl_jax.build_planner(on_other)
    jax.clear_caches()


def test_sweep_rows_with_load_axes_equal_simulate(tmp_path):
    """Payload mass, pick time and contact force as sweep axes: rows equal simulate()."""
    config = srl_jax.replace(
        load_config(CONFIGS / "paper.yaml"),
        {
            "planner.n_candidates": 64,
            "payloads": [{"limb": "2", "mass_kg": 2.0, "pick_s": 0.5}],
            "contacts": [
                {
                    "limb": "1",
                    "force_n": [-30.0, 0.0, 40.0],
                    "start_s": 0.2,
                    "end_s": 2.0,
                    "ramp_s": 0.1,
                }
            ],
        },
    )
    spec = dict(
        mode="random",
        episodes=6,
        seed=7,
        chunk_size=6,
        batch=3,
        base_case="2-1",
        axes={
            "payload_mass_kg": {"low": 0.5, "high": 5.0},
            "payload_pick_s": {"low": 0.1, "high": 2.0},
            "contact_force_n": {"low": 10.0, "high": 60.0},
        },
    )
    ds = srl_jax.sweep(config, spec, dtype=jnp.float64)
    for i in (0, 4):
        row = ds.isel(episode=i)
        scale = float(row.contact_force_n) / 50.0
        cfg = srl_jax.replace(
            config,
            {
                "payloads": [
                    {
                        "limb": "2",
                        "mass_kg": float(row.payload_mass_kg),
                        "pick_s": float(row.payload_pick_s),
                    }
                ],
                "contacts": [
                    {
                        "limb": "1",
                        "force_n": [-30.0 * scale, 0.0, 40.0 * scale],
                        "start_s": 0.2,
                        "end_s": 2.0,
                        "ramp_s": 0.1,
                    }
                ],
            },
        )
        key = srl_jax.app.sweep_inputs.episode_keys(7, 0, i)
        on = srl_jax.simulate(cfg, "2-1", key=key, dtype=jnp.float64)
        off = srl_jax.simulate(cfg, "2-1", compensate=False, dtype=jnp.float64)
        np.testing.assert_allclose(float(row.max_moment_nm), np.max(on.moment_norm), rtol=1e-9)
        np.testing.assert_allclose(float(row.mean_moment_nm), np.mean(on.moment_norm), rtol=1e-9)
        np.testing.assert_allclose(
            float(row.mean_moment_off_nm), np.mean(off.moment_norm), rtol=1e-9
        )
    assert len(set(np.round(ds.payload_mass_kg.values, 6))) == 6
    bad = {**spec, "axes": {"payload_mass_kg": {"low": 0.5, "high": 5.0}}}
    with pytest.raises(
        ConfigError, match="axes.payload_mass_kg: not allowed: .* has no 'payloads'"
    ):
        srl_jax.sweep(load_config(CONFIGS / "paper.yaml"), bad)


def test_the_episode_figure_marks_the_load_events():
    import matplotlib

    matplotlib.use("Agg")
    config = srl_jax.replace(
        load_config(CONFIGS / "paper.yaml"),
        {
            "planner.n_candidates": 64,
            "payloads": [{"limb": "2", "mass_kg": 2.0, "pick_s": 0.5, "place_s": 1.5}],
            "contacts": [
                {
                    "limb": "1",
                    "force_n": [-30.0, 0.0, 40.0],
                    "start_s": 0.2,
                    "end_s": 2.0,
                    "known": False,
                }
            ],
        },
    )
    fig = srl_jax.simulate(config, "2-1").plot(config)
    ax = fig.axes[0]
    lines = {line.get_label(): line.get_xdata() for line in ax.get_lines()}
    assert list(lines["limb #2 picks 2 kg"]) == [0.5, 0.5]
    assert list(lines["limb #2 places 2 kg"]) == [1.5, 1.5]
    (span,) = [p for p in ax.patches if p.get_label() == "50 N on limb #1, unplanned"]
    assert (span.get_x(), span.get_x() + span.get_width()) == pytest.approx((0.2, 2.0))
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "limb #2 picks 2 kg" in legend and "50 N on limb #1, unplanned" in legend


def test_the_command_line_names_the_loads(capsys):
    from srl_jax import cli

    assert cli.main(["simulate", "--config", str(CONFIGS / "handover.yaml"), "--case", "1-1"]) == 0
    out = capsys.readouterr().out
    assert "  loads: limb #2 picks 2 kg at 0.5 s\n" in out, out


def test_a_tip_payload_sits_at_each_wearers_own_reach_in_a_population_sweep():
    """Sweep rows over wearers with a payload at the tip equal simulate() on that body."""
    from srl_jax.app.sweep_inputs import episode_keys
    from srl_jax.setup.anthropometry import body_of_subject

    config = srl_jax.replace(
        load_config(CONFIGS / "paper.yaml"),
        {
            "planner.n_candidates": 64,
            "planner.n_steps": 120,
            "payloads": [{"limb": "2", "mass_kg": 4.0, "pick_s": 0.3}],
        },
    )
    spec = dict(
        mode="random",
        episodes=4,
        seed=2,
        chunk_size=4,
        batch=4,
        base_case="2-1",
        axes={"subject": {"population": "ansur2_male"}},
    )
    ds = srl_jax.sweep(config, spec, dtype=jnp.float64)
    reaches = set()
    for i in range(4):
        row = ds.isel(episode=i)
        body = body_of_subject(int(row.subject))
        reaches.add(body.thumb_tip_reach)
        wearer = srl_jax.replace(config, {"human.overrides": body._asdict()})
        on = srl_jax.simulate(wearer, "2-1", key=episode_keys(2, 0, i), dtype=jnp.float64)
        np.testing.assert_allclose(float(row.max_moment_nm), np.max(on.moment_norm), rtol=1e-9)
        np.testing.assert_allclose(
            float(row.mean_moment_off_nm), np.mean(on.moment_norm_off), rtol=1e-9
        )
    assert len(reaches) == 4


@pytest.mark.parametrize("backend", ["paper", pytest.param("paper_mjx", marks=pytest.mark.slow)])
@pytest.mark.filterwarnings("ignore:planner. the episode")
def test_the_planner_predicts_what_the_loads_do(backend):
    """Held planner, horizon 1: each step's predicted cost is the next step's |M|, with a
    payload and a turning force on compensating limbs (the Task's own loads) and a payload
    on the disturbing limb (its fixed part)."""
    config = srl_jax.replace(
        load_config(CONFIGS / f"{backend}.yaml"),
        {
            "planner.n_candidates": 64,
            "planner.n_steps": 130,
            "payloads": [
                {"limb": "3", "mass_kg": 3.0, "at": 0.6, "pick_s": 0.4, "place_s": 1.0},
                {"limb": "2", "mass_kg": 2.0, "pick_s": 0.8},
            ],
            "contacts": [
                {
                    "limb": "1",
                    "force_n": [0.0, 50.0, 0.0],
                    "frame": "limb",
                    "start_s": 0.2,
                    "end_s": 1.2,
                    "ramp_s": 0.2,
                }
            ],
        },
    )
    result = srl_jax.simulate(config, "2-1", dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    _, params = srl_jax.build_planner(config, dtype=jnp.float64)
    # The state of step k + 1, the compensating limbs still accelerating as chosen at k.
    comp = np.asarray(result.compensating)
    alpha = np.where(comp, np.asarray(result.alpha)[:-1], np.asarray(result.alpha)[1:])
    load = loads_at(params.loads, result.t[1:])
    expect = np.asarray(
        srl_jax.moment_norm(system, result.theta[1:], result.omega[1:], jnp.asarray(alpha), load)
    )
    planned = ~np.asarray(result.fallback)[:-1]
    assert planned.sum() > 100
    cost = np.asarray(result.cost)[:-1]
    np.testing.assert_allclose(cost[planned], expect[planned], rtol=1e-9)
    without = srl_jax.moment_norm(system, result.theta[1:], result.omega[1:], jnp.asarray(alpha))
    assert np.max(np.abs(np.asarray(without) - expect)) > 5.0  # the loads matter here


@pytest.mark.parametrize("name", ["paper", "balance"])
def test_the_tasks_stage_cost_has_the_loads_in_both_layouts(name):
    """Task.squares, row-major (the held step) and limb-major (the receding window), with
    loads on compensating and other limbs, equals the objective's terms of the physics."""
    from srl_jax.task.objective import term_vectors
    from srl_jax.task.task import make_task

    config = srl_jax.replace(
        load_config(CONFIGS / f"{name}.yaml"),
        {
            "payloads": [
                {"limb": "3", "mass_kg": 3.0, "at": 0.6, "pick_s": 0.0},
                {"limb": "2", "mass_kg": 2.0, "pick_s": 0.0},
            ],
            "contacts": [
                {
                    "limb": "1",
                    "force_n": [10.0, 50.0, -20.0],
                    "frame": "limb",
                    "start_s": 0.0,
                    "end_s": 2.5,
                },
                {"limb": "4", "force_n": [-30.0, 5.0, 20.0], "start_s": 0.0, "end_s": 2.5},
            ],
        },
    )
    static, params, system = srl_jax.build(config, dtype=jnp.float64)
    scenario = Scenario.on_nominal(jnp.asarray([0.3, -0.5, 0.2]), jnp.asarray([0.1, 0.2, -0.3]))
    rows_t = jnp.linspace(0.0, 2.0, 9)
    rng = np.random.default_rng(11)
    rows = jnp.asarray(rng.integers(0, 9, 40))
    th, om, al = (jnp.asarray(rng.normal(size=(40, 3))) for _ in range(3))

    @jax.jit  # one program for both layouts and the physics (op by op: 200 small kernels)
    def layouts(rows, th, om, al):
        task = make_task(static, system, params, paper_nominal(static, params, scenario, rows_t))
        row_major = task.squares(rows, th, om, al)
        limb_major = task.squares(rows, th.T, om.T, al.T, limb_axis=0)
        comp = jnp.asarray(static.compensating)
        full = [
            x[rows].at[:, comp].set(y) for x, y in zip(task.nominal[:3], (th, om, al), strict=True)
        ]
        load = loads_at(params.loads, rows_t[rows])
        wrench = srl_jax.physics.backend.system_wrench(system, *full, load)
        if static.objective:
            vectors = term_vectors(static.objective, params.objective, system, wrench)
            return row_major, limb_major, tuple(jnp.sum(vectors**2, -1).T)
        return row_major, limb_major, (jnp.sum(wrench[:, :3] ** 2, -1),)

    row_major, limb_major, expect = layouts(rows, th, om, al)
    assert len(row_major) == len(expect)
    for a, b, c in zip(row_major, limb_major, expect, strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(c), rtol=1e-11)
        np.testing.assert_allclose(np.asarray(b), np.asarray(c), rtol=1e-11)

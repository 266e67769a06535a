"""The MJX backend against the closed form; rendering."""

import jax.numpy as jnp
import numpy as np
import pytest
from conftest import ROOT
from helpers import MujocoReference
from hypothesis import given, settings
from test_moment import random_systems

import srl_jax
from srl_jax.physics.mjx_backend import mjx_system, mjx_system_from_xml


@pytest.fixture(scope="module")
def mjx_config():
    return srl_jax.load_config(ROOT / "configs" / "paper_mjx.yaml")


def test_analytic_equals_mjx_float32(paper_config, mjx_config):
    analytic = srl_jax.build_system(paper_config, dtype=jnp.float32)
    mjx = srl_jax.build_system(mjx_config)
    assert not srl_jax.core.types.is_analytic(mjx) and mjx.n_limbs == 4
    rng = np.random.default_rng(0)
    theta, omega, alpha = (jnp.asarray(rng.uniform(-3, 3, (500, 4)), jnp.float32) for _ in range(3))
    a = np.asarray(srl_jax.moment(analytic, theta, omega, alpha), float)
    b = srl_jax.moment(mjx, theta, omega, alpha)
    assert b.shape == (500, 3) and b.dtype == jnp.float32  # the inputs' dtype, x64 on or off
    assert srl_jax.force(mjx, theta, omega, alpha).dtype == jnp.float32
    b = np.asarray(b, float)
    assert np.max(np.linalg.norm(a - b, axis=-1) / np.linalg.norm(a, axis=-1)) < 1e-4
    f_a = np.asarray(srl_jax.force(analytic, theta, omega, alpha), float)
    f_b = np.asarray(srl_jax.force(mjx, theta, omega, alpha), float)
    assert np.max(np.linalg.norm(f_a - f_b, axis=-1) / np.linalg.norm(f_a, axis=-1)) < 1e-4


@settings(max_examples=3)  # each compiles its own model (CI draws new ones every run)
@given(random_systems())
def test_mjcf_of_random_systems_compiles_and_matches(system):
    ref = MujocoReference(system)  # compiles in MuJoCo
    msys = mjx_system(system)
    rng = np.random.default_rng(1)
    theta, omega, alpha = (rng.normal(size=(8, system.n_limbs)) for _ in range(3))
    got = np.asarray(srl_jax.moment(msys, theta, omega, alpha))
    analytic = np.asarray(srl_jax.moment(system, theta, omega, alpha))
    expect = np.array([ref(*x)[0] for x in zip(theta, omega, alpha, strict=True)])
    scale = np.linalg.norm(expect, axis=-1) + 1e-6
    assert np.max(np.linalg.norm(got - expect, axis=-1) / scale) < 1e-9
    assert np.max(np.linalg.norm(analytic - expect, axis=-1) / scale) < 1e-9


def test_episode_with_mjx_backend_matches_analytic(paper_config, mjx_config):
    for case in ("1-1", "2-1"):
        a = srl_jax.simulate(paper_config, case)
        b = srl_jax.simulate(mjx_config, case)
        for stat in (np.max, np.mean):
            x, y = float(stat(np.asarray(a.moment_norm))), float(stat(np.asarray(b.moment_norm)))
            assert abs(x - y) / x < 1e-2
        dev = np.abs(np.asarray(b.theta - b.theta_nominal))
        assert dev.max() <= np.radians(20.0) + 1e-6


def test_mjcf_without_sensors_is_refused():
    xml = (
        "<mujoco><worldbody><body><joint type='hinge'/><geom size='0.1'/></body>"
        "</worldbody></mujoco>"
    )
    with pytest.raises(ValueError, match="sensor 't10_torque' is missing"):
        mjx_system_from_xml(xml)


def test_render_fig1_has_the_size_and_is_not_blank(paper_config, tmp_path):
    from srl_jax.io.render import render_fig1, render_posture

    neutral, unbalanced = render_posture(
        paper_config, [np.zeros(4), [0, np.pi / 2, 0, 0]], width=160, height=120
    )
    assert neutral.shape == (120, 160, 3) and neutral.dtype == np.uint8
    assert neutral.std() > 10  # not one flat colour
    assert np.abs(neutral.astype(int) - unbalanced.astype(int)).mean() > 0.5  # limb moved
    path = render_fig1(paper_config, tmp_path, width=160, height=120)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image

    image = matplotlib.image.imread(path)  # the figure: both postures side by side
    assert image.ndim == 3 and image.shape[0] >= 120 and image.shape[1] >= 2 * 160
    grey = image[..., :3].mean(-1)
    assert grey.std() > 0.03  # not blank
    left, right = grey[:, : grey.shape[1] // 2], grey[:, grey.shape[1] // 2 :]
    assert np.abs(left - right[:, : left.shape[1]]).mean() > 1e-3  # two different postures


@pytest.fixture(scope="module")
def two_joint():
    config = srl_jax.load_config(ROOT / "configs" / "two_joint.yaml")
    return srl_jax.replace(config, {"planner.n_candidates": 500, "planner.n_steps": 120})


def test_two_joint_model_plans_inside_its_per_joint_bands(two_joint):
    system = srl_jax.build_system(two_joint)
    assert system.n_limbs == 8 and system.joint_names[2] == "limb2_shoulder"
    static, params = srl_jax.build_planner(two_joint)
    assert static.compensating == (0, 1, 4, 5, 6, 7) and static.fixed == (3,)
    np.testing.assert_allclose(
        np.degrees(np.asarray(params.delta_max)), [20, 30, 20, 30, 20, 30], rtol=1e-6
    )
    for on, off in (("1-1", "1-2"), ("2-1", "2-2")):
        a = srl_jax.simulate(two_joint, on)
        b = srl_jax.simulate(two_joint, off)
        assert float(a.moment_norm.mean()) < 0.9 * float(b.moment_norm.mean())
        dev = np.degrees(np.abs(np.asarray(a.theta - a.theta_nominal)))
        limits = np.array([20, 30, 0, 0, 20, 30, 20, 30])
        assert np.all(dev.max(axis=0) <= limits + 1e-4), dev.max(axis=0)
        assert np.all(np.asarray(a.theta[:, 3]) == 0.0)  # the fixed elbow holds
        # The disturbing shoulder follows its own motion exactly.
        np.testing.assert_array_equal(np.asarray(a.theta[:, 2]), np.asarray(b.theta[:, 2]))


def test_joint_names_must_match_the_model(tmp_path):
    text = (
        (ROOT / "configs" / "two_joint.yaml")
        .read_text()
        .replace("{name: limb1_elbow,", "{name: limb1_wrist,")
    )
    (tmp_path / "two_joint.yaml").write_text(text)
    (tmp_path / "two_joint.xml").write_text((ROOT / "configs" / "two_joint.xml").read_text())
    config = srl_jax.load_config(tmp_path / "two_joint.yaml")
    with pytest.raises(srl_jax.ConfigError, match="joints: names .* are not allowed"):
        srl_jax.build_system(config)


@pytest.mark.slow
def test_sweep_with_the_mjx_backend_matches_analytic(paper_config, mjx_config):
    from srl_jax.app.sweep_spec import SweepSpec
    from srl_jax.app.sweeps import sweep

    small = {"planner.n_candidates": 64, "planner.n_steps": 30}
    spec = SweepSpec.model_validate(
        dict(
            mode="random",
            episodes=4,
            seed=1,
            chunk_size=4,
            batch=2,
            axes={"theta0_deg.1": {"low": -30, "high": 30}, "delta_max_deg": {"values": [10, 20]}},
        )
    )
    a = sweep(srl_jax.replace(paper_config, small), spec)
    b = sweep(srl_jax.replace(mjx_config, small), spec)
    np.testing.assert_allclose(b.mean_moment_nm.values, a.mean_moment_nm.values, rtol=1e-3)
    np.testing.assert_allclose(b.max_moment_off_nm.values, a.max_moment_off_nm.values, rtol=1e-6)
    with pytest.raises(srl_jax.ConfigError, match="not allowed with backend 'mjx'"):
        sweep(mjx_config, dict(mode="grid", axes={"mass_percent_bm": {"values": [5]}}))

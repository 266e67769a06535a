"""The moment model against MuJoCo's own sensors, by hand, and under batching/jit/vmap."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import MujocoReference
from hypothesis import given
from hypothesis import strategies as st

import srl_jax


@pytest.fixture(scope="module")
def system64(paper_config):
    return srl_jax.build_system(paper_config, dtype=jnp.float64)


def _random_states(rng, n, count):
    theta = rng.uniform(-np.pi, np.pi, (count, n))
    omega = rng.uniform(-3.0, 3.0, (count, n))
    alpha = rng.uniform(-10.0, 10.0, (count, n))
    return theta, omega, alpha


def _rel(a, b):
    return np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b, axis=-1)


def test_moment_and_force_match_mujoco_float64(system64):
    ref = MujocoReference(system64)
    theta, omega, alpha = _random_states(np.random.default_rng(0), 4, 200)
    m = np.asarray(srl_jax.moment(system64, theta, omega, alpha))
    f = np.asarray(srl_jax.force(system64, theta, omega, alpha))
    m_ref, f_ref = map(
        np.array, zip(*(ref(*x) for x in zip(theta, omega, alpha, strict=True)), strict=True)
    )
    assert m.dtype == np.float64
    assert np.max(_rel(m, m_ref)) < 1e-9
    assert np.max(_rel(f, f_ref)) < 1e-9


def test_moment_matches_mujoco_float32(paper_config, system64):
    system32 = srl_jax.build_system(paper_config, dtype=jnp.float32)
    ref = MujocoReference(system64)
    theta, omega, alpha = _random_states(np.random.default_rng(1), 4, 200)
    args = [jnp.asarray(x, jnp.float32) for x in (theta, omega, alpha)]
    m = np.asarray(srl_jax.moment(system32, *args))
    m_ref = np.array([ref(*x)[0] for x in zip(*(np.asarray(a, float) for a in args), strict=True)])
    assert m.dtype == np.float32
    assert np.max(_rel(m, m_ref)) < 1e-4


unit = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@st.composite
def random_systems(draw):
    n = draw(st.integers(1, 5))
    pivot = np.array(draw(st.lists(st.tuples(*[st.floats(-0.5, 0.5)] * 3), min_size=n, max_size=n)))
    axes, zeros = [], []
    for _ in range(n):
        u = np.array(draw(unit))
        u /= np.linalg.norm(u)
        w = np.array(draw(unit))
        d = w - np.dot(w, u) * u
        if np.linalg.norm(d) < 1e-3:
            d = np.cross(u, [1.0, 0, 0]) if abs(u[0]) < 0.9 else np.cross(u, [0, 1.0, 0])
        axes.append(u)
        zeros.append(d / np.linalg.norm(d))
    l = np.array(draw(st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n)))
    m = np.array(draw(st.lists(st.floats(0.1, 20.0), min_size=n, max_size=n)))
    return srl_jax.System(
        *(jnp.asarray(x, jnp.float64) for x in (pivot, axes, zeros, l, m)),
        gravity=jnp.asarray([0.0, 0.0, -9.81]),
    )


@given(random_systems(), st.integers(0, 2**31 - 1))
def test_moment_matches_mujoco_on_random_systems(system, seed):
    ref = MujocoReference(system)
    theta, omega, alpha = _random_states(np.random.default_rng(seed), system.n_limbs, 5)
    m = np.asarray(srl_jax.moment(system, theta, omega, alpha))
    m_ref = np.array([ref(*x)[0] for x in zip(theta, omega, alpha, strict=True)])
    scale = np.linalg.norm(m_ref, axis=-1) + 1e-6  # |M| can vanish by symmetry
    assert np.max(np.linalg.norm(m - m_ref, axis=-1) / scale) < 1e-9


def test_static_hanging_limbs_by_hand(system64):
    # Every COM straight below its pivot: r x m g with g = -g z gives (-m g r_y, m g r_x, 0);
    # the r_y cancel left/right and every r_x is -0.13 m.
    m, g = 0.10 * 84.6, 9.81
    zeros = jnp.zeros(4)
    got = np.asarray(srl_jax.moment(system64, zeros, zeros, zeros))
    np.testing.assert_allclose(got, [0.0, 4 * m * g * -0.13, 0.0], atol=1e-12)
    # Limb #2 swung back to 90 deg: its COM is 0.4055 m further back.
    theta = jnp.asarray([0.0, np.pi / 2, 0.0, 0.0])
    got = np.asarray(srl_jax.moment(system64, theta, zeros, zeros))
    np.testing.assert_allclose(got, [0.0, m * g * (3 * -0.13 + (-0.13 - 0.4055)), 0.0], atol=1e-12)
    assert np.asarray(srl_jax.moment_norm(system64, theta, zeros, zeros)) == pytest.approx(
        m * g * (4 * 0.13 + 0.4055)
    )


def test_single_limb_acceleration_and_spin_by_hand():
    # One limb hanging at theta = 0 from p = (px, py, pz); d = -z, u = +y, so e = -x.
    px, py, pz, l, m, g = -0.1, 0.2, 0.3, 0.4, 5.0, 9.81
    system = srl_jax.System(
        jnp.asarray([[px, py, pz]]),
        jnp.asarray([[0.0, 1, 0]]),
        jnp.asarray([[0.0, 0, -1]]),
        jnp.asarray([l]),
        jnp.asarray([m]),
        jnp.asarray([0.0, 0, -g]),
    )
    alpha, omega = 2.0, 3.0
    # a = l alpha e - l omega^2 d = (-l alpha, 0, l omega^2); F = m (g - a).
    fx, fz = m * l * alpha, m * (-g - l * omega**2)
    rz = pz - l
    expect = [py * fz, rz * fx - px * fz, -py * fx]
    got = srl_jax.moment(system, jnp.zeros(1), jnp.full(1, omega), jnp.full(1, alpha))
    np.testing.assert_allclose(np.asarray(got), expect, rtol=1e-12)


def test_batch_shapes_vmap_and_jit(system64):
    rng = np.random.default_rng(2)
    theta, omega, alpha = (rng.normal(size=(5, 7, 4)) for _ in range(3))
    batched = srl_jax.moment(system64, theta, omega, alpha)
    assert batched.shape == (5, 7, 3)
    looped = np.array(
        [
            [srl_jax.moment(system64, theta[i, j], omega[i, j], alpha[i, j]) for j in range(7)]
            for i in range(5)
        ]
    )
    np.testing.assert_allclose(np.asarray(batched), looped, rtol=1e-12, atol=1e-12)
    # vmap over systems (masses), jit of a closure, and broadcasting of a single state.
    masses = jnp.linspace(1.0, 10.0, 3)[:, None] * jnp.ones(4)
    systems = jax.vmap(lambda mm: system64._replace(mass=mm))(masses)
    per_system = jax.vmap(srl_jax.moment_about_t10, in_axes=(0, None, None, None))(
        systems, theta[0, 0], omega[0, 0], alpha[0, 0]
    )
    assert per_system.shape == (3, 3)
    # The moment is linear in the masses when every limb has the same mass.
    np.testing.assert_allclose(np.asarray(per_system[2] / per_system[0]), 10.0, rtol=1e-12)
    jitted = jax.jit(lambda t: srl_jax.moment_about_t10(system64, t, omega[0], alpha[0]))
    np.testing.assert_allclose(np.asarray(jitted(theta[0])), np.asarray(batched[0]), rtol=1e-12)


def test_dtype_follows_inputs(paper_config):
    system32 = srl_jax.build_system(paper_config, dtype=jnp.float32)
    z = jnp.zeros(4, jnp.float32)
    assert srl_jax.moment(system32, z, z, z).dtype == jnp.float32
    assert srl_jax.force(system32, z, z, z).dtype == jnp.float32

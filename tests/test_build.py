"""The config becomes numbers once: one validation per public call, one build."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import PAPER

import srl_jax
from srl_jax.setup.config import Config


@pytest.fixture
def count_validations(monkeypatch):
    """The number of full Config validations since the fixture was set up."""
    calls = []
    real = Config.model_validate.__func__

    def counting(cls, *args, **kwargs):
        calls.append(1)
        return real(cls, *args, **kwargs)

    monkeypatch.setattr(Config, "model_validate", classmethod(counting))
    return calls


@pytest.fixture(scope="module")
def small():
    config = srl_jax.load_config(PAPER)
    return srl_jax.replace(
        config,
        {"planner.n_candidates": 64, "planner.n_steps": 20, "mass_sweep_percent_bm": [10.0]},
    )


def test_one_validation_per_simulate_study_and_sweep(small, count_validations):
    srl_jax.simulate(small, "2-1", dtype=jnp.float64)
    assert len(count_validations) == 1
    srl_jax.paper_study(small, progress=False, dtype=jnp.float64)
    assert len(count_validations) == 2
    axes = {"theta0_deg.1": {"low": -30, "high": 30}, "body_percentile": {"values": [5, 95]}}
    srl_jax.sweep(small, {"mode": "random", "episodes": 8, "axes": axes})
    assert len(count_validations) == 3
    # A config built without validation is still caught at the entry point.
    broken = Config.model_construct(**{**dict(small), "gravity_m_s2": (0.0, 0.0, 1e9)})
    with pytest.raises(srl_jax.ConfigError, match="built without validation"):
        srl_jax.simulate(broken, "2-1")


def test_build_is_build_planner_and_build_system(small):
    with jax.enable_x64(True):
        static, params, system = srl_jax.build(small, dtype=jnp.float64)
        static2, params2 = srl_jax.build_planner(small, dtype=jnp.float64)
        system2 = srl_jax.build_system(small, dtype=jnp.float64)
    assert static == static2
    leaves = jax.tree.leaves((params, system)), jax.tree.leaves((params2, system2))
    for a, b in zip(*leaves, strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))

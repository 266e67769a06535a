"""Test set-up: float64 available (tests that check float32 ask for it explicitly)."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; read when mujoco is imported

import jax  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

jax.config.update("jax_enable_x64", True)

settings.register_profile("ci", max_examples=25, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=25, deadline=None)
settings.load_profile("ci")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"


@pytest.fixture(scope="session")
def paper_config():
    import srl_jax

    return srl_jax.load_config(PAPER)


@pytest.fixture(scope="module")
def paper64(paper_config):
    """The paper's planner settings, system and limits in float64."""
    import jax.numpy as jnp

    import srl_jax

    static, params = srl_jax.build_planner(paper_config, dtype=jnp.float64)
    return static, srl_jax.build_system(paper_config, dtype=jnp.float64), params

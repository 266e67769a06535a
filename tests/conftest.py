"""Test set-up: float64 available (tests that check float32 ask for it explicitly), and the
hypothesis profiles."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; read when mujoco is imported

import jax  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402
from hypothesis.database import DirectoryBasedExampleDatabase  # noqa: E402

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]

# CI explores new examples every run (not the same derandomized 25); a failing example is
# saved in the database below and printed with its @reproduce_failure blob, and
# `pytest --hypothesis-seed N` replays a run. `--hypothesis-profile repro` draws the same
# examples every time; `dev` searches longer.
EXAMPLES = DirectoryBasedExampleDatabase(ROOT / ".hypothesis" / "examples")
settings.register_profile("ci", max_examples=25, deadline=None, database=EXAMPLES, print_blob=True)
settings.register_profile("repro", max_examples=25, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=200, deadline=None, database=EXAMPLES)
settings.load_profile("ci")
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


@pytest.fixture(scope="session")
def small_config(tmp_path_factory):
    """The paper system with 64 candidates and 40 steps (a sweep test runs in seconds): a path."""
    import yaml

    data = yaml.safe_load(PAPER.read_text())
    data["planner"].update(n_candidates=64, n_steps=40)
    path = tmp_path_factory.mktemp("cfg") / "small.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="session")
def small_paper(small_config):
    """:func:`small_config`, loaded."""
    import srl_jax

    return srl_jax.load_config(small_config)

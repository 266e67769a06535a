"""The corpus of bad inputs: every one gets its one-line error, the CLI exits 2."""

import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import srl_jax
from srl_jax import cli
from srl_jax.setup.config import ConfigError

CORPUS = sorted((Path(__file__).parent / "bad_inputs").glob("*.yaml"))


def _expected(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: "), path
    return first.removeprefix("# expect: ")


def test_the_corpus_is_large_enough():
    assert len(CORPUS) >= 40


@pytest.mark.parametrize("path", CORPUS, ids=[p.stem for p in CORPUS])
def test_bad_config_is_refused_with_its_message(path, capsys):
    with pytest.raises(ConfigError) as error:
        srl_jax.load_config(path)
    message = str(error.value)
    assert "\n" not in message and str(path) in message, message
    assert _expected(path) in message, message
    # The CLI: one line on stderr, exit code 2, nothing on stdout.
    assert cli.main(["simulate", "--config", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and _expected(path) in captured.err


def test_cli_subprocess_exit_code_and_no_traceback():
    path = next(p for p in CORPUS if "unsafe_python_tag" in p.name)
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "srl_jax.cli",
            "paper",
            "--config",
            str(path),
            "--out",
            "/nonexistent/never",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2
    assert "Traceback" not in run.stderr and run.stderr.count("\n") == 1


@pytest.mark.parametrize(
    ("kwargs", "expect"),
    [
        (dict(theta0=[0.0, 0.0], omega0=[0.0] * 3), r"theta0: shape \(2,\)"),
        (dict(theta0=[[0.0, 0.0, 0.0]], omega0=[0.0] * 3), r"theta0: shape \(1, 3\)"),
        (dict(theta0=["a", "b", "c"], omega0=[0.0] * 3), "theta0"),
        (dict(theta0=[0.0] * 3, omega0=[0.0, np.inf, 0.0]), "omega0: value .* must be finite"),
        (
            dict(theta0=[0.0, 0.0, 0.0], omega0=[0.0] * 3, theta_start=[0.0, 0.5, 0.0]),
            r"theta_start: .* outside the band",
        ),
        (
            dict(theta0=[0.0, 0.0, 0.0], omega0=[0.0] * 3, omega_start=[0.0, 2.0, 0.0]),
            r"omega_start: .* cannot stop inside the band",
        ),
        (dict(theta0=[0.0] * 3, omega0=[0.0] * 3, compensate="yes"), "compensate: value 'yes'"),
    ],
)
def test_bad_api_arrays(paper_config, kwargs, expect):
    with pytest.raises(ValueError, match=expect):
        srl_jax.simulate(paper_config, **kwargs)


def test_moment_rejects_mismatched_shapes(paper_config):
    system = srl_jax.build_system(paper_config)
    with pytest.raises(ValueError, match="theta: shape"):
        srl_jax.moment(system, jnp.zeros(3), jnp.zeros(4), jnp.zeros(4))
    with pytest.raises(TypeError, match="floating"):
        srl_jax.moment(system, jnp.zeros(4, jnp.int32), jnp.zeros(4), jnp.zeros(4))


def test_reliability_doc_lists_the_corpus():
    doc = (Path(__file__).parents[1] / "docs" / "reliability.md").read_text()
    missing = [
        p.name for p in CORPUS if f"| `{p.name}` | {_expected(p)}" not in doc.replace("\\|", "|")
    ]
    assert not missing, f"docs/reliability.md does not list {missing}"
    assert f"| {len(CORPUS)} bad configs |" in doc  # the table's count of the corpus

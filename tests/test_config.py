"""Config loading: the paper's numbers, and one clear line for every bad input."""

import copy
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml
from conftest import PAPER, ROOT

import srl_jax
from srl_jax.setup.config import ConfigError


def test_paper_config_gives_the_spec_system(paper_config):
    system = srl_jax.build_system(paper_config)
    np.testing.assert_allclose(
        np.asarray(system.pivot),
        [
            [-0.13, -0.2075, 0.209],
            [-0.13, 0.2075, 0.209],
            [-0.13, -0.172, -0.169],
            [-0.13, 0.172, -0.169],
        ],
        atol=1e-6,
    )
    np.testing.assert_allclose(np.asarray(system.mass), 8.46, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(system.com_distance), 0.4055, rtol=1e-6)
    static, params = srl_jax.build_planner(paper_config)
    assert (static.n_candidates, static.horizon, static.n_steps) == (3000, 1, 250)
    assert static.compensating == (0, 2, 3) and static.disturbing == 1
    assert float(params.alpha_max) == pytest.approx(np.radians(20.0))
    assert float(params.delta_max) == pytest.approx(np.radians(20.0))
    assert 2 * float(params.disturbance_target) / float(params.disturbance_duration) ** 2 == (
        pytest.approx(0.5027, abs=1e-4)
    )
    assert hash(static) == hash(srl_jax.build_planner(paper_config)[0])


def test_another_percentile_is_a_one_line_change(tmp_path):
    text = PAPER.read_text().replace("percentile: 50", "percentile: 95")
    (tmp_path / "p95.yaml").write_text(text)
    system = srl_jax.build_system(srl_jax.load_config(tmp_path / "p95.yaml"))
    np.testing.assert_allclose(np.asarray(system.mass), 11.06950, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(system.com_distance), 0.443, rtol=1e-6)
    # T10 = round(0.70 x 1.870, 0.01) = 1.31 m; shoulders at 1.546 m, breadth 0.447 m.
    np.testing.assert_allclose(np.asarray(system.pivot[0]), [-0.13, -0.2235, 0.236], atol=1e-6)


def _paper_data():
    return yaml.safe_load(PAPER.read_text())


def _mutate(path, value):
    data = _paper_data()
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


_DELETE = object()

BAD = [
    # (what, mutation path, value, text the one-line message must contain)
    ("missing field", ("disturbance",), _DELETE, "disturbance: missing"),
    ("misspelt field", ("planner", "n_candidate"), 10, "planner.n_candidate: unknown field"),
    ("wrong type", ("planner", "n_candidates"), "many", "planner.n_candidates: value 'many'"),
    (
        "negative mass",
        ("limbs", 0, "mass_percent_bm"),
        -3,
        "limbs[0].mass_percent_bm: -3 %BM is outside",
    ),
    ("non-unit axis", ("limbs", 1, "axis"), [0, 2, 0], "limbs[1].axis: value [0, 2, 0]"),
    ("non-orthogonal", ("limbs", 2, "zero_direction"), [0, 1, 0], "must be orthogonal"),
    ("delta <= 0", ("planner", "delta_max_deg"), 0, "planner.delta_max_deg: 0 deg is outside"),
    ("N < 2", ("planner", "n_candidates"), 1, "planner.n_candidates: value 1"),
    ("NaN", ("planner", "alpha_max_deg_s2"), float("nan"), "planner.alpha_max_deg_s2: value nan"),
    ("infinity", ("gravity_m_s2",), [0, 0, float("-inf")], "gravity_m_s2[2]: value -inf"),
    (
        "wrong case size",
        ("cases", "1-1", "theta0_deg"),
        [0, 0],
        "cases.1-1.theta0_deg [0.0, 0.0] has 2",
    ),
    ("unknown disturber", ("disturbance", "limb"), "9", "disturbance.limb '9' is not a limb"),
]


@pytest.mark.parametrize(("what", "path", "value", "expect"), BAD, ids=[b[0] for b in BAD])
def test_bad_config_gets_one_clear_line(tmp_path, what, path, value, expect):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_mutate(path, value)))
    with pytest.raises(ConfigError) as error:
        srl_jax.load_config(bad)
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith(str(bad)), message
    assert expect in message, message
    assert "allowed" in message or "missing" in message or "unknown field" in message, message


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ("- a\n- b\n", "must be a mapping"),
        ("a: [1,\n", "not valid (safe) YAML"),
        ("!!python/object/apply:os.system ['true']\n", "not valid (safe) YAML"),
    ],
)
def test_not_a_config(tmp_path, text, expect):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(expect)):
        srl_jax.load_config(bad)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot be read"):
        srl_jax.load_config(tmp_path / "nope.yaml")


def test_bad_api_arrays(paper_config):
    with pytest.raises(ValueError, match=r"theta0: shape \(2,\)"):
        srl_jax.simulate(paper_config, theta0=[0.0, 0.0], omega0=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="omega0: value .* must be finite"):
        srl_jax.simulate(paper_config, theta0=[0.0] * 3, omega0=[0.0, float("nan"), 0.0])
    with pytest.raises(ValueError, match="case '9-9' is not in"):
        srl_jax.simulate(paper_config, "9-9")


def test_cli_bad_config_prints_one_line_and_exits_2(tmp_path):
    data = copy.deepcopy(_paper_data())
    data["limbs"][0]["mass_percent_bm"] = -1
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    run = subprocess.run(
        [sys.executable, "-m", "srl_jax.cli", "paper", "--config", str(bad), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "limbs[0].mass_percent_bm" in lines[0], run.stderr
    assert "Traceback" not in run.stderr
    assert not out.exists()


def test_the_plan_section_reaches_the_planner():
    # Every field of planner.plan is a field of the static planner settings, as given.
    config = srl_jax.load_config(ROOT / "configs" / "recommended.yaml")
    given = {
        "planner.plan.knot_period_s": 0.05,
        "planner.plan.interpolation": "linear",
        "planner.plan.probe_fraction": 0.25,
        "planner.plan.peak_guard": False,
        "planner.plan.peak_ratchet": False,
        "planner.plan.first_steps": 30,
        "planner.plan.first_solver": "lbfgs",
        "planner.plan.first_polish": 20,
        "planner.plan.first_linesearch": "backtracking",
    }
    static, _ = srl_jax.build_planner(srl_jax.replace(config, given))
    assert (static.knot_periods, static.interpolation, static.probe_fraction) == (5, "linear", 0.25)
    assert (static.peak_guard, static.peak_ratchet) == (False, False)
    assert (static.first_steps, static.first_solver, static.first_polish) == (30, "lbfgs", 20)
    assert static.first_linesearch == "backtracking"
    default = srl_jax.build_planner(config)[0]
    assert (default.first_solver, default.first_polish) == ("adam", 0)
    assert default.first_linesearch == "zoom"

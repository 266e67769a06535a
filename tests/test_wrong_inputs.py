"""Input that parses but is wrong: units mistaken, bypassed validation, API misuse, options.

Every case gets a one-line error naming the argument (API: InputError, a ValueError, or
InputTypeError, a TypeError; CLI: exit 2, one line on stderr) and loses nothing already
written. The config-file cases are in tests/bad_inputs/ (test_bad_inputs.py).
"""

import json
import re
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml
from conftest import PAPER

import srl_jax
from srl_jax import cli
from srl_jax.core.checks import InputError, InputTypeError, SuspiciousValueWarning, prng_key
from srl_jax.setup.config import ConfigError, PlannerSettings


@pytest.fixture(scope="module")
def small(paper_config):
    return srl_jax.replace(paper_config, {"planner.n_candidates": 64, "planner.n_steps": 40})


# --- units ---------------------------------------------------------------------------------


@pytest.mark.parametrize("entry", ["simulate", "optimum"])
def test_degrees_given_to_the_api_are_refused(paper_config, entry):
    with pytest.raises(InputError) as error:
        getattr(srl_jax, entry)(paper_config, theta0=[40, -70, -20], omega0=[0.17, -0.17, 0.35])
    assert str(error.value) == (
        "theta0: 40 rad is outside the allowed [-pi, pi] rad; the API takes radians "
        "(degrees belong in a config)"
    )
    with pytest.raises(InputError, match=r"omega0: 10 rad/s is outside the allowed \[-2 pi"):
        getattr(srl_jax, entry)(paper_config, theta0=[0.7, -1.2, -0.3], omega0=[10, -10, 20])


def test_legal_but_suspicious_values_warn_once(paper_config):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        for _ in range(3):
            srl_jax.replace(paper_config, {"limbs.1.mass_percent_bm": 0.8})
    messages = [str(w.message) for w in caught if w.category is SuspiciousValueWarning]
    assert messages == [
        "limbs[0].mass_percent_bm: 0.8 %BM: a limb under 1 % of body mass; was a fraction "
        "given for a percent?"
    ]


def test_a_receding_plan_given_to_the_held_planner_warns_field_by_field(paper_config):
    # planner.plan is the receding planners' (rh_*): the held planner ignores it, so each
    # field set away from its default says so (the fields it would refuse, such as
    # first_steps and peak_guard, are refused as before); a receding planner's do not warn.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        srl_jax.replace(
            paper_config,
            {"planner.plan.probe_fraction": 0.5, "planner.plan.interpolation": "cubic"},
        )
        srl_jax.replace(
            paper_config,
            {"planner.kind": "rh_hybrid", "planner.n_candidates": 8,
             "planner.plan.probe_fraction": 0.5},
        )  # fmt: skip
    messages = [str(w.message) for w in caught if w.category is SuspiciousValueWarning]
    ignored = "is ignored by planner.kind 'held' (it holds one acceleration over "
    assert messages == [
        f"planner.plan.interpolation: value 'cubic' {ignored}planner.horizon periods); the "
        "receding planners (rh_*) use it",
        f"planner.plan.probe_fraction: value 0.5 {ignored}planner.horizon periods); the "
        "receding planners (rh_*) use it",
    ]


# --- one validated way to change a config ---------------------------------------------------


def test_replace_changes_fields_by_path_and_name(paper_config):
    new = srl_jax.replace(
        paper_config,
        {"planner.horizon": 5, "limbs.2.mass_percent_bm": 12, "cases.2-1.theta0_deg": [0, 0, 0]},
    )
    assert new.planner.horizon == 5 and new.limbs[1].mass_percent_bm == 12
    assert new.cases["2-1"].theta0_deg == (0, 0, 0)
    assert new.limbs[0] == paper_config.limbs[0] and paper_config.planner.horizon == 1
    assert paper_config.replace(mass_sweep_percent_bm=(5.0,)).mass_sweep_percent_bm == (5.0,)


@pytest.mark.parametrize(
    ("updates", "expect"),
    [
        ({"limbs.2.mass_percent_bm": -10}, "limbs[1].mass_percent_bm: -10 %BM is outside"),
        ({"planner.horizn": 5}, "planner.horizn: unknown field (misspelt?)"),
        ({"limbs.9.mass_kg": 3}, "limbs.9: no item named '9'; allowed: ['1', '2', '3', '4']"),
        ({"planner.n_candidates.x": 3}, "planner.n_candidates.x: planner.n_candidates is a value"),
    ],
)
def test_replace_validates(paper_config, updates, expect):
    with pytest.raises(ConfigError) as error:
        srl_jax.replace(paper_config, updates)
    assert expect in str(error.value) and "\n" not in str(error.value)


def test_model_copy_validates(paper_config):
    # The pattern notebooks used: pydantic's model_copy skips validation; ours does not.
    with pytest.raises(ConfigError, match="mass_percent_bm: -10 %BM is outside"):
        paper_config.limbs[0].model_copy(update={"mass_percent_bm": -10})
    with pytest.raises(ConfigError, match="n_candidates: value 1 is not allowed"):
        paper_config.planner.model_copy(update={"n_candidates": 1})
    limbs = (paper_config.limbs[0].model_copy(update={"mass_percent_bm": 12}),)
    limbs += paper_config.limbs[1:]
    assert paper_config.model_copy(update={"limbs": limbs}).limbs[0].mass_percent_bm == 12


def test_a_config_built_without_validation_fails_where_it_is_used(paper_config):
    planner = PlannerSettings.model_construct(**{**dict(paper_config.planner), "n_steps": -3})
    bad = srl_jax.Config.model_construct(**{**dict(paper_config), "planner": planner})
    for use in (srl_jax.build_system, srl_jax.build_planner, lambda c: srl_jax.simulate(c, "2-1")):
        with pytest.raises(ConfigError, match=r"planner.n_steps: value -3 .* srl_jax.replace"):
            use(bad)


# --- the API ----------------------------------------------------------------------------------


def test_simulate_needs_a_case_or_a_whole_state(paper_config):
    with pytest.raises(InputError, match=r"^theta0 and omega0: missing: give a case \(one of"):
        srl_jax.simulate(paper_config)
    with pytest.raises(InputError, match="^omega0: missing"):
        srl_jax.simulate(paper_config, theta0=[0.0, 0.0, 0.0])
    with pytest.raises(InputTypeError, match=r"^case: \[0.0, 0.0, 0.0\] is not allowed"):
        srl_jax.simulate(paper_config, [0.0, 0.0, 0.0])


def test_simulate_takes_a_path(small, tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(small.model_dump(exclude={"source"})))
    a, b = srl_jax.simulate(str(path), "2-1"), srl_jax.simulate(small, "2-1")
    np.testing.assert_array_equal(np.asarray(a.moment_norm), np.asarray(b.moment_norm))
    with pytest.raises(InputTypeError, match="^config: System is not allowed"):
        srl_jax.simulate(srl_jax.build_system(small), "2-1")


@pytest.mark.parametrize(
    ("seed", "error", "expect"),
    [
        (1.5, InputTypeError, r"seed: 1.5 \(float\) is not allowed; allowed: an integer"),
        (True, InputTypeError, r"seed: True \(bool\) is not allowed"),
        (-1, InputError, r"seed: -1 is outside \[0, 2\^64\)"),
        (2**64, InputError, r"is outside \[0, 2\^64\)"),
    ],
)
def test_bad_seeds(small, seed, error, expect):
    with pytest.raises(error, match=expect):
        srl_jax.simulate(small, "2-1", seed=seed)


def test_large_seeds_do_not_alias_small_ones():
    with jax.enable_x64(False):
        keys = [jax.random.key_data(prng_key(s)) for s in (0, 2**32, 2**33, 2**32 + 1, 1)]
    assert len({tuple(np.asarray(k).tolist()) for k in keys}) == 5
    np.testing.assert_array_equal(
        jax.random.key_data(prng_key(7)), jax.random.key_data(jax.random.key(7))
    )


@pytest.mark.parametrize("dtype", [jnp.bfloat16, jnp.float16, jnp.int32])
def test_dtypes_that_cannot_hold_the_band_are_refused(small, dtype):
    with pytest.raises(InputError, match=f"^dtype: {jnp.dtype(dtype).name} is not allowed"):
        srl_jax.simulate(small, "2-1", dtype=dtype)


def test_float64_without_x64_is_refused(small):
    with jax.enable_x64(False):
        with pytest.raises(InputError, match="dtype: float64 needs 64-bit JAX"):
            srl_jax.simulate(small, "2-1", dtype=jnp.float64)


def test_moment_takes_lists(paper_config):
    system = srl_jax.build_system(paper_config, dtype=jnp.float64)
    state = [[0.1, 0.2, 0.3, 0.4], [0.0, 0.1, 0.0, 0.0], [0.0, 0.0, 0.2, 0.0]]
    got = srl_jax.moment(system, *state)
    want = srl_jax.moment(system, *(jnp.asarray(x, jnp.float64) for x in state))
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    with pytest.raises(InputTypeError, match="^theta: \\['a'"):
        srl_jax.moment(system, ["a", "b", "c", "d"], *state[1:])
    with pytest.raises(InputTypeError, match="^system: list is not allowed"):
        srl_jax.moment([1.0], *state)


@pytest.fixture(scope="module")
def step_inputs(paper64):
    static, system, params = paper64
    state = srl_jax.init_layer(jax.random.key(0), 3, jnp.float64, config=static, params=params)
    zeros = jnp.zeros((static.horizon + 1, 4), jnp.float64)
    nominal = srl_jax.Nominal(zeros, zeros, zeros)
    return static, system, params, state, nominal


def test_layer_step_checks_shapes_at_trace_time(step_inputs):
    static, system, params, state, nominal = step_inputs
    z3 = jnp.zeros(3, jnp.float64)
    with pytest.raises(InputError, match=r"^layer_step: theta: shape \(4,\) is not allowed"):
        srl_jax.layer_step(static, system, params, state, jnp.zeros(4), z3, nominal)
    short = srl_jax.Nominal(*(jnp.zeros((5, 4)) for _ in range(3)))
    with pytest.raises(InputError, match=r"nominal.theta: shape \(5, 4\) .* expected \(2, 4\)"):
        srl_jax.layer_step(static, system, params, state, z3, z3, short)
    bad_state = state._replace(previous=jnp.zeros(2))
    with pytest.raises(InputError, match=r"state.previous: shape \(2,\)"):
        srl_jax.layer_step(static, system, params, bad_state, z3, z3, nominal)
    with pytest.raises(InputTypeError, match="nominal: tuple is not allowed"):
        srl_jax.layer_step(static, system, params, state, z3, z3, tuple(nominal))


def test_a_guarded_step_without_the_peak_is_refused():
    # plan.peak_guard needs the uncompensated episode's peak, which only the rollout
    # computes: a caller stepping the layer itself must pass it (else the guard is silently
    # off, as benchmarks/planners.py's latency steps once were).
    from srl_jax.app.experiments import scenario_of
    from srl_jax.control.rollout import paper_nominal, uncompensated_peak

    config = srl_jax.load_config(Path(PAPER).parent / "recommended.yaml")
    static, params = srl_jax.build_planner(config, dtype=jnp.float64)
    system = srl_jax.build_system(config, dtype=jnp.float64)
    assert static.peak_guard
    state = srl_jax.init_layer(jax.random.key(0), 3, jnp.float64, config=static, params=params)
    scenario = scenario_of(config, "2-1", dtype=jnp.float64)
    rows = jnp.arange(static.horizon + 1, dtype=jnp.float64) * params.dt
    nominal = paper_nominal(static, params, scenario, rows)
    theta, omega = scenario.theta0, scenario.omega0  # the compensating limbs' start
    with pytest.raises(InputError, match=r"^peak: value None is not allowed with plan.peak_guard"):
        srl_jax.layer_step(static, system, params, state, theta, omega, nominal)
    peak = uncompensated_peak(static, system, params, scenario)
    step = jax.jit(lambda *x: srl_jax.layer_step(static, system, params, *x, peak=peak)[0])
    alpha = step(state, theta, omega, nominal)
    assert np.all(np.isfinite(np.asarray(alpha)))


def test_layer_step_never_returns_a_non_finite_acceleration(step_inputs):
    static, system, params, state, nominal = step_inputs
    theta = jnp.asarray([0.1, 0.0, -0.1])
    nominal = nominal._replace(alpha=nominal.alpha.at[:, 0].set(0.05))
    step = jax.jit(srl_jax.layer_step, static_argnums=0)  # (op by op: 170 small kernels)
    for omega in ([jnp.nan, 0.0, 0.0], [0.0, jnp.inf, 0.0]):
        alpha, new, info = step(static, system, params, state, theta, jnp.asarray(omega), nominal)
        np.testing.assert_array_equal(np.asarray(alpha), [0.05, 0.0, 0.0])  # the nominal
        assert bool(info.invalid) and not bool(info.active)
        np.testing.assert_array_equal(np.asarray(new.previous), np.asarray(state.previous))
    alpha, _, info = step(static, system, params, state, theta, theta, nominal)
    assert not bool(info.invalid) and bool(jnp.all(jnp.isfinite(alpha)))


def test_nominal_window_checks_k_and_horizon():
    rows = jnp.zeros((10, 4))
    nominal = srl_jax.Nominal(rows, rows, rows)
    with pytest.raises(InputError, match=r"^nominal_window: k: 10000 is outside \[0, 9\]"):
        srl_jax.nominal_window(nominal, 10000, 1, 0.01)
    with pytest.raises(InputError, match="horizon: 0 is not allowed"):
        srl_jax.nominal_window(nominal, 0, 0, 0.01)
    assert srl_jax.nominal_window(nominal, 9, 3, 0.01).theta.shape == (4, 4)


# --- the command line -----------------------------------------------------------------------


def _small_sweep(tmp_path, small):
    config = tmp_path / "small.yaml"
    config.write_text(yaml.safe_dump(small.model_dump(exclude={"source"})))
    spec = dict(config=str(config), mode="random", episodes=8, seed=1, chunk_size=4, batch=4)
    spec["axes"] = {"theta0_deg.1": {"low": -20, "high": 20}}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _one_line(capsys, expect):
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1, captured.err
    assert re.search(expect, captured.err), captured.err
    return captured


@pytest.mark.parametrize(
    ("option", "expect"),
    [
        (["--chunk-size", "0"], "--chunk-size: value 0 is not allowed; allowed: >= 1"),
        (["--batch", "-3"], "--batch: value -3 is not allowed; allowed: >= 1"),
        (["--batch", "x"], "--batch: value 'x' is not allowed"),
    ],
)
def test_sweep_options_are_checked_first(tmp_path, small, capsys, option, expect):
    spec = _small_sweep(tmp_path, small)
    with pytest.raises(SystemExit) as code:
        cli.main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--quiet", *option])
    assert code.value.code == 2
    _one_line(capsys, re.escape(expect))
    assert not (tmp_path / "out").exists()


def test_sweep_resume_rules(tmp_path, small, capsys):
    spec, out = _small_sweep(tmp_path, small), tmp_path / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 0
    first = json.loads((out / "sweep.json").read_text())
    capsys.readouterr()
    # Another chunk size resumes with the folder's (the results do not depend on it).
    with pytest.warns(UserWarning, match=re.escape("the folder's chunk size 4 (asked 2)")):
        assert (
            cli.main(["sweep", str(spec), "--out", str(out), "--quiet", "--chunk-size", "2"]) == 0
        )
    capsys.readouterr()
    assert sorted(p.name for p in (out / "chunks").iterdir()) == [
        "chunk_000000.nc",
        "chunk_000001.nc",
    ]
    # Another batch or precision would mix chunks: refused, with the reason, exit 2.
    assert cli.main(["sweep", str(spec), "--out", str(out), "--quiet", "--batch", "8"]) == 2
    _one_line(capsys, r"was run with batch 4, not 8 .*allowed: --batch 4 to resume")
    assert cli.main(["sweep", str(spec), "--out", str(out), "--precision", "float64"]) == 2
    _one_line(capsys, r"was run in float32, not float64; allowed: --precision float32")
    assert json.loads((out / "sweep.json").read_text()) == first


def test_ctrl_c_during_a_sweep_says_how_far_it_got(tmp_path, small, capsys, monkeypatch):
    import srl_jax.app.sweeps as sweeps

    spec, out = _small_sweep(tmp_path, small), tmp_path / "out"
    real, calls = sweeps._chunk_results, []

    def interrupt_second_chunk(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(sweeps, "_chunk_results", interrupt_second_chunk)
    assert cli.main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 130
    _one_line(capsys, r"interrupted: 1 of 2 chunks are written in .*run the same command again")
    monkeypatch.setattr(sweeps, "_chunk_results", real)
    assert cli.main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 0


@pytest.mark.parametrize("command", ["paper", "render"])
def test_output_paths_are_checked_before_any_work(tmp_path, capsys, command, monkeypatch):
    import srl_jax.app.experiments as experiments

    monkeypatch.setattr(experiments, "paper_study", lambda *a, **k: pytest.fail("ran"))
    target = tmp_path / "a_file"
    target.write_text("keep me")
    assert cli.main([command, "--config", str(PAPER), "--out", str(target)]) == 2
    _one_line(capsys, r"--out .*a_file: is a file; allowed: a folder")
    assert target.read_text() == "keep me"


def test_exit_codes_input_2_failure_1(tmp_path, capsys, monkeypatch):
    import srl_jax.app.experiments as experiments

    assert cli.main(["simulate", "--config", str(PAPER), "--case", "9-9"]) == 2
    _one_line(capsys, r"^srl-jax: error: case '9-9' is not in")
    assert cli.main(["simulate", "--config", str(PAPER), "--seed", "-1"]) == 2
    _one_line(capsys, r"seed: -1 is outside")

    def fail(*args, **kwargs):
        raise RuntimeError("the device ran out of memory")

    monkeypatch.setattr(experiments, "simulate", fail)
    assert cli.main(["simulate", "--config", str(PAPER)]) == 1
    _one_line(capsys, r"^srl-jax: error: RuntimeError: the device ran out of memory")


def test_peak_guard_needs_a_receding_planner_and_no_objective(paper_config):
    held = "peak_guard: value True is not allowed with planner.kind 'held'; allowed: a receding"
    with pytest.raises(srl_jax.ConfigError, match=held):
        srl_jax.replace(paper_config, {"planner.plan.peak_guard": True})
    balance = srl_jax.load_config(Path(__file__).parents[1] / "configs" / "balance.yaml")
    with pytest.raises(srl_jax.ConfigError, match="peak_guard: value True .* with an objective"):
        srl_jax.replace(balance, {"planner.plan.peak_guard": True})


def test_a_bad_objective_term_is_one_error(paper_config):
    # The bad item's own error, not also "too short after validation" for the list.
    with pytest.raises(srl_jax.ConfigError) as caught:
        srl_jax.replace(paper_config, {"objective": {"terms": [{"kind": "nope"}]}})
    assert "objective.terms[0].kind: value 'nope' is not allowed" in str(caught.value)
    assert "after validation" not in str(caught.value)

"""Results a researcher uses directly: a subset of compensating limbs, labelled datasets,
figures of one episode and of sweeps, the optimum's progress (issue 15)."""

import json

import jax.numpy as jnp
import numpy as np
import pytest
import yaml
from conftest import PAPER
from helpers import spec_moment

import srl_jax
from srl_jax.app.sweep_inputs import episode_keys
from srl_jax.app.sweep_spec import load_sweep
from srl_jax.app.sweeps import run_sweep, sweep
from srl_jax.io.figures import quantity_label

# --- a subset of compensating limbs --------------------------------------------------


def test_compensating_field_is_validated(paper_config):
    two = srl_jax.replace(paper_config, compensating=["4", "1"])
    assert two.compensating_limbs == (0, 3) and two.passive_limbs == (2,)
    assert two.moving_limbs == paper_config.compensating_limbs == (0, 2, 3)
    for bad, why in ((["2"], "'2'"), (["1", "1"], "distinct"), ([], "one or more"), (["9"], "9")):
        with pytest.raises(srl_jax.ConfigError, match="compensating") as error:
            srl_jax.replace(paper_config, compensating=bad)
        assert why in str(error.value) and "['1', '3', '4']" in str(error.value)
    with pytest.raises(srl_jax.InputTypeError, match="compensating"):
        srl_jax.simulate(paper_config, "2-1", compensating="13")


def test_passive_limbs_keep_their_nominal(small_paper):
    sub = srl_jax.simulate(small_paper, "2-1", compensating=["1", "3"])
    same = srl_jax.simulate(srl_jax.replace(small_paper, compensating=["1", "3"]), "2-1")
    off = srl_jax.simulate(small_paper, "2-2")
    for field in ("theta", "alpha", "moment_norm"):
        assert np.array_equal(np.asarray(getattr(sub, field)), np.asarray(getattr(same, field)))
    theta, nominal = np.asarray(sub.theta), np.asarray(sub.theta_nominal)
    assert np.array_equal(theta[:, 3], nominal[:, 3])  # limb #4 passive: exactly nominal
    np.testing.assert_allclose(theta[:, 3], np.asarray(off.theta)[:, 3], atol=1e-6)
    assert np.abs(theta[:, [0, 2]] - nominal[:, [0, 2]]).max() > np.radians(1.0)  # they move
    assert np.abs(theta - nominal).max() <= np.radians(20.0) + 1e-6
    assert list(np.asarray(sub.compensating)) == [True, False, True, False]
    # The series is the physics of its own state (SPEC formulas in NumPy, no srl_jax code).
    system = srl_jax.build_system(small_paper)
    args = [np.asarray(x, float) for x in system[:-1]] + [np.asarray(system.gravity, float)]
    k = 31
    want = spec_moment(*args, *(np.asarray(x, float)[k] for x in (sub.theta, sub.omega, sub.alpha)))
    np.testing.assert_allclose(np.asarray(sub.moment)[k], want, rtol=1e-4, atol=1e-3)
    # With every moving limb named, it is the default planner, to the bit.
    full = srl_jax.simulate(small_paper, "2-1", compensating=["1", "3", "4"])
    assert np.array_equal(
        np.asarray(full.moment_norm), np.asarray(srl_jax.simulate(small_paper, "2-1").moment_norm)
    )
    assert float(sub.moment_norm.mean()) < float(off.moment_norm.mean())


def test_uncompensated_twin_is_in_the_result(small_paper):
    on, off = srl_jax.simulate(small_paper, "2-1"), srl_jax.simulate(small_paper, "2-2")
    np.testing.assert_allclose(
        np.asarray(on.moment_norm_off), np.asarray(off.moment_norm), rtol=1e-5
    )
    # compensate= given with a case overrides the case's (it was ignored before): case
    # 2-1 uncompensated is case 2-2, and 2-2 compensated is 2-1.
    for case, flag, twin in (("2-1", False, off), ("2-2", True, on)):
        again = srl_jax.simulate(small_paper, case, compensate=flag)
        assert np.array_equal(np.asarray(again.moment_norm), np.asarray(twin.moment_norm))
    assert not np.array_equal(np.asarray(on.moment_norm), np.asarray(off.moment_norm))
    # Started off its nominal: the twin drifts with the same start (dev0 + v0 t).
    kw = dict(theta0=[0.5, -1.0, -0.3], omega0=[0.1, -0.1, 0.3], theta_start=[0.6, -1.0, -0.3])
    on, off = (
        srl_jax.simulate(small_paper, **kw),
        srl_jax.simulate(small_paper, **kw, compensate=False),
    )
    np.testing.assert_allclose(
        np.asarray(on.moment_norm_off), np.asarray(off.moment_norm), rtol=1e-5
    )
    best = srl_jax.optimum(small_paper.replace({"planner.n_steps": 20}), "2-1")
    assert (
        best.moment_norm_off.shape == (20,)
        and best.moment_norm.mean() < best.moment_norm_off.mean()
    )


def test_a_passive_limb_cannot_start_off_its_nominal(small_paper):
    two = srl_jax.replace(small_paper, compensating=["1", "3"])
    with pytest.raises(srl_jax.InputError, match=r"limbs \['4'\] do not compensate"):
        srl_jax.simulate(two, theta0=[0.0, 0.0, 0.0], omega0=[0.0] * 3, theta_start=[0, 0, 0.1])
    srl_jax.simulate(two, theta0=[0.0, 0.0, 0.0], omega0=[0.0] * 3, theta_start=[0.1, 0, 0])


def test_cli_compensating(capsys):
    from srl_jax.cli import main

    assert main(["simulate", "--config", str(PAPER), "--case", "2-1", "--compensating", "1,3"]) == 0
    # The printed max is the API's for the same limbs (float64, the CLI's default), not a
    # typed figure: a sampled planner's max is not the same to the last digit on every CPU.
    line = capsys.readouterr().out
    config = srl_jax.load_config(PAPER)
    want = srl_jax.simulate(config, "2-1", compensating=["1", "3"], dtype=jnp.float64)
    assert f"limbs 1+3 compensating: max |M| {float(want.moment_norm.max()):.3f} N m" in line
    with pytest.raises(SystemExit) as stop:
        main(["simulate", "--compensating", "1,,3"])
    assert stop.value.code == 2 and "limb names separated by commas" in capsys.readouterr().err
    assert main(["simulate", "--config", str(PAPER), "--compensating", "2"]) == 2
    assert "the disturbing limb '2'" in capsys.readouterr().err


@pytest.mark.slow
def test_sweep_axis_of_compensating_limbs(small_paper, tmp_path):
    spec = dict(
        mode="random",
        episodes=10,
        seed=3,
        chunk_size=4,
        batch=2,
        base_case="2-1",
        axes={
            "compensating": {"values": [["1", "3"], ["1", "3", "4"], ["4"]]},
            "theta0_deg.1": {"low": -40, "high": 40},
        },
    )
    ds = sweep(small_paper, spec)
    assert set(ds.compensating.values) == {"1+3", "1+3+4", "4"}
    for i in range(10):
        row = ds.isel(episode=i)
        names = str(row.compensating.values).split("+")
        theta0 = np.radians([float(row.theta0_deg_1), -70.0, -20.0])
        on = srl_jax.simulate(
            small_paper,
            theta0=theta0,
            omega0=np.radians([10.0, -10.0, 20.0]),
            key=episode_keys(3, 0, i),
            compensating=names,
        )
        np.testing.assert_allclose(float(row.max_moment_nm), float(on.moment_norm.max()), rtol=1e-9)
        np.testing.assert_allclose(
            float(row.mean_moment_off_nm), float(on.moment_norm_off.mean()), rtol=1e-5
        )
    # Chunked to files and merged: the same rows, the labels kept.
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump({**spec, "config": small_paper.source}))
    loaded, config = load_sweep(path)
    merged = srl_jax.open_results(
        run_sweep(loaded, config, tmp_path / "out", progress=False).parent
    )
    assert list(merged.compensating.values) == list(ds.compensating.values)
    assert np.array_equal(merged.max_moment_nm.values, ds.max_moment_nm.values)
    with pytest.raises(srl_jax.ConfigError, match="axes.compensating: value \\['2'\\]"):
        sweep(small_paper, {**spec, "axes": {"compensating": {"values": [["2"]]}}})
    with pytest.raises(srl_jax.ConfigError, match="axes.compensating: values"):
        sweep(small_paper, {**spec, "axes": {"compensating": {"low": 0, "high": 1}}})
    with pytest.raises(srl_jax.ConfigError, match="axes.seed: .*lists of limb names"):
        sweep(small_paper, {**spec, "axes": {"seed": {"values": [["1"]]}}})


# --- labelled results ----------------------------------------------------------------


def test_result_to_xarray(small_paper, tmp_path):
    result = srl_jax.simulate(small_paper, "2-1", compensating=["1", "3"])
    ds = result.to_xarray(small_paper)
    assert dict(ds.sizes) == {"step": 40, "limb": 4, "axis": 3}
    assert list(ds.limb.values) == ["1", "2", "3", "4"]
    assert list(ds.role.values) == ["compensating", "disturbing", "compensating", "passive"]
    np.testing.assert_allclose(ds.t.values, np.arange(40) * 0.01, atol=1e-6)
    # Every variable's values and units, against this table (not the module's own).
    deg = 180.0 / np.pi
    expected = {
        "moment_norm": (1.0, "N m"),
        "moment_norm_off": (1.0, "N m"),
        "moment": (1.0, "N m"),
        "theta": (deg, "deg"),
        "theta_nominal": (deg, "deg"),
        "omega": (deg, "deg/s"),
        "alpha": (deg, "deg/s^2"),
        "cost": (1.0, "N m"),
        "n_feasible": (1.0, "1"),
        "active": (1.0, "1"),
        "fallback": (1.0, "1"),
        "compensating": (1.0, "1"),
    }
    assert set(ds.data_vars) == set(expected)
    for name, (factor, units) in expected.items():
        want = np.asarray(getattr(result, name), dtype=float) * factor
        np.testing.assert_allclose(ds[name].values.astype(float), want, rtol=1e-6, err_msg=name)
        assert ds[name].attrs["units"] == units, name
    assert np.ptp(ds.omega.values) > 0 and np.ptp(ds.alpha.values) > 0  # not constant
    assert ds.moment_norm.attrs == {"units": "N m", "long_name": "|M| about T10"}
    assert all("units" in ds[v].attrs and "long_name" in ds[v].attrs for v in ds.data_vars)
    assert ds.attrs["delta_max_deg"] == 20.0
    ds.to_netcdf(tmp_path / "one.nc", engine="h5netcdf")
    back = srl_jax.open_results(tmp_path / "one.nc")
    assert np.array_equal(back.moment_norm.values, ds.moment_norm.values)
    assert list(back.role.values) == list(ds.role.values)
    bare = result.to_xarray()
    assert list(bare.limb.values) == ["0", "1", "2", "3"] and "role" not in bare.coords


def test_study_and_sweep_open_the_same_way(small_paper, tmp_path):
    study = srl_jax.paper_study(
        srl_jax.replace(small_paper, mass_sweep_percent_bm=[5, 10]), progress=False
    )
    ds = srl_jax.study_dataset(study, small_paper)
    assert dict(ds.sizes) == {"mass_percent_bm": 2, "case": 4, "step": 40, "limb": 4, "axis": 3}
    one = study["results"][10.0]["2-1"].to_xarray(small_paper)
    assert np.array_equal(ds.theta.sel(mass_percent_bm=10.0, case="2-1").values, one.theta.values)
    assert ds.theta.attrs == one.theta.attrs and ds.mass_percent_bm.attrs["units"] == "%BM"
    from srl_jax.io.report import write_paper_outputs

    write_paper_outputs(study, small_paper, tmp_path / "paper")
    assert np.array_equal(
        srl_jax.open_results(tmp_path / "paper").moment_norm.values, ds.moment_norm.values
    )
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "sweep.json").write_text(json.dumps({"n_episodes": 8}))
    with pytest.raises(srl_jax.InputError, match="a sweep of 8 episodes not finished"):
        srl_jax.open_results(tmp_path / "empty")
    with pytest.raises(srl_jax.InputError, match="no such file"):
        srl_jax.open_results(tmp_path / "missing.nc")


# --- figures ---------------------------------------------------------------------------


def test_plot_one_result(small_paper, tmp_path):
    result = srl_jax.simulate(small_paper, "2-1", compensating=["1", "3"])
    fig = srl_jax.plot(result, small_paper, path=tmp_path / "episode.png")
    assert len(fig.axes) == 3  # |M|, and limbs #1 and #3 in their bands
    assert [ax.get_ylabel() for ax in fig.axes[1:]] == [
        "angle of limb #1 (deg)",
        "angle of limb #3 (deg)",
    ]
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    np.testing.assert_allclose(
        lines["with compensation"].get_ydata(), np.asarray(result.moment_norm)
    )
    np.testing.assert_allclose(
        lines["without compensation"].get_ydata(), np.asarray(result.moment_norm_off)
    )
    assert (tmp_path / "episode.png").stat().st_size > 20_000
    assert len(result.plot().axes) == 3  # without a config: by index, no band


def test_axis_labels_read():
    assert quantity_label("theta0_deg_1") == "initial angle of limb #1 (deg)"
    assert quantity_label("omega0_deg_s.3") == "initial rate of limb #3 (deg/s)"
    assert quantity_label("mass_percent_bm") == "limb mass (%BM)"
    assert quantity_label("compensating") == "compensating limbs"


def test_plot_sweep_random_and_grid(small_paper, tmp_path):
    spec = dict(
        mode="random",
        episodes=48,
        chunk_size=48,
        batch=16,
        axes={
            "theta0_deg.1": {"low": -40, "high": 40},
            "mass_percent_bm": {"low": 5, "high": 20},
            "compensating": {"values": [["1", "3"], ["1", "3", "4"]]},
            "seed": {"values": [0]},
        },
    )
    import srl_jax.io.figures as figures_module

    drawn, real = {}, figures_module._written

    def keep(fig, path, plt):  # the figures as drawn, before they are closed
        drawn[path.name] = [
            (ax.get_title(), [p.get_height() for p in ax.patches], ax.get_lines())
            for ax in fig.axes
        ]
        return real(fig, path, plt)

    ds = sweep(small_paper, spec)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(figures_module, "_written", keep)
        figures = srl_jax.plot_sweep(ds, tmp_path / "random")
    # The distribution's data: each panel's histogram holds every episode, its dashed line
    # is the median reduction and its title the share helped, from the dataset itself.
    for (title, heights, lines), var in zip(
        drawn["reduction_distribution.png"],
        ("reduction_max_percent", "reduction_mean_percent"),
        strict=True,
    ):
        values = ds[var].values
        assert sum(heights) == len(values) == 48
        median = [line.get_xdata()[0] for line in lines if line.get_linestyle() == "--"]
        np.testing.assert_allclose(median, [np.median(values)])
        assert f"helped in {100 * np.mean(values > 0):.1f} % of 48 episodes" in title
    names = sorted(p.name for p in figures.written)
    assert names == sorted(
        [
            "reduction_distribution.png",
            "reduction_over_theta0_deg_1.png",
            "reduction_over_mass_percent_bm.png",
            "reduction_over_compensating.png",
            "reduction_theta0_deg_1_vs_mass_percent_bm.png",
            "reduction_theta0_deg_1_vs_compensating.png",
            "reduction_mass_percent_bm_vs_compensating.png",
        ]
    )
    assert figures.skipped == ["axis seed: one value (0.0), nothing to draw against"]
    assert all(p.stat().st_size > 15_000 for p in figures.written)
    grid = dict(
        mode="grid",
        chunk_size=16,
        batch=8,
        axes={"theta0_deg.1": {"values": [-20, 20]}, "theta0_deg.4": {"values": [-20, 0, 20]}},
    )
    figures = srl_jax.plot_sweep(sweep(small_paper, grid), tmp_path / "grid")
    assert len(figures.written) == 1 + 2 + 1 and not figures.skipped


def test_cli_sweep_says_what_it_drew(small_paper, tmp_path, capsys):
    from srl_jax.cli import main

    spec = dict(
        config=small_paper.source,
        mode="random",
        episodes=20,
        chunk_size=20,
        batch=10,
        axes={"theta0_deg.1": {"low": -40, "high": 40}, "seed": {"values": [0]}},
    )
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "figures: axis seed: one value (0.0), nothing to draw against" in out
    assert "and 2 figures in" in out


# --- the optimum's progress ------------------------------------------------------------


def test_optimum_progress_reports_each_update(small_paper):
    import jax
    import jax.numpy as jnp

    from srl_jax.app.experiments import scenario_of
    from srl_jax.control.offline import OptimumSettings, optimise_episode, progress_bar

    config = small_paper.replace({"planner.n_steps": 15})
    with jax.enable_x64(True):
        static, params = srl_jax.build_planner(config, dtype=jnp.float64)
        system = srl_jax.build_system(config, dtype=jnp.float64)
        scenario = scenario_of(config, "2-1", dtype=jnp.float64)
        starts = jnp.zeros((2, 15, 3))
        quiet = OptimumSettings(outer=3, inner=5)
        plain = optimise_episode(static, system, params, scenario, starts, quiet)
        with progress_bar(6) as bar:
            shown = optimise_episode(
                static, system, params, scenario, starts, quiet._replace(progress=True)
            )
            jax.effects_barrier()
            assert bar.n == 6 and "violation" in bar.postfix and "objective" in bar.postfix
    assert np.array_equal(np.asarray(plain[0].alpha), np.asarray(shown[0].alpha))


@pytest.mark.parametrize(
    "path", sorted((PAPER.parent / "sweeps").glob("*.yaml")), ids=lambda p: p.stem
)
def test_shipped_sweep_specs_load(path):
    spec, config = load_sweep(path)
    assert spec.n_episodes >= 1 and config.limb_names

"""Sweeps over real wearers: the shipped ANSUR II subjects, the subject and case axes, and
the population report (issue 17, part 3)."""

import numpy as np
import pytest

import srl_jax
from srl_jax.app.sweep_inputs import episode_keys
from srl_jax.app.sweeps import sweep
from srl_jax.io.results import format_population, population_summary
from srl_jax.setup.anthropometry import (
    Body,
    body_from_table,
    body_of_subject,
    n_subjects,
    percentile_table,
    subject_table,
)
from srl_jax.setup.build import build_analytic_system


def test_shipped_subjects_give_the_percentile_table():
    # The subjects' 5th/50th/95th percentiles are the shipped percentile table (both made
    # from the same public file), column by column.
    table, pct = subject_table(), percentile_table()
    columns = {"body_mass": "weightkg", "stature": "stature", "thumb_tip_reach": "thumbtipreach",
               "acromial_height": "acromialheight", "iliocristale_height": "iliocristaleheight",
               "biacromial_breadth": "biacromialbreadth", "hip_breadth": "hipbreadth",
               "chest_depth": "chestdepth"}  # fmt: skip
    assert n_subjects() == 4082 and len(set(table["subject_id"])) == 4082
    for name, column in columns.items():
        got = np.percentile(table[name], [5, 50, 95])
        np.testing.assert_allclose(got, [pct[column][p] for p in (5, 50, 95)], atol=1e-9)
    assert isinstance(body_of_subject(0), Body) and body_of_subject(0).body_mass == 81.5
    with pytest.raises(srl_jax.InputError, match="0..4081"):
        body_of_subject(4082)
    assert body_from_table(50).body_mass == 84.6


def test_one_subjects_system_by_hand(paper_config):
    # ANSUR II subject 10032 (row 1 of the shipped table), from the survey's public file
    # (mm; weight in units of 0.1 kg): weightkg 726, stature 1702, thumbtipreach 822,
    # acromialheight 1395, iliocristaleheight 1046, biacromialbreadth 394, hipbreadth 312.
    # His system by hand (SPEC section 4): T10 = 0.70 x 1.702 m rounded to the centimetre,
    # 1.19 m; the mounts 0.13 m behind T10, the shoulders at the acromial height and half
    # the biacromial breadth, the hips at the iliocristale height and half the hip breadth;
    # each limb 10 % of his mass, its COM at half his thumb-tip reach.
    body = body_of_subject(1)
    assert subject_table()["subject_id"][1] == 10032
    assert body == Body(72.6, 1.702, 0.822, 1.395, 1.046, 0.394, 0.312, body.chest_depth)
    wearer = srl_jax.replace(paper_config, {"human.overrides": body._asdict()})
    system = srl_jax.build_system(wearer, dtype=np.float64)
    t10 = 1.19
    pivots = [
        (-0.13, -0.197, 1.395 - t10),
        (-0.13, 0.197, 1.395 - t10),
        (-0.13, -0.156, 1.046 - t10),
        (-0.13, 0.156, 1.046 - t10),
    ]
    np.testing.assert_allclose(np.asarray(system.pivot), pivots, atol=1e-12)
    np.testing.assert_allclose(np.asarray(system.mass), [7.26] * 4, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(system.com_distance), [0.411] * 4, rtol=1e-12)
    # The sweep's subject axis builds his system from the config and his body.
    swept = build_analytic_system(paper_config, body=body, dtype=np.float64)
    np.testing.assert_allclose(np.asarray(swept.pivot), pivots, atol=1e-12)
    np.testing.assert_allclose(np.asarray(swept.mass), [7.26] * 4, rtol=1e-12)


def test_subject_rows_are_their_wearers(small_paper):
    # A random sweep over wearers and cases: each row equals simulate() on the config with
    # that man's body (human.overrides) and that case's state, at the row's key.
    spec = dict(
        mode="random",
        episodes=8,
        seed=4,
        chunk_size=8,
        batch=4,
        axes={"subject": {"population": "ansur2_male"}, "case": {"values": ["1-1", "2-1"]}},
    )
    ds = sweep(small_paper, spec)
    assert set(ds.case.values) == {"1-1", "2-1"} and ds.subject.dtype.kind == "i"
    for i in range(8):
        row = ds.isel(episode=i)
        body = body_of_subject(int(row.subject))
        assert float(row.body_mass_kg) == body.body_mass and float(row.stature_m) == body.stature
        wearer = srl_jax.replace(small_paper, {"human.overrides": body._asdict()})
        on = srl_jax.simulate(wearer, str(row.case.values), key=episode_keys(4, 0, i))
        np.testing.assert_allclose(float(row.max_moment_nm), float(on.moment_norm.max()), rtol=1e-9)
        np.testing.assert_allclose(
            float(row.mean_moment_off_nm), float(on.moment_norm_off.mean()), rtol=1e-9
        )
    heavy = ds.body_mass_kg.values.argmax()
    light = ds.body_mass_kg.values.argmin()
    assert ds.body_mass_kg.values[heavy] > ds.body_mass_kg.values[light]


def test_population_grid_and_report(small_paper, tmp_path):
    spec = dict(
        mode="grid",
        seed=1,
        chunk_size=16,
        batch=8,
        axes={
            "subject": {"population": "ansur2_male", "count": 12},
            "case": {"values": ["1-1", "2-1"]},
        },
    )
    ds = sweep(small_paper, spec)
    assert ds.sizes["episode"] == 24 and np.unique(ds.subject.values).size == 12
    again = sweep(
        small_paper, {**spec, "chunk_size": 5}
    )  # the sample is the seed's, not the chunk's
    assert np.array_equal(again.subject.values, ds.subject.values)
    other = sweep(small_paper, {**spec, "seed": 2})
    assert not np.array_equal(other.subject.values, ds.subject.values)
    summary = population_summary(ds, by="case")
    assert set(summary) == {"1-1", "2-1"} and summary["1-1"]["wearers"] == 12
    one = ds.where(ds.case == "2-1", drop=True)
    want = np.percentile(one.max_moment_nm.values, 95)
    assert summary["2-1"]["max_moment_nm"]["p95"] == pytest.approx(want)
    share = 100 * np.mean(one.reduction_mean_percent.values > 0)
    assert summary["2-1"]["helped_mean_percent"] == pytest.approx(share)
    assert "2-1" in format_population(summary)
    figures = srl_jax.plot_sweep(ds, tmp_path)
    names = {p.name for p in figures.written}
    assert {"population_max_moment.png", "reduction_over_body_mass_kg.png",
            "reduction_over_stature_m.png", "reduction_over_case.png"} <= names  # fmt: skip


def test_population_axes_are_validated(small_paper):
    base = dict(mode="random", episodes=4, chunk_size=4, batch=4)
    bad = [
        ({"subject": {"values": [4082]}}, "axes.subject: values"),
        (
            {"subject": {"population": "ansur2_male"}, "body_percentile": {"values": [5]}},
            "one of them",
        ),
        ({"case": {"values": ["3-1"]}}, "axes.case: values"),
        ({"mass_percent_bm": {"values": ["1-1"]}}, "labels are for the 'case' axis"),
        ({"seed": {"population": "ansur2_male"}}, "population is not allowed"),
    ]
    for axes, message in bad:
        with pytest.raises(srl_jax.ConfigError, match=message):
            sweep(small_paper, {**base, "axes": axes})
    with pytest.raises(srl_jax.ConfigError, match="count 5000 exceeds"):
        sweep(
            small_paper, {**base, "axes": {"subject": {"population": "ansur2_male", "count": 5000}}}
        )
    with pytest.raises(srl_jax.ConfigError, match="both choose the initial state"):
        sweep(small_paper, {**base, "base_case": "2-1", "axes": {"case": {"values": ["1-1"]}}})

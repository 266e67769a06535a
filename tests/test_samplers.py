"""MPPI and CEM do what their definitions say, on scores whose answers are known.

Each sampler runs eagerly on a Python score that records every batch it is given, so the
test knows the exact samples and recomputes the choice from them independently.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import srl_jax
from srl_jax.planners.samplers import cross_entropy, mppi, uniform_search

A_MAX = float(np.radians(20.0))


@pytest.fixture(scope="module")
def params(paper_config):
    return srl_jax.build_planner(paper_config, dtype=jnp.float64)[1]


class Recorder:
    """A score (m, c) -> (m,) that keeps every batch it scores (also inside lax.scan).

    ``fn`` is written with ``xp`` functions (NumPy for the checks, jax.numpy when traced).
    """

    def __init__(self, fn):
        self.fn, self.batches = fn, []

    def __call__(self, samples):
        jax.debug.callback(lambda x: self.batches.append(np.asarray(x, float)), samples)
        return self.fn(samples, jnp)

    def all_samples(self):
        return np.concatenate(self.batches)


def _incumbents(previous):
    return jnp.asarray([np.zeros(3), previous], jnp.float64)


def _quadratic(centre):
    return lambda a, xp=np: xp.sum((a - centre) ** 2, axis=-1) * 100.0


def test_mppi_at_zero_temperature_takes_the_best_sample(params):
    score = Recorder(_quadratic(np.asarray([0.1, -0.05, 0.2])))
    cold = params._replace(sampler_temperature=jnp.asarray(1e-12))
    alpha, cost, n_feasible = mppi(64)(jax.random.key(0), score, _incumbents([0.1, 0, 0]), cold)
    samples = score.batches[0]
    costs = score.fn(samples)
    # The weights collapse onto the best sample; the weighted mean is that sample.
    np.testing.assert_allclose(np.asarray(alpha), samples[np.argmin(costs)], rtol=0, atol=1e-15)
    assert float(cost) == pytest.approx(costs.min(), rel=1e-12)
    assert int(n_feasible) == len(samples) == 63  # nominal, previous, 61 draws


@pytest.mark.parametrize("shape", ["bowl", "dome"])
def test_mppi_at_infinite_temperature_takes_the_feasible_mean_if_no_worse(params, shape):
    # Infeasible (+inf) where limb 0 accelerates backwards; the weights are uniform over the
    # feasible samples. On a bowl centred on the feasible samples' mean the mean beats every
    # sample and is chosen; on a dome there it is the worst point and the best sample stays.
    previous = np.asarray([0.1, 0.0, 0.0])
    hot = params._replace(sampler_temperature=jnp.asarray(1e12))
    key = jax.random.key(3)
    # The draws do not depend on the score: find the feasible mean first.
    probe = Recorder(lambda a, xp: xp.where(a[:, 0] >= 0.0, 1.0, xp.inf))
    mppi(200)(key, probe, _incumbents(previous), hot)
    drawn = probe.batches[0]
    centre = drawn[drawn[:, 0] >= 0.0].mean(axis=0)
    sign = 1.0 if shape == "bowl" else -1.0

    def fn(a, xp=np):
        value = sign * xp.sum((a - centre) ** 2, axis=-1) * 100.0 + 50.0
        return xp.where(a[:, 0] >= 0.0, value, xp.inf)

    score = Recorder(fn)
    alpha, cost, n_feasible = mppi(200)(key, score, _incumbents(previous), hot)
    samples = score.batches[0]
    np.testing.assert_array_equal(samples, drawn)
    feasible = np.isfinite(fn(samples))
    assert 0 < feasible.sum() < len(samples)
    assert int(n_feasible) == feasible.sum()
    np.testing.assert_allclose(score.batches[1][0], centre, atol=1e-13)  # what MPPI scored
    best = samples[np.argmin(fn(samples))]
    expected = centre if shape == "bowl" else best
    assert (fn(centre[None])[0] <= fn(samples).min()) == (shape == "bowl")
    np.testing.assert_allclose(np.asarray(alpha), expected, atol=1e-13)
    assert float(cost) == pytest.approx(fn(expected[None])[0], rel=1e-12)


def test_mppi_draws_stay_in_the_box_and_nothing_feasible_keeps_the_best(params):
    score = Recorder(lambda a, xp: xp.full(a.shape[:1], xp.inf))
    alpha, cost, n_feasible = mppi(32)(jax.random.key(1), score, _incumbents([0.3, 0, 0]), params)
    assert np.abs(score.batches[0]).max() <= A_MAX + 1e-15
    assert int(n_feasible) == 0 and not np.isfinite(float(cost))


def test_cem_converges_on_a_quadratic_and_counts_feasible_samples(params):
    target = np.asarray([0.2, -0.15, 0.05])

    def fn(a, xp=np):  # infeasible where limb 2 exceeds 0.08 rad/s^2, near the target
        value = xp.sum((a - target) ** 2, axis=-1)
        return xp.where(a[:, 2] <= 0.08, value, xp.inf)

    score = Recorder(fn)
    sampler = cross_entropy(2 + 10 * 100, iterations=10, elite_fraction=0.1)
    alpha, cost, n_feasible = sampler(jax.random.key(7), score, _incumbents(np.zeros(3)), params)
    everything = score.all_samples()
    assert len(everything) == 2 + 10 * 100
    assert int(n_feasible) == int(np.isfinite(fn(everything)).sum())
    assert int(n_feasible) < len(everything)  # the constraint rejected some
    np.testing.assert_allclose(np.asarray(alpha), everything[np.argmin(fn(everything))])
    assert np.abs(np.asarray(alpha) - target).max() < 0.01 * A_MAX  # converged on the target
    # Later rounds concentrate: their spread is far below the first round's.
    first, last = score.batches[1], score.batches[-1]
    assert last.std(axis=0).max() < 0.2 * first.std(axis=0).min()


def test_uniform_search_is_the_argmin_of_incumbents_and_draws(params):
    score = Recorder(_quadratic(np.asarray([0.3, 0.3, -0.3])))
    alpha, cost, n_feasible = uniform_search(50)(
        jax.random.key(2), score, _incumbents([0.05, 0, 0]), params
    )
    samples = score.batches[0]
    np.testing.assert_array_equal(samples[:2], [np.zeros(3), [0.05, 0, 0]])
    np.testing.assert_array_equal(np.asarray(alpha), samples[np.argmin(score.fn(samples))])
    assert int(n_feasible) == 50 and np.abs(samples).max() <= A_MAX

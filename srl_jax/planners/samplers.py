r"""Sampling-based optimisers of one control step, behind one small interface.

A sampler chooses the accelerations alpha (c,) of the compensating limbs for one step from
a scoring function ``score: (m, c) -> (m,)`` (horizon-mean |M|, +inf where infeasible). It is
one pure function with an explicit key, in the manner of evosax's ask/tell folded into one
call:

    sampler(key, score, incumbents, params) -> (alpha, cost, n_feasible)

What carries from one step to the next (the PRNG key and the previous choice, which is also
the centre of the Gaussian samplers) is the layer's state (:class:`srl_jax.LayerState`):
candidates are held constant over the horizon, so there is no plan to shift.

``incumbents`` (2, c) are sample 0 (the nominal acceleration) and sample 1 (the previous
choice): every sampler scores them first, so none can do worse than they do. Every sampler
spends ``n_candidates`` evaluations per step, draws inside the box [-alpha_max, alpha_max]
(Gaussian draws are clipped to it, and scored where they land), and treats +inf as
infeasible. Non-finite costs never win an argmin.

* :func:`uniform_search` (the paper): uniform draws, argmin.
* :func:`mppi`: Gaussian draws around the previous choice; the choice is the exponentially
  weighted mean of the *clipped* samples, w_i ∝ exp(-(J_i - J_min) / lambda) over feasible
  samples only. The feasible set of a step is a box (see :mod:`srl_jax.physics.feasibility`), hence
  convex, so the weighted mean of feasible samples is feasible. It is kept only if it scores
  no worse than the best sample.
* :func:`cross_entropy`: ``iterations`` rounds of Gaussian draws; each refits mean and
  standard deviation to the elite (lowest-cost feasible) fraction; the best sample wins.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from srl_jax.core.checks import InputError

__all__ = [
    "elite_fit",
    "mppi_mean",
    "Sampler",
    "cross_entropy",
    "make_sampler",
    "mppi",
    "standard_normal",
    "uniform_search",
]

Score = Callable[[Array], Array]


Sampler = Callable[[Array, Score, Array, object], tuple[Array, Array, Array]]
"""``sampler(key, score, incumbents, params) -> (alpha, cost, n_feasible)``."""


def _safe(costs: Array) -> Array:
    return jnp.where(jnp.isfinite(costs), costs, jnp.inf)


_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _threefry2x32(key: Array, x1: Array, x2: Array) -> tuple[Array, Array]:
    """Threefry-2x32 with 20 rounds (Salmon et al., 2011), the hash behind JAX's default PRNG.

    The same function as JAX's ``threefry2x32`` primitive, written out: JAX lowers that
    primitive on the CPU as a loop of five kernels, which at a control step's 9,000 draws
    costs more than scoring the candidates; unrolled, XLA fuses the 20 rounds into one loop
    (about 3x faster there; bit-identical, see tests/test_planners.py).
    """
    k1, k2 = key[0], key[1]
    ks = (k1, k2, k1 ^ k2 ^ jnp.uint32(0x1BD11BDA))
    x1, x2 = x1 + ks[0], x2 + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x1 = x1 + x2
            x2 = ((x2 << jnp.uint32(r)) | (x2 >> jnp.uint32(32 - r))) ^ x1
        x1, x2 = x1 + ks[(i + 1) % 3], x2 + ks[(i + 2) % 3] + jnp.uint32(i + 1)
    return x1, x2


def _float32_uniform(key: Array, shape: tuple[int, ...], minval, maxval) -> Array:
    """``jax.random.uniform(key, shape, float32, minval, maxval)``, the same bits, faster.

    For JAX's default threefry keys the draws are computed here, as JAX does (its
    partitionable counter layout, the default): the hash on the flat index, the two words
    xor-ed, 23 bits of mantissa. Other key implementations go through ``jax.random``.
    """
    if not jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.wrap_key_data(key)  # a raw uint32 key of the default implementation
    if str(jax.random.key_impl(key)) != "threefry2x32" or math.prod(shape) >= 2**32:
        return jax.random.uniform(key, shape, jnp.float32, minval, maxval)
    data = jax.random.key_data(key)
    count = jax.lax.iota(jnp.uint32, math.prod(shape)).reshape(shape)
    b1, b2 = _threefry2x32(data, jnp.zeros_like(count), count)
    mantissa = ((b1 ^ b2) >> jnp.uint32(9)) | jnp.uint32(0x3F800000)
    unit = jax.lax.bitcast_convert_type(mantissa, jnp.float32) - 1.0
    minval, maxval = jnp.float32(minval), jnp.float32(maxval)
    return jnp.maximum(minval, unit * (maxval - minval) + minval)


def _unit_uniform(key: Array, shape: tuple[int, ...]) -> Array:
    """float32 draws in [-1, 1), as ``jax.random.uniform(key, shape, float32, -1, 1)``."""
    return _float32_uniform(key, shape, -1.0, 1.0)


def standard_normal(key: Array, shape: tuple[int, ...]) -> Array:
    """float32 standard normal draws, as ``jax.random.normal(key, shape, float32)``."""
    low = np.nextafter(np.float32(-1.0), np.float32(0.0))
    return np.float32(np.sqrt(2.0)) * jax.lax.erf_inv(_float32_uniform(key, shape, low, 1.0))


def _uniform(key: Array, shape: tuple[int, int], a_max: Array, dtype) -> Array:
    # Drawn in float32 whatever the working precision: one seed, one candidate set.
    return _unit_uniform(key, shape).astype(dtype) * a_max


def _gaussian(key, mean, std, shape, a_max) -> Array:
    eps = standard_normal(key, shape).astype(mean.dtype)
    return jnp.clip(mean + std * eps, -a_max, a_max)


def _argmin(samples: Array, costs: Array) -> tuple[Array, Array]:
    best = jnp.argmin(costs)
    return samples[best], costs[best]


def _along(mask: Array, like: Array) -> Array:
    """``mask`` (m,) shaped to broadcast against ``like`` (m, ...)."""
    return mask.reshape(mask.shape + (1,) * (like.ndim - 1))


def mppi_mean(samples: Array, costs: Array, temperature: Array) -> Array:
    """MPPI's weighted mean of samples (m, ...) by their costs (m,), +inf for infeasible.

    w_i ∝ exp(-(J_i - J_min) / temperature) over the feasible samples, 0 elsewhere (all
    zero, so the mean is 0, where none is feasible). Shared by the held planner's sampler
    and the receding planners (:mod:`srl_jax.planners.receding`).
    """
    feasible = jnp.isfinite(costs)
    best_cost = jnp.min(costs)
    z = jnp.where(feasible, -(costs - best_cost) / temperature, -jnp.inf)
    weights = jnp.where(jnp.any(feasible), jax.nn.softmax(z), 0.0)
    return jnp.sum(jnp.where(_along(feasible, samples), _along(weights, samples) * samples, 0.0), 0)


def elite_fit(samples: Array, costs: Array, n_elite: int) -> tuple[Array, Array, Array]:
    """CEM's refit: the mean and standard deviation (...) of the n_elite best samples.

    Over the feasible ones among them (equal weights); also returns how many were
    feasible (a refit from fewer than 2 should not be used). Shared by the held planner's
    sampler and the receding planners.
    """
    order = jnp.argsort(costs)[:n_elite]
    elite, elite_ok = samples[order], jnp.isfinite(costs[order])
    weight = _along(elite_ok / jnp.maximum(jnp.sum(elite_ok), 1), elite)
    mean = jnp.sum(weight * elite, 0)
    std = jnp.sqrt(jnp.sum(weight * (elite - mean) ** 2, 0))
    return mean, std, jnp.sum(elite_ok)


def uniform_search(n_candidates: int) -> Sampler:
    """The paper's random search: incumbents plus uniform draws, scored at once."""
    if n_candidates < 2:
        raise InputError(f"n_candidates: value {n_candidates} is not allowed; allowed: >= 2")

    def step(key, score: Score, incumbents, params):
        dtype = incumbents.dtype
        draws = _uniform(key, (n_candidates - 2, incumbents.shape[1]), params.alpha_max, dtype)
        samples = jnp.concatenate([incumbents, draws])
        costs = _safe(score(samples))
        alpha, cost = _argmin(samples, costs)
        return alpha, cost, jnp.sum(jnp.isfinite(costs))

    return step


def mppi(n_candidates: int) -> Sampler:
    """MPPI around the previous choice.

    The draws have standard deviation ``params.sampler_std`` x alpha_max, the weights
    temperature ``params.sampler_temperature`` (N m).
    """
    if n_candidates < 3:
        raise InputError(f"n_candidates: value {n_candidates} is not allowed; allowed: >= 3")

    def step(key, score: Score, incumbents, params):
        a_max = params.alpha_max
        shape = (n_candidates - 3, incumbents.shape[1])
        draws = _gaussian(key, incumbents[1], params.sampler_std * a_max, shape, a_max)
        samples = jnp.concatenate([incumbents, draws])
        costs = _safe(score(samples))
        best, best_cost = _argmin(samples, costs)
        feasible = jnp.isfinite(costs)
        weighted = mppi_mean(samples, costs, params.sampler_temperature)
        weighted_cost = _safe(score(weighted[None]))[0]
        use_mean = jnp.any(feasible) & (weighted_cost <= best_cost)
        alpha = jnp.where(use_mean, weighted, best)
        cost = jnp.where(use_mean, weighted_cost, best_cost)
        return alpha, cost, jnp.sum(feasible)

    return step


def cross_entropy(n_candidates: int, iterations: int = 5, elite_fraction: float = 0.1) -> Sampler:
    """CEM: ``iterations`` rounds of n_candidates / iterations Gaussian draws each."""
    per_round = (n_candidates - 2) // iterations
    n_elite = max(2, int(round(elite_fraction * per_round)))
    if iterations < 1 or per_round < n_elite:
        raise InputError(
            f"cross_entropy: n_candidates {n_candidates} with iterations {iterations} is not "
            f"allowed; allowed: n_candidates >= 2 + iterations x {n_elite}"
        )

    def step(key, score: Score, incumbents, params):
        a_max = params.alpha_max
        c = incumbents.shape[1]
        inc_costs = _safe(score(incumbents))
        best, best_cost = _argmin(incumbents, inc_costs)
        n_feasible = jnp.sum(jnp.isfinite(inc_costs))
        mean, std = incumbents[1], jnp.full((c,), params.sampler_std, incumbents.dtype) * a_max

        def round_(carry, round_key):
            mean, std, best, best_cost, n_feasible = carry
            samples = _gaussian(round_key, mean, std, (per_round, c), a_max)
            costs = _safe(score(samples))
            fit_mean, fit_std, n_ok = elite_fit(samples, costs, n_elite)
            fit_std = fit_std + 1e-3 * a_max
            refit = n_ok >= 2
            mean = jnp.where(refit, fit_mean, mean)
            std = jnp.where(refit, fit_std, std)
            sample_best, sample_cost = _argmin(samples, costs)
            better = sample_cost < best_cost
            best = jnp.where(better, sample_best, best)
            best_cost = jnp.where(better, sample_cost, best_cost)
            return (mean, std, best, best_cost, n_feasible + jnp.sum(jnp.isfinite(costs))), None

        carry = (mean, std, best, best_cost, n_feasible)
        (_, _, best, best_cost, n_feasible), _ = jax.lax.scan(
            round_, carry, jax.random.split(key, iterations)
        )
        return best, best_cost, n_feasible

    return step


def make_sampler(
    kind: str, n_candidates: int, cem_iterations: int = 5, cem_elite_fraction: float = 0.1
) -> Sampler:
    """The sampler a config names: ``uniform`` (default), ``mppi`` or ``cem``."""
    if kind == "uniform":
        return uniform_search(n_candidates)
    if kind == "mppi":
        return mppi(n_candidates)
    if kind == "cem":
        return cross_entropy(n_candidates, cem_iterations, cem_elite_fraction)
    raise InputError(f"sampler: value {kind!r} is not allowed; allowed: uniform, mppi, cem")

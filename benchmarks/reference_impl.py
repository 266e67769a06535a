"""The paper's layer step written as a user would without srl_jax: NumPy, and plain Python.

Both implement the same algorithm as :func:`srl_jax.layer_step` for the paper system with
the default settings (horizon 1, braking feasibility, activation ``always``): candidates 0
and 1 are the nominal and the previous choice, the rest uniform in the box; each candidate
is held one period, its predicted state checked against the band and the braking
condition, and scored by |M| one period ahead; the argmin wins; if none is feasible the
limbs brake. They exist to be timed against srl_jax (benchmarks/performance.py), and are
checked against it there on the same candidates.
"""

from __future__ import annotations

import math

import numpy as np


class PaperGeometry:
    """Per-limb vectors of a System, as NumPy arrays (float64)."""

    def __init__(self, system, compensating, disturbing):
        self.p = np.asarray(system.pivot, float)
        self.u = np.asarray(system.axis, float)
        self.d = np.asarray(system.zero_direction, float)
        self.e = np.cross(self.u, self.d)
        self.l = np.asarray(system.com_distance, float)
        self.m = np.asarray(system.mass, float)
        self.g = np.asarray(system.gravity, float)
        self.comp = list(compensating)
        self.dist = disturbing


def numpy_moment(geo, theta, omega, alpha):
    """M (..., 3) from the SPEC formulas, vectorised over leading dims."""
    c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
    radial, tangent = c * geo.d + s * geo.e, -s * geo.d + c * geo.e
    r = geo.p + geo.l[:, None] * radial
    a = (geo.l * alpha)[..., None] * tangent - (geo.l * omega**2)[..., None] * radial
    return np.sum(np.cross(r, geo.m[:, None] * (geo.g - a)), axis=-2)


def numpy_step(geo, rng, n, theta, omega, dist_state, nominal, previous, a_max, delta, dt):
    """One control step, vectorised over the N candidates with NumPy."""
    cand = rng.uniform(-a_max, a_max, (n, len(geo.comp)))
    cand[0], cand[1] = 0.0, previous
    cost = numpy_costs(geo, cand, theta, omega, dist_state, nominal, a_max, delta, dt)
    if not np.isfinite(cost).any():
        return -a_max * np.sign(omega - nominal[1]), cost
    return cand[np.argmin(cost)], cost


def numpy_costs(geo, cand, theta, omega, dist_state, nominal, a_max, delta, dt):
    """The candidates' (N, c) costs, vectorised with NumPy (inf: infeasible)."""
    th_nom1, om_nom1 = nominal
    n = cand.shape[0]
    th1 = theta + omega * dt + 0.5 * cand * dt**2
    om1 = omega + cand * dt
    dev, v = th1 - th_nom1, om1 - om_nom1
    ok = np.all(np.abs(dev) <= delta, 1) & np.all(
        np.abs(dev + v * np.abs(v) / (2 * a_max)) <= delta, 1
    )
    full_th = np.empty((n, 4))
    full_om = np.empty((n, 4))
    full_al = np.empty((n, 4))
    full_th[:, geo.comp], full_om[:, geo.comp], full_al[:, geo.comp] = th1, om1, cand
    full_th[:, geo.dist], full_om[:, geo.dist], full_al[:, geo.dist] = dist_state
    cost = np.linalg.norm(numpy_moment(geo, full_th, full_om, full_al), axis=-1)
    return np.where(ok & np.isfinite(cost), cost, np.inf)


def python_costs(geo, cand, theta, omega, dist_state, nominal, a_max, delta, dt):
    """The candidates' costs one by one in plain Python (as a MATLAB loop would)."""
    th_nom1, om_nom1 = nominal
    out = []
    for alpha in cand.tolist():
        th = [theta[i] + omega[i] * dt + 0.5 * alpha[i] * dt * dt for i in range(3)]
        om = [omega[i] + alpha[i] * dt for i in range(3)]
        feasible = True
        for i in range(3):
            dev, v = th[i] - th_nom1[i], om[i] - om_nom1[i]
            if abs(dev) > delta or abs(dev + v * abs(v) / (2 * a_max)) > delta:
                feasible = False
        if not feasible:
            out.append(math.inf)
            continue
        states = {}
        for k, i in enumerate(geo.comp):
            states[i] = (th[k], om[k], alpha[k])
        states[geo.dist] = tuple(dist_state)
        total = [0.0, 0.0, 0.0]
        for i in range(4):
            t, w, a = states[i]
            c, s = math.cos(t), math.sin(t)
            d, e, p, l, m = geo.d[i], geo.e[i], geo.p[i], geo.l[i], geo.m[i]
            r = [p[k] + l * (c * d[k] + s * e[k]) for k in range(3)]
            acc = [
                l * a * (-s * d[k] + c * e[k]) - l * w * w * (c * d[k] + s * e[k]) for k in range(3)
            ]
            f = [m * (geo.g[k] - acc[k]) for k in range(3)]
            total[0] += r[1] * f[2] - r[2] * f[1]
            total[1] += r[2] * f[0] - r[0] * f[2]
            total[2] += r[0] * f[1] - r[1] * f[0]
        out.append(math.sqrt(total[0] ** 2 + total[1] ** 2 + total[2] ** 2))
    return out


def python_step(geo, rng, n, theta, omega, dist_state, nominal, previous, a_max, delta, dt):
    """One control step with a plain Python loop over the candidates."""
    cand = rng.uniform(-a_max, a_max, (n, 3))
    cand[0], cand[1] = 0.0, previous
    costs = python_costs(
        geo,
        cand,
        list(theta),
        list(omega),
        dist_state,
        (list(nominal[0]), list(nominal[1])),
        a_max,
        delta,
        dt,
    )
    best = min(range(n), key=costs.__getitem__)
    if math.isinf(costs[best]):
        return -a_max * np.sign(omega - nominal[1]), costs
    return cand[best], costs

"""Another planner drives the layer: a reaching motion of limb #2, compensated by the rest.

A simple upstream planner (minimum-jerk reaching, not part of srl_jax) plans limb #2 to
swing back by 90 deg in 1.5 s and hold, while limbs #1, #3, #4 hold still. srl_jax's layer
then changes #1, #3 and #4 (within +-20 deg of their plans, accelerations within
+-20 deg/s^2) so that the moment on the wearer's T10 drops, first offline (whole
trajectories in, modified ones out), then online (one control step at a time, as a robot
controller would call it).

    python examples/reaching_planner.py
"""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import srl_jax

ROOT = Path(__file__).resolve().parents[1]


def minimum_jerk(start, goal, duration, t):
    """A reaching planner: minimum-jerk angle, rate and acceleration profiles."""
    s = jnp.clip(t / duration, 0.0, 1.0)
    span = goal - start
    theta = start + span * (10 * s**3 - 15 * s**4 + 6 * s**5)
    omega = span * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    alpha = span * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return theta, omega, alpha


def main() -> None:
    config = srl_jax.load_config(ROOT / "configs" / "paper.yaml")
    system = srl_jax.build_system(config)
    static, params = srl_jax.build_planner(config)
    T, dt = 250, float(params.dt)
    t = jnp.arange(T) * dt

    # The upstream plan: every limb's nominal motion, arrays (T, 4).
    reach = minimum_jerk(0.0, jnp.pi / 2, 1.5, t)
    theta = jnp.zeros((T, 4)).at[:, 1].set(reach[0])
    omega = jnp.zeros((T, 4)).at[:, 1].set(reach[1])
    alpha = jnp.zeros((T, 4)).at[:, 1].set(reach[2])
    nominal = srl_jax.Nominal(theta, omega, alpha)

    # Offline: whole trajectories in, modified trajectories out.
    plan = srl_jax.plan_offline(
        static, system, params, nominal, jax.random.key(0), compensating=(0, 2, 3)
    )
    dev = np.degrees(np.abs(np.asarray(plan.theta - theta))).max(axis=0)
    print(
        f"offline: max |M| {float(plan.nominal_moment_norm.max()):.2f} -> "
        f"{float(plan.moment_norm.max()):.2f} N m, mean |M| "
        f"{float(plan.nominal_moment_norm.mean()):.2f} -> {float(plan.moment_norm.mean()):.2f}"
        f" N m; largest deviation per limb {np.round(dev, 2).tolist()} deg"
    )

    # Online: the controller calls one step per control period with the measured state.
    step = jax.jit(
        lambda state, th, om, window: srl_jax.layer_step(
            static, system, params, state, th, om, window
        )
    )
    comp = jnp.asarray(static.compensating)
    state = srl_jax.init_layer(jax.random.key(0), 3)
    th_c, om_c = theta[0, comp], omega[0, comp]
    for k in range(T):
        window = srl_jax.nominal_window(nominal, k, static.horizon, params.dt)
        a_c, state, info = step(state, th_c, om_c, window)
        th_c, om_c = th_c + om_c * dt + 0.5 * a_c * dt**2, om_c + a_c * dt  # "the robot"
    print(
        f"online: final angles of #1, #3, #4 {np.round(np.degrees(np.asarray(th_c)), 2)}"
        f" deg (last step: cost {float(info.cost):.2f} N m, "
        f"{int(info.n_feasible)} feasible candidates)"
    )
    np.testing.assert_allclose(
        np.asarray(th_c),
        np.asarray(plan.theta[-1, comp])
        + np.asarray(plan.omega[-1, comp]) * dt
        + 0.5 * np.asarray(plan.alpha[-1, comp]) * dt**2,
        atol=1e-5,
    )


if __name__ == "__main__":
    main()

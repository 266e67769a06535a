"""Independent references for the tests: MuJoCo's sensors and the SPEC formulas in NumPy."""

import mujoco
import numpy as np

import srl_jax


class MujocoReference:
    """M and F of a system read off MuJoCo's torque and force sensors at T10."""

    def __init__(self, system):
        self.model = mujoco.MjModel.from_xml_string(srl_jax.to_mjcf(system))
        self.data = mujoco.MjData(self.model)
        self.torque = self.model.sensor("t10_torque").adr[0]
        self.force = self.model.sensor("t10_force").adr[0]

    def __call__(self, theta, omega, alpha):
        d = self.data
        d.qpos[:], d.qvel[:], d.qacc[:] = theta, omega, alpha
        mujoco.mj_inverse(self.model, d)
        # The sensors report what the parent (trunk) exerts on the harness: -M and -F.
        return -d.sensordata[self.torque : self.torque + 3].copy(), -d.sensordata[
            self.force : self.force + 3
        ].copy()


def spec_moment(pivot, u, d, l, m, g, theta, omega, alpha):
    """SPEC sections 2-3 written out in NumPy, limb by limb (no srl_jax code)."""
    total = np.zeros(3)
    for i in range(len(m)):
        e = np.cross(u[i], d[i])
        radial = np.cos(theta[i]) * d[i] + np.sin(theta[i]) * e
        tangent = -np.sin(theta[i]) * d[i] + np.cos(theta[i]) * e
        r = pivot[i] + l[i] * radial
        a = l[i] * alpha[i] * tangent - l[i] * omega[i] ** 2 * radial
        total += np.cross(r, m[i] * (g - a))
    return total


def kill_at_chunk(n: int, process: str | None = None) -> str:
    """Python code for ``python -c CODE srl-jax-arguments...``: it runs the CLI and SIGKILLs
    itself in the middle of writing its n-th chunk file (a partial temporary file left on
    disk, n - 1 chunks complete), wherever the timing is. ``process``: only the process
    whose last argument (its --process-id) is this does so."""
    only = "True" if process is None else f"argv[-1] == {process!r}"
    return f"""
import os, signal, sys
import srl_jax.io.files as report
argv = sys.argv[1:]
real, chunks = report.write_atomic, []

def write_atomic(path, write):
    if path.name.startswith("chunk_") and {only}:
        chunks.append(path)
        if len(chunks) == {n}:
            def write_half_then_die(tmp):
                tmp.write_bytes(b"CDF half a chunk")
                os.kill(os.getpid(), signal.SIGKILL)
            return real(path, write_half_then_die)
    return real(path, write)

report.write_atomic = write_atomic
from srl_jax.cli import main
sys.exit(main(argv))
"""


def record_episodes(folder, body: str | None = None) -> str:
    """Python code for ``python -c CODE arguments...``: it records which episodes this
    process computes (``folder/p{process-id}.txt``, one index per line, from the sweep's
    chunk runner), then runs ``body`` (default: the CLI on the arguments). The process id
    is the last argument, as :func:`kill_at_chunk`'s."""
    body = body or "from srl_jax.cli import main\nsys.exit(main(argv))"
    return f"""
import sys
from pathlib import Path
import srl_jax.app.sweeps as sweeps
argv = sys.argv[1:]
real = sweeps._chunk_results
log = Path({str(folder)!r}) / f"p{{argv[-1]}}.txt"

def _chunk_results(spec, config, index, *rest):
    with log.open("a") as f:
        f.write("".join(f"{{i}}\\n" for i in index))
    return real(spec, config, index, *rest)

sweeps._chunk_results = _chunk_results
{body}
"""


def planner_section(path) -> dict:
    """A config file's planner section as ``srl_jax.replace`` overrides (``planner.a.b``)."""
    import yaml

    from srl_jax.setup.config import flat_overrides

    with open(path) as file:
        return flat_overrides(yaml.safe_load(file)["planner"], "planner.")

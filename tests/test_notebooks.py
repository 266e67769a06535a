"""The notebooks run top to bottom (small sizes), are stored without outputs, and compute
what they say: a check cell appended to each asserts on its variables, and every notebook
that draws a figure shows one."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))

# Run in each notebook's kernel after its last cell (SRL_JAX_SMALL sizes).
CHECKS = {
    "01_paper_walkthrough": """
by_case = {case: (mx, mean, dev) for case, mx, mean, dev in rows}
assert sorted(by_case) == ["1-1", "1-2", "2-1", "2-2"]
assert abs(by_case["2-2"][0] - 92.590) < 0.01  # uncompensated: the README's table
assert abs(by_case["1-2"][0] - 78.866) < 0.01
assert by_case["1-1"][1] < 0.8 * by_case["1-2"][1] and by_case["2-1"][1] < by_case["2-2"][1]
assert all(dev <= 20.0 + 1e-3 for _, _, dev in by_case.values())
assert (out / "a.png").stat().st_size > 10_000 and (out / "b.png").stat().st_size > 10_000
assert sorted(study["mass_percent_bm"]) == [5.0, 10.0]
""",
    "02_interactive": """
import numpy as np
on = srl_jax.simulate(config, theta0=np.radians([40.0, -70.0, -20.0]),
                      omega0=np.radians([10.0, -10.0, 20.0]))
assert float(on.moment_norm.mean()) < 50.0
show(mass_percent=15.0, delta_max=10.0)  # what a slider move draws (widgets keep their own)
""",
    "03_sweep": """
import numpy as np
assert ds.sizes["episode"] == len(values) ** 2
assert int(ds.steps_outside_band.sum()) == 0
assert table.shape == (len(values), len(values))
assert float(ds.reduction_mean_percent.max()) > 10.0
assert list(episode.role.values) == ["compensating", "disturbing", "compensating", "passive"]
assert np.array_equal(episode.theta.sel(limb="4"), episode.theta_nominal.sel(limb="4"))
assert float(episode.moment_norm.mean()) < float(episode.moment_norm_off.mean())
assert len(fig.axes) == 3  # |M| and the two compensating limbs
assert random_ds.sizes["episode"] == random_spec["episodes"]
assert set(random_ds.compensating.values) == {"1+3", "1+3+4"}
assert len(figures.written) == 1 + 3 + 3 and not figures.skipped
assert float(by_set.sel(compensating="1+3+4")) > float(by_set.sel(compensating="1+3"))
""",
    "05_population": """
assert ds.sizes["episode"] == 2 * spec["axes"]["subject"]["count"]
assert set(summary) == {"1-1", "2-1"}
assert summary["2-1"]["max_moment_nm"]["p95"] < summary["2-1"]["max_moment_off_nm"]["p95"]
assert slope > 0.5  # heavier wearers, heavier limbs: a larger moment
assert ds.body_mass_kg.values.min() < 75 < ds.body_mass_kg.values.max()
""",
    "04_other_planner": """
import numpy as np
assert float(np.mean(plan.moment_norm)) < float(np.mean(plan.nominal_moment_norm))
assert np.all(np.isfinite(np.asarray(th))) and np.isfinite(float(info.cost))
assert np.abs(np.degrees(np.asarray(plan.theta))[:, [0, 2, 3]]).max() <= 20.0 + 1e-3
""",
}


def test_there_are_five_notebooks():
    assert len(NOTEBOOKS) == 5


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_is_stripped(path, monkeypatch, tmp_path):
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "strip outputs"
    monkeypatch.setenv("SRL_JAX_SMALL", "1")
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")  # images out
    monkeypatch.setenv("JAX_PLATFORMS", "cpu")
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    )
    # The kernel talks over Unix sockets in this test's own directory, not TCP ports: two
    # xdist workers starting kernels at once can race for the same free port
    # (jupyter/jupyter_client#487), and one notebook here once waited 600 s.
    km = client.create_kernel_manager()
    km.transport, km.ip = "ipc", str(tmp_path / "kernel")
    nb.cells.append(nbformat.v4.new_code_cell(CHECKS[path.stem]))
    client.execute()
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors, [f"{e.ename}: {e.evalue}" for e in errors]
    images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert images, "every notebook shows a figure"

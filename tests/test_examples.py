"""The examples run as a user runs them, and say what the library says."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def test_the_notebook_is_its_script():
    jupytext = pytest.importorskip("jupytext")
    notebook = jupytext.read(EXAMPLES / "tour.ipynb")
    script = jupytext.read(EXAMPLES / "tour.py")
    assert [c.source for c in notebook.cells] == [c.source for c in script.cells]


@pytest.mark.xdist_group(name="both_cores")  # the tour's sweep: two workers
def test_the_tour_notebook_executes_and_reports_the_library_numbers(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    from hpm.analysis.run.metrics import iae_mm_s
    from hpm.analysis.run.simulation import simulate
    from hpm.plant.scenario import load_scenario

    notebook = nbformat.read(EXAMPLES / "tour.ipynb", as_version=4)
    nbclient.NotebookClient(notebook, timeout=180, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "".join(output.get("text", "") for cell in notebook.cells
                   if cell.cell_type == "code" for output in cell.get("outputs", []))
    printed = re.search(r"IAE per cylinder \[mm s\]: \[([^\]]+)\]", text).group(1)
    expected = iae_mm_s(simulate("velocity_force", 2, load_scenario("paper"), 4.0))
    np.testing.assert_allclose([float(v) for v in printed.split()], expected, atol=0.006)
    # Drake's Simulator on the drawn Diagram: the lengths simulate() ends with.
    printed = re.search(r"last lengths \[m\]: \[([^\]]+)\]", text).group(1)
    run = simulate("ccpm_force", 2, load_scenario("paper"), 1.0)
    ends = [run.column(f"l{i + 1}_m")[-1] for i in range(3)]
    np.testing.assert_allclose([float(v) for v in printed.split()], ends, atol=0.00006)
    assert (tmp_path / "tour_animation.html").stat().st_size > 10_000
    assert "<svg" in (tmp_path / "tour_ccpm_force.svg").read_text()


def test_own_path_and_rig_example(tmp_path):
    done = subprocess.run([sys.executable, str(EXAMPLES / "own_path_and_rig.py"), str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    for controller in ("velocity_force", "ccpm_force"):
        metrics = json.loads((tmp_path / controller / "metrics.json").read_text())
        assert metrics["trajectory"] == "lift_and_tilt" and metrics["scenario"] == "my_rig"
        assert f"{metrics['contour_iae_mm_s']:.3f}" in done.stdout

"""The shipped fitted rig: ``scenarios/fitted.yaml`` is the fit on all twelve
values of Table 3 (docs/fit/2026-12-15/ab), and simulating it gives what the fit's
workers computed at its optimum."""

import json
from pathlib import Path

import numpy as np
import pytest

from hpm.analysis.run.metrics import iae_mm_s
from hpm.analysis.run.simulation import simulate
from hpm.analysis.fit.targets import load_targets
from hpm.plant.scenario import load_scenario

FIT = Path(__file__).resolve().parents[2] / "docs" / "fit" / "2026-12-15" / "ab" / "fit.json"


@pytest.fixture(scope="module")
def fit():
    return json.loads(FIT.read_text())


def test_the_shipped_scenario_is_the_fits_optimum(fit):
    scenario = load_scenario("fitted")
    assert scenario.name == "fitted" and fit["fit_on"] == "a,b"
    values = {p["key"]: p["value"] for p in fit["parameters"]}
    assert scenario.simulation.duration_s == values["simulation.duration_s"]
    assert scenario.rig.support.counterbalance_force_N == values[
        "rig.support.counterbalance_force_N"]
    np.testing.assert_array_equal(scenario.rig.valve.k2_V_per_N,
                                  [values[f"rig.valve.k2_V_per_N[{i}]"] for i in range(3)])
    # every parameter inside its argued range
    for p in fit["parameters"]:
        assert p["low"] <= p["value"] <= p["high"], p["key"]


@pytest.mark.parametrize("controller, trajectory", [("velocity", 1), ("velocity_force", 2)])
def test_simulating_it_gives_the_fitted_values(fit, controller, trajectory):
    """A fresh run from the YAML against the worker's numbers at the optimum."""
    short = {"velocity": "a", "velocity_force": "b"}[controller]
    model = {r["label"]: r["model"] for r in fit["targets_table"]}
    log = simulate(controller, trajectory, load_scenario("fitted"))
    np.testing.assert_allclose(iae_mm_s(log), [model[f"{short}{trajectory}.{c}"]
                                                for c in (1, 2, 3)], rtol=1e-9)


def test_the_report_states_every_target_against_the_paper(fit):
    measured = {t.label: t.value for t in load_targets("paper_table3").values}
    rows = {r["label"]: r for r in fit["targets_table"]}
    assert set(rows) == set(measured)
    for label, value in measured.items():
        assert rows[label]["measured"] == value
        assert rows[label]["log_residual"] == pytest.approx(
            np.log(rows[label]["model"] / value), abs=1e-12)

"""The 16 stored runs: the four controllers on both paper trajectories, on the
rigs ``paper`` and ``realistic``, 10 s each. Their logs were stored in
``tests/fixtures/run_logs_16.npz`` before the library was re-laid; every
change since must leave each of them identical to the bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hpm.analysis.run.log import LOG_COLUMNS
from hpm.analysis.run.simulation import simulate
from hpm.plant.scenario import load_scenario

STORED = np.load(Path(__file__).resolve().parent / "fixtures" / "run_logs_16.npz")
CASES = [(scenario, controller, trajectory) for scenario in ("paper", "realistic")
         for controller in ("velocity", "velocity_force", "ccpm", "ccpm_force")
         for trajectory in ("1", "2")]


def test_the_fixture_has_the_logs_columns():
    assert list(STORED["columns"]) == list(LOG_COLUMNS)


@pytest.mark.parametrize("scenario,controller,trajectory", CASES)
def test_the_run_log_is_the_stored_one_to_the_bit(scenario, controller, trajectory):
    stored = STORED[f"{scenario}__{controller}__{trajectory}"]
    log = simulate(controller, trajectory, load_scenario(scenario), 10.0)
    data = np.ascontiguousarray(log.data, dtype=float)
    assert data.shape == stored.shape
    if data.tobytes() != np.ascontiguousarray(stored).tobytes():
        difference = np.abs(data - stored)
        row, column = np.unravel_index(np.argmax(difference), difference.shape)
        pytest.fail(f"{scenario}/{controller}/{trajectory}: {np.count_nonzero(data != stored)} "
                    f"values differ; the largest by {difference[row, column]:.3e} in "
                    f"{LOG_COLUMNS[column]} at t = {data[row, 0]:.2f} s")

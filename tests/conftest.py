import os

import numpy as np
import pytest

from hpm.analysis.execution.allocator import environment, settle
from hpm.plant.parameters import Rig, Scenario
from hpm.systems.trajectories import PaperTrajectory


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_setupnodes(config, specs):
    """xdist's workers start on the heap allocator the launcher would choose
    (``make test`` runs the suite on it): popen workers inherit this
    environment, which the launched controller had given back."""
    os.environ.update(environment()[0])


def pytest_configure(config):
    if os.environ.get("PYTEST_XDIST_WORKER"):
        settle(dict(os.environ))  # as the launcher does: programs tests start choose their own


@pytest.fixture(scope="session")
def rig():
    return Rig()


@pytest.fixture(scope="session")
def scenario():
    return Scenario(name="paper")


@pytest.fixture(scope="session")
def workspace_poses():
    """1200 random poses spanning both paper trajectories (seeded)."""
    rng = np.random.default_rng(20080101)
    t = rng.uniform(0.0, 10.0, 600)
    q1, _, _ = PaperTrajectory(1).evaluate(t)
    q2, _, _ = PaperTrajectory(2).evaluate(t)
    q = np.concatenate([q1, q2])
    # Widen beyond the exact paths: the box the two trajectories sweep.
    jitter = rng.uniform(-1, 1, q.shape) * np.array([0.02, 0.03, 0.03])
    return q + jitter

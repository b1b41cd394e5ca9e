import numpy as np
import pytest

from hpm.plant.parameters import Rig, Scenario
from hpm.systems.trajectories import PaperTrajectory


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

"""The paper rig's kinematics and inverse dynamics on 200 stored states, to
the bit: what the three-leg code gave before rigs became data
(tests/fixtures/paper_states_200.npz)."""

from pathlib import Path

import numpy as np
import pytest

from hpm.plant import kinematics as k
from hpm.plant.dynamics import RigDynamicsModel, generalized_inertial_forces, inverse_dynamics
from hpm.plant.legs import leg_motion
from hpm.plant.scenario import load_scenario

STORED = np.load(Path(__file__).resolve().parents[1] / "fixtures" / "paper_states_200.npz")


@pytest.fixture(scope="module")
def computed():
    rig = load_scenario("paper").rig
    q, qd, qdd = STORED["q"], STORED["qd"], STORED["qdd"]
    model = RigDynamicsModel.from_rig(rig)
    lengths = k.inverse_kinematics(q, rig)
    legs = leg_motion(q, qd, qdd, rig)
    return dict(
        lengths=lengths, jacobian=k.jacobian(q, rig), rates=k.length_rates(q, qd, rig),
        accels=k.length_accelerations(q, qd, qdd, rig), link=np.stack(k.link_motion(q, qd, qdd, rig)),
        forward=np.array([k.forward_kinematics(l, rig, q_guess=qi + 0.01)
                          for l, qi in zip(lengths, q)]),
        universal_angles=legs.angles, universal_rates=legs.rates, universal_accels=legs.accels,
        barrel_omega=legs.omega, barrel_omega_dot=legs.omega_dot,
        forces=inverse_dynamics(model, q, qd, qdd),
        generalized=generalized_inertial_forces(model, q, qd, qdd),
        forces_estimate=inverse_dynamics(RigDynamicsModel.from_rig(rig, 1.1, 25.0), q, qd, qdd))


@pytest.mark.parametrize("name", ["lengths", "jacobian", "rates", "accels", "link", "forward",
                                  "universal_angles", "universal_rates", "universal_accels",
                                  "barrel_omega", "barrel_omega_dot", "forces", "generalized",
                                  "forces_estimate"])
def test_identical_to_the_bit(computed, name):
    np.testing.assert_array_equal(computed[name], STORED[name])

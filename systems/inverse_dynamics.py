"""The paper's force computation as a block.

.. pydrake_system::

    name: InverseDynamics
    input_ports:
    - desired_motion
    output_ports:
    - computed_force
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics


__all__ = ["InverseDynamics", "inverse_dynamics"]


class InverseDynamics(LeafSystem):
    """Cylinder forces along the desired path (eqs. 13-16).

    Input ``desired_motion`` (9): ``q`` [m, rad, rad], ``q_dot``, ``q_ddot``.
    Output ``computed_force`` (3) [N], from :func:`hpm.plant.dynamics.inverse_dynamics`
    with the controller's model of the rig (``model``), direct feedthrough so
    it is evaluated when the rig computer samples it.
    """

    def __init__(self, model: RigDynamicsModel):
        super().__init__()
        self._model = model
        self._desired = self.DeclareVectorInputPort("desired_motion", 9)
        self._force = self.DeclareVectorOutputPort(
            "computed_force", BasicVector(3), self._calc,
            prerequisites_of_calc={self._desired.ticket(), self.time_ticket()})

    def get_input_port_desired_motion(self):
        return self._desired

    def get_output_port_computed_force(self):
        return self._force

    def _calc(self, context, output):
        m = self._desired.Eval(context)
        output.SetFromVector(inverse_dynamics(self._model, m[:3], m[3:6], m[6:9]))

    @property
    def model(self) -> RigDynamicsModel:
        return self._model

    @staticmethod
    def outputs(motions: np.ndarray, model: RigDynamicsModel) -> dict:
        """What the block outputs for desired ``motions (n, 9)`` with ``model``, all at once."""
        return {"computed_force": inverse_dynamics(model, motions[:, :3], motions[:, 3:6],
                                                   motions[:, 6:9])}

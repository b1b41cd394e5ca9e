"""The paper's force computation as a block.

.. pydrake_system::

    name: InverseDynamics
    input_ports:
    - desired_motion
    output_ports:
    - computed_force
"""

from __future__ import annotations

from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics

from .precomputed import PrecomputedMotionBlock
from .tables import SampledMotion

__all__ = ["InverseDynamics", "inverse_dynamics"]


class InverseDynamics(PrecomputedMotionBlock):
    """Cylinder forces along the desired path (eqs. 13-16).

    Input ``desired_motion`` (3 k): ``q`` in the rig's k coordinates, ``q_dot``,
    ``q_ddot``. Output ``computed_force`` (legs) [N], from
    :func:`hpm.plant.dynamics.inverse_dynamics` with the controller's model of
    the rig (``model``), direct feedthrough, precomputed for the samples of
    ``motion`` (:mod:`hpm.systems.precomputed`).
    """

    def __init__(self, model: RigDynamicsModel, motion: SampledMotion):
        self._model = model
        k, legs = model.mechanism.dof, model.mechanism.legs
        super().__init__(motion, {"computed_force": (
            legs, lambda m: inverse_dynamics(model, m[:, :k], m[:, k:2 * k], m[:, 2 * k:]))})

    @property
    def model(self) -> RigDynamicsModel:
        return self._model

    def get_input_port_desired_motion(self):
        return self.GetInputPort("desired_motion")

    def get_output_port_computed_force(self):
        return self.GetOutputPort("computed_force")

"""A controller of one's own, registered from outside the package: velocity
control with a stiffer position loop, K_p = 30 1/s."""

import dataclasses as dc

from hpm.diagrams.registry import ControllerEntry, register_controller
from hpm.diagrams.variants import VELOCITY_BLOCKS, build_loop

KP_PER_S = 30.0


def build_stiff_velocity(trajectory, scenario, **options):
    stiffer = dc.replace(scenario, controller=dc.replace(scenario.controller, kp_per_s=KP_PER_S))
    return build_loop("velocity_kp30", trajectory, stiffer, with_force=False, with_ccpm=False,
                      **options)


register_controller(ControllerEntry("velocity_kp30", "(e) velocity, K_p = 30", "tab:purple",
                                    VELOCITY_BLOCKS, build_stiff_velocity, alias="e"))

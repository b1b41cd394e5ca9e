"""The controllers: a registry of variants and one builder per variant, each
a Diagram of the Fig. 9 blocks around the rig (plant, actuators, sensors)."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".registry": ["ControllerEntry", "register_controller", "controllers", "controller_entry",
                  "controller_name"],
    ".variants": ["ClosedLoop", "LoopSignals", "build_controller", "build_loop", "CONTROLLERS",
                  "FIG9_BLOCKS"],
    ".rig": ["RigBlocks", "add_rig"],
})

"""The Fig. 9 blocks, each a thin Drake system around a plain function:
desired paths (the paper's, waypoints, motions as data), trajectory source,
inverse kinematics and dynamics, contour error, CCPM, valve law, hydraulic
actuator and stroke sensors."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".trajectories": ["Trajectory", "PaperTrajectory", "WaypointTrajectory",
                      "CallableTrajectory", "TrajectoryError", "load_waypoints",
                      "resolve_trajectory"],
    ".motions": ["Motion", "SineMotion", "read_motion", "motion_names", "resolve_path",
                 "MOTION_DIR"],
    ".trajectory_source": ["TrajectorySource"],
    ".inverse_kinematics": ["InverseKinematics"],
    ".inverse_dynamics": ["InverseDynamics"],
    ".contour": ["ContourError", "contour_errors"],
    ".ccpm": ["CCPM"],
    ".valve_law": ["ValveLaw", "valve_command"],
    ".hydraulics": ["HydraulicActuator", "SteadyValveActuator", "actuator_constants",
                    "rig_actuator_constants"],
    ".sensors": ["StrokeSensors", "IdealStrokeSensors", "make_stroke_sensors"],
})

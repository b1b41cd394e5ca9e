"""What the rig is: its parameters, scenario files and their checks, the one
reader of input files, kinematics, inverse dynamics and the closed-chain
``MultibodyPlant``. Imports nothing from the layers above."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".errors": ["InputError", "ScenarioError", "KinematicsError", "TrajectoryError"],
    ".parameters": ["Scenario", "Rig", "Controller", "Simulation", "GRAVITY", "Geometry",
                    "CircleGeometry", "PointGeometry", "Support", "NoSupport", "Valve",
                    "RatedValve"],
    ".scenario": ["load_scenario", "with_changes", "scenario_document", "scenario_from_document",
                  "validate_scenario",
                  "apply_overrides", "parse_assignment", "SCENARIO_DIR"],
    ".files": ["read_text_file", "load_yaml_text", "read_yaml_file", "resolve_data_file"],
    ".kinematics": ["Mechanism", "mechanism", "inverse_kinematics", "forward_kinematics",
                    "solve_forward_kinematics", "jacobian", "length_rates", "condition_number"],
    ".valves": ["LinearValve", "linear_valve", "rig_valve", "piston_area"],
    ".dynamics": ["RigDynamicsModel", "inverse_dynamics", "mass_matrix", "bias"],
    ".multibody": ["RigModel", "add_rig_plant", "set_platform_state", "set_default_pose"],
})

"""Control design: the rig's linear model at a pose (Drake's linearisation,
python-control for the rest), loop margins and poles, the linear analysis of
every variant (``hpm linearize``), and gain tuning under margin bounds
(``hpm tune``)."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".plant_model": ["rig_linear_model", "linearize_plant", "controller_model", "path_tangent",
                     "valve_to_stroke", "sample_with_delay", "RigLinearModel",
                     "PlantLinearisation"],
    ".margins": ["loop_at_input", "loop_margins", "continuous_poles", "joint_gain_margin_db"],
    ".linear": ["linear_models", "LinearModels", "linear_analysis", "write_linear",
                "loop_summary", "variant_analysis", "FORMATS"],
    ".tuning": ["tune", "TuneSettings", "TuneResult", "GainEvaluation", "held_out_path"],
    ".tuning_report": ["write_tuning"],
})

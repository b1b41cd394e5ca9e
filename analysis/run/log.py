"""The log of one run: a table with named columns, one row every controller
sample, and what it was judged against."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

__all__ = ["LOG_COLUMNS", "LEG_COLUMNS", "log_columns", "RunLog"]

# Per leg i (from 1): desired, actual and measured length, valve command
# after and before its saturation, computed and cylinder force, contour error.
LEG_COLUMNS = ("l{i}_ref_m", "l{i}_m", "l{i}_meas_m", "u{i}_V", "u{i}_cmd_V", "f{i}_ref_N",
               "f{i}_N", "er{i}_m")


def log_columns(coordinates=("z", "alpha", "beta"), units=("m", "rad", "rad"),
                legs: int = 3) -> tuple:
    """The run log's columns for a rig with these ``coordinates`` (their
    ``units``) and ``legs``: ``t_s``, the desired pose (``z_ref_m``, ...),
    the pose, then each of :data:`LEG_COLUMNS` for legs 1..``legs``."""
    desired = [f"{c}_ref_{u}" for c, u in zip(coordinates, units)]
    pose = [f"{c}_{u}" for c, u in zip(coordinates, units)]
    return ("t_s", *desired, *pose,
            *(template.format(i=i) for template in LEG_COLUMNS for i in range(1, legs + 1)))


# The paper rig's: z, alpha, beta and three cylinders.
LOG_COLUMNS = log_columns()


@dc.dataclass
class RunLog:
    """One run: a table with the columns :attr:`names` (:func:`log_columns`;
    the paper rig's are :data:`LOG_COLUMNS`), one row every controller sample."""

    controller: str
    trajectory: str
    scenario: str
    duration_s: float
    data: np.ndarray
    # Wall time [s] of each phase: build, advance (the simulation), total.
    timings: dict = dc.field(default_factory=dict)
    # True when a runtime guard stopped the run before its duration.
    partial: bool = False
    # The valve's command range [V] and the end stops [m], for the metrics.
    command_limit_V: float = 10.0
    stroke_limits_m: tuple = (0.5, 0.9)
    # Graphviz sources of the Diagram that ran, Drake's own graph and the
    # Fig. 9 drawing (empty for a log read back).
    diagram_dot: str = ""
    figure_dot: str = ""
    # What the scenario changed from the one it was loaded from (KEY=VALUE).
    changes: tuple = ()
    # The scenario (every value) and the trajectory the run used, so that
    # its folder can hold what re-runs it (None for a log read back).
    resolved_scenario: object = None
    path: object = None
    # The columns of ``data`` (:func:`log_columns` of the rig that ran).
    names: tuple = LOG_COLUMNS
    # The plant model that ran it (simulation.plant's choice).
    plant: str = "MultibodyPlant"

    @property
    def legs(self) -> int:
        return sum(1 for n in self.names if n.startswith("l") and n.endswith("_ref_m"))

    @property
    def pose_columns(self) -> tuple:
        """The pose's columns, ``("z_m", "alpha_rad", "beta_rad")`` on the paper's rig."""
        k = (self.names.index("l1_ref_m") - 1) // 2
        return self.names[1 + k:1 + 2 * k]

    @property
    def desired_pose_columns(self) -> tuple:
        k = (self.names.index("l1_ref_m") - 1) // 2
        return self.names[1:1 + k]

    def per_leg(self, template: str) -> np.ndarray:
        """The columns of ``template`` (one of :data:`LEG_COLUMNS`, e.g.
        ``"l{i}_m"``) for every leg, ``(rows, legs)``."""
        return self.columns(*(template.format(i=i) for i in range(1, self.legs + 1)))

    @property
    def scenario_label(self) -> str:
        """The scenario's name and what it changed: ``paper``, ``paper +
        controller.kp_per_s=40``, ``paper + 3 changes``."""
        changes = list(self.changes)
        if not changes:
            return self.scenario
        if len(changes) <= 2:
            return f"{self.scenario} + {', '.join(changes)}"
        return f"{self.scenario} + {len(changes)} changes"

    def to_pandas(self):
        """The log as a :class:`pandas.DataFrame`: its :attr:`names`
        (:func:`log_columns`; units in the names: ``_m``, ``_rad``, ``_V``,
        ``_N``, ``_s``), one row per controller sample."""
        import pandas as pd

        return pd.DataFrame(self.data, columns=list(self.names))

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]

    def columns(self, *names: str) -> np.ndarray:
        return self.data[:, [self.names.index(n) for n in names]]

    @property
    def t(self) -> np.ndarray:
        return self.column("t_s")

"""The log of one run: a table with named columns, one row every controller
sample, and what it was judged against."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

__all__ = ["LOG_COLUMNS", "RunLog"]

LOG_COLUMNS = (
    "t_s", "z_ref_m", "alpha_ref_rad", "beta_ref_rad", "z_m", "alpha_rad", "beta_rad",
    "l1_ref_m", "l2_ref_m", "l3_ref_m", "l1_m", "l2_m", "l3_m",
    "l1_meas_m", "l2_meas_m", "l3_meas_m", "u1_V", "u2_V", "u3_V",
    "u1_cmd_V", "u2_cmd_V", "u3_cmd_V",
    "f1_ref_N", "f2_ref_N", "f3_ref_N", "f1_N", "f2_N", "f3_N", "er1_m", "er2_m", "er3_m",
)


@dc.dataclass
class RunLog:
    """One run: a table with :data:`LOG_COLUMNS`, one row every controller sample."""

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
    # The plant model that ran it (simulation.plant's choice).
    plant: str = "MultibodyPlant"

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
        """The log as a :class:`pandas.DataFrame`: the :data:`LOG_COLUMNS`
        (units in the names: ``_m``, ``_rad``, ``_V``, ``_N``, ``_s``), one
        row per controller sample."""
        import pandas as pd

        return pd.DataFrame(self.data, columns=list(LOG_COLUMNS))

    def column(self, name: str) -> np.ndarray:
        return self.data[:, LOG_COLUMNS.index(name)]

    def columns(self, *names: str) -> np.ndarray:
        return self.data[:, [LOG_COLUMNS.index(n) for n in names]]

    @property
    def t(self) -> np.ndarray:
        return self.column("t_s")

"""Every error the analysis layer raises, in one place, and what each means
to a user. The command line maps them to exit statuses
(:mod:`hpm.analysis.cli.main`): bad input found before anything runs exits 2,
a run stopped by a runtime guard 3, a write that fails later 1."""

from __future__ import annotations

from hpm.plant.errors import InputError

__all__ = ["AllocatorError", "EngineError", "OutputError", "RunFormatError", "SimulationError",
           "ResultsError", "SweepError", "TargetsError", "FitError", "LinearisationError",
           "ReproductionError", "ScenarioReferenceError", "UsageError"]


class AllocatorError(ValueError):
    """An allocator choice (``HPM_ALLOCATOR``) that cannot be honoured."""


class EngineError(ValueError):
    """Where the runs would execute cannot be had (a Dask scheduler that
    does not answer, or has no workers): names it and why."""


class OutputError(ValueError):
    """An output that cannot be created; the message is one line naming it."""


class RunFormatError(InputError):
    """A run folder that cannot be read: names its file, the field or row,
    the value and what is wrong."""


class SimulationError(RuntimeError):
    """A run stopped by a runtime guard; ``partial_log`` holds it up to ``time``."""

    def __init__(self, time_s: float, what: str, partial_log):
        self.time = time_s
        self.what = what
        self.partial_log = partial_log
        super().__init__(f"run stopped at t = {time_s:.3f} s: {what}")


class ResultsError(ValueError):
    """Results on disk that cannot be resumed: names the file and why."""


class SweepError(InputError):
    """A sweep file that cannot be used: names the source, field, value and allowed range."""


class TargetsError(InputError):
    """A targets or candidates file that cannot be used: names the source,
    field, value and allowed range."""


class FitError(ValueError):
    """A fit that cannot start or resume: says why."""


class LinearisationError(ValueError):
    """A scenario or pose the linear analysis cannot use: names the field,
    the value and what is allowed."""


class ReproductionError(RuntimeError):
    """The output folder cannot take this reproduction."""


class ScenarioReferenceError(ValueError):
    """A field the scenario reference cannot document: names it and what is missing."""


class UsageError(ValueError):
    """A command-line argument that cannot be used."""

"""The errors of the plant layer, in one place.

:class:`InputError` is the one form every refusal of an input takes: it names
the source (a file, ``--set``), the field, the value given and what is
allowed. The layers above subclass it for their own files (sweeps, targets)."""

from __future__ import annotations

__all__ = ["InputError", "ScenarioError", "KinematicsError", "TrajectoryError"]

# An excerpt of a value in a message is at most this long.
EXCERPT_CHARS = 60


def excerpt(value, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters; large or deep values are
    summarised without being printed whole."""
    if isinstance(value, (dict, list)) and len(value) > limit:
        return f"<{type(value).__name__} of {len(value)} items>"
    try:
        text = _short_repr(value)
    except RecursionError:
        return f"<deeply nested {type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _short_repr(value) -> str:
    import reprlib

    short = reprlib.Repr()
    short.maxlevel, short.maxdict, short.maxlist, short.maxstring = 3, 6, 6, EXCERPT_CHARS
    short.maxother = EXCERPT_CHARS
    return short.repr(value)


class InputError(ValueError):
    """An input that cannot be used: names the source, field, value and allowed range."""

    def __init__(self, source: str, field: str, value, allowed: str):
        self.source = source
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{source}: field '{field}' = {excerpt(value)}: {allowed}")


class ScenarioError(InputError):
    """A scenario (a file, an override or a value set in Python) that cannot be used."""


class KinematicsError(RuntimeError):
    """Forward kinematics did not converge, or a pose lies outside the workspace."""


class TrajectoryError(ValueError):
    """A trajectory that cannot be built or followed (here, not beside the
    trajectories, so that the command line can report one without importing
    numpy)."""

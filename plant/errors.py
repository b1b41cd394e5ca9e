"""The errors of the plant layer, in one place.

:class:`InputError` is the one form every refusal of an input takes: it names
the source (a file, ``--set``), the field, the value given and what is
allowed. The layers above subclass it for their own files (sweeps, targets)."""

from __future__ import annotations

__all__ = ["InputError", "ScenarioError", "KinematicsError", "TrajectoryError", "excerpt",
           "summary", "summary_words"]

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


class _Summary(str):
    """Words shown in a message as they are, not quoted as a value."""

    def __repr__(self) -> str:
        return str(self)


def summary_words(words: str) -> str:
    """``words`` shown in a message as they are, in the value's place."""
    return _Summary(words)


def summary(value) -> str:
    """What ``value`` is, without its content: for a document that is not the
    mapping an input file holds, which may be a file of another kind."""
    if isinstance(value, str):
        return _Summary(f"a string of {len(value)} characters")
    if isinstance(value, (list, dict)):
        return _Summary(f"a {'list' if isinstance(value, list) else 'mapping'} of "
                        f"{len(value)} items")
    return _Summary("nothing" if value is None else f"a {type(value).__name__}")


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
    numpy); ``allowed``, when given, says what a value must be without naming
    it (for a caller that names the field)."""

    def __init__(self, message: str, allowed: str = ""):
        super().__init__(message)
        self.allowed = allowed or message

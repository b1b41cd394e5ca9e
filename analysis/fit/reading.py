"""Checked reading of the fields of a targets or candidates file: each
refusal a :class:`~hpm.analysis.errors.TargetsError` naming the file, the
field, the value and what is allowed."""

from __future__ import annotations

from pathlib import Path

from hpm import data_path
from hpm.plant.errors import summary
from hpm.plant.files import read_yaml_file, resolve_data_file
from hpm.plant.ranges import is_finite_number

from ..errors import TargetsError

__all__ = ["TARGETS_DIR", "resolve_targets_path", "read_document", "check_keys", "text",
           "is_number", "positive", "controller_name_of", "short_name", "MEASURED_IAE_MM_S",
           "RATIO_BOUNDS"]

TARGETS_DIR = data_path("targets")
# A measured IAE (eq. 31) [mm s]: above a micrometre held for a millisecond,
# below the whole stroke (0.4 m) missed for the longest run (3600 s,
# 1.44e6 mm s). The fit's log residuals stay finite within these.
MEASURED_IAE_MM_S = (1e-6, 1e7)
# A relation's bound on a ratio of IAEs.
RATIO_BOUNDS = (1e-6, 1e6)


def resolve_targets_path(name_or_path, field: str = "targets") -> Path:
    """A path as given, or ``targets/NAME.yaml`` of the shipped targets."""
    return resolve_data_file(name_or_path, TARGETS_DIR, field, error=TargetsError)


def read_document(path: Path, field: str) -> dict:
    """The file's plain data, which must be a mapping."""
    doc = read_yaml_file(path, field, error=TargetsError)
    if not isinstance(doc, dict):
        raise TargetsError(str(path), "document", summary(doc), "must be a mapping")
    return doc


def check_keys(mapping, allowed, source: str, where: str) -> None:
    """``mapping`` must be a mapping with keys among ``allowed``."""
    if not isinstance(mapping, dict):
        raise TargetsError(source, where, mapping, f"must be a mapping with keys {list(allowed)}")
    for key in mapping:
        if key not in allowed:
            field = f"{where}.{key}" if where != "document" else str(key)
            raise TargetsError(source, field, mapping[key], f"unknown key; allowed are "
                               f"{list(allowed)}")


def text(value, source: str, field: str) -> str:
    if not isinstance(value, str):
        raise TargetsError(source, field, value, "must be a string")
    return value


is_number = is_finite_number


def positive(value, source: str, field: str, what: str, bounds: tuple) -> float:
    """``value`` as a number in ``bounds`` (closed), a measured quantity."""
    low, high = bounds
    if not is_number(value) or not low <= value <= high:
        raise TargetsError(source, field, value, f"{what} must be a finite number in "
                           f"[{low:g}, {high:g}]")
    return float(value)


def controller_name_of(value, source: str, field: str) -> str:
    """The registered controller ``value`` names (a name or an alias)."""
    from hpm.diagrams.registry import controller_entry, controller_name, controllers

    try:
        return controller_name(str(value))
    except ValueError:
        aliases = [controller_entry(c).alias for c in controllers()]
        raise TargetsError(source, field, value, f"unknown controller; must be one of "
                           f"{list(controllers())} or an alias {[a for a in aliases if a]}"
                           ) from None


def short_name(controller: str) -> str:
    """A controller's alias (``a``), or its name when it has none."""
    from hpm.diagrams.registry import controller_entry

    return controller_entry(controller).alias or controller

"""Checked reading of the fields of a targets or candidates file: each
refusal a :class:`~hpm.analysis.errors.TargetsError` naming the file, the
field, the value and what is allowed."""

from __future__ import annotations

import math
from pathlib import Path

from hpm import data_path
from hpm.plant.files import read_yaml_file, resolve_data_file

from ..errors import TargetsError

__all__ = ["TARGETS_DIR", "resolve_targets_path", "read_document", "check_keys", "text",
           "is_number", "positive", "controller_name_of", "short_name"]

TARGETS_DIR = data_path("targets")


def resolve_targets_path(name_or_path, field: str = "targets") -> Path:
    """A path as given, or ``targets/NAME.yaml`` of the shipped targets."""
    return resolve_data_file(name_or_path, TARGETS_DIR, field, error=TargetsError)


def read_document(path: Path, field: str) -> dict:
    """The file's plain data, which must be a mapping."""
    doc = read_yaml_file(path, field, error=TargetsError)
    if not isinstance(doc, dict):
        raise TargetsError(str(path), "document", doc, "must be a mapping")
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


def is_number(x) -> bool:
    """A finite int or float, not a bool."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def positive(value, source: str, field: str, what: str) -> float:
    if not is_number(value) or value <= 0:
        raise TargetsError(source, field, value, f"{what} must be a finite number > 0")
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

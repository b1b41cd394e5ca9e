"""The controllers a run can name: one entry each, in one place.

An entry gives the controller's name, its alias, the label and colour its
figures use, the Fig. 9 blocks its diagram holds and the function that builds
it. The command line, the reproduction's tables and figures read this
registry. A controller of one's own is one builder and one
:func:`register_controller` call in any importable module; naming that module
in ``HPM_CONTROLLER_MODULES`` (comma-separated) makes every process, worker
processes included, import it before the first look-up.
"""

from __future__ import annotations

import dataclasses as dc
import difflib
import importlib
import os
from typing import Callable

__all__ = ["ControllerEntry", "register_controller", "controllers", "controller_entry",
           "controller_name", "MODULES_VARIABLE"]

MODULES_VARIABLE = "HPM_CONTROLLER_MODULES"


@dc.dataclass(frozen=True)
class ControllerEntry:
    """One controller variant.

    Parameters
    ----------
    name : str
        Canonical name (``velocity``); a folder name, so ``[a-z0-9_]``.
    label : str
        For tables and figure legends (``(a) velocity``).
    colour : str
        A matplotlib colour for its lines.
    blocks : tuple of str
        The Fig. 9 blocks its diagram holds, by name.
    build : callable
        ``build(trajectory, scenario, **options) -> ClosedLoop``.
    alias : str, optional
        A short name (``a``).
    """

    name: str
    label: str
    colour: str
    blocks: tuple
    build: Callable
    alias: str | None = None

    def has(self, block: str) -> bool:
        """Whether the controller's diagram holds the Fig. 9 block ``block``
        (``"ccpm"``, ``"inverse_dynamics"``)."""
        return block in self.blocks


_REGISTRY: dict[str, ControllerEntry] = {}
_loaded_modules: set[str] = set()


def register_controller(entry: ControllerEntry) -> ControllerEntry:
    """Add ``entry``; a name or alias already taken by another entry is refused."""
    if not entry.name or not all(c.isalnum() or c == "_" for c in entry.name) \
            or entry.name != entry.name.lower():
        raise ValueError(f"controller name = {entry.name!r}: must be lower-case letters, "
                         f"digits and '_'")
    for other in _REGISTRY.values():
        if other.name == entry.name:
            continue
        taken = {other.name, other.alias} - {None}
        if entry.name in taken or (entry.alias is not None and entry.alias in taken):
            raise ValueError(f"controller {entry.name!r}: name or alias {entry.alias!r} is "
                             f"already used by {other.name!r}")
    _REGISTRY[entry.name] = entry
    return entry


def _load_modules() -> None:
    importlib.import_module("hpm.diagrams.variants")  # the paper's four
    for module in filter(None, (m.strip() for m in os.environ.get(MODULES_VARIABLE, "")
                                .split(","))):
        if module not in _loaded_modules:
            importlib.import_module(module)
            _loaded_modules.add(module)


def controllers() -> tuple[str, ...]:
    """Names of every registered controller, in registration order."""
    _load_modules()
    return tuple(_REGISTRY)


def controller_entry(name: str) -> ControllerEntry:
    """The entry for a name or an alias (case-insensitive)."""
    _load_modules()
    key = str(name).lower()
    for entry in _REGISTRY.values():
        if key in (entry.name, entry.alias):
            return entry
    aliases = sorted(e.alias for e in _REGISTRY.values() if e.alias)
    close = difflib.get_close_matches(key, list(_REGISTRY), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ValueError(f"controller = {name!r}: must be one of {list(_REGISTRY)} "
                     f"or an alias {aliases}{hint}")


def controller_name(name: str) -> str:
    """Canonical controller name from a name or an alias."""
    return controller_entry(name).name

"""hpm: hydraulic parallel manipulator simulation on Drake.

The repository's folders are this package's subpackages, each a layer that
imports only from those below it: ``hpm.plant`` (what the rig is) <-
``hpm.systems`` (the Fig. 9 blocks) <- ``hpm.diagrams`` (one Diagram per
controller) <- ``hpm.analysis`` (runs and the studies on them, the ``hpm``
command line). Each subpackage names its public API in ``__all__`` and loads
a name's module when the name is first used, so that importing one part does
not import the rest (``hpm --version`` needs no Drake). The shipped
scenarios are package data (:func:`data_path`).
"""

from importlib import import_module as _import_module

# The one place the version is written: pyproject.toml reads it from here.
# Importing hpm imports nothing more (pathlib included), so the ``hpm``
# command reaches its Ctrl-C handling at once.
__version__ = "0.1.0"

__all__ = ["__version__", "data_path", "public_api"]


def data_path(*parts: str):
    """A file or folder shipped with the package, e.g. ``data_path("scenarios")``."""
    from importlib import resources
    from pathlib import Path

    return Path(str(resources.files(__name__).joinpath(*parts)))


def public_api(package: str, modules: dict):
    """``(__all__, __getattr__, __dir__)`` of a subpackage whose public names
    live in its modules: ``modules`` maps each module (relative, ``".simulate"``)
    to the names it exports. A name's module is imported when the name is
    first asked for (PEP 562)."""
    where = {name: module for module, names in modules.items() for name in names}

    def __getattr__(name):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(_import_module(where[name], package), name)

    def __dir__():
        return sorted(where)

    return list(where), __getattr__, __dir__

"""hpm: hydraulic parallel manipulator simulation on Drake.

The repository's folders are this package's subpackages: ``hpm.plant`` (what
the rig is), ``hpm.systems`` (the Fig. 9 blocks), ``hpm.diagrams`` (one
Diagram per controller), ``hpm.analysis`` (simulation, metrics, the ``hpm``
command line). The shipped scenarios are package data (:func:`data_path`).
"""

from importlib import metadata as _metadata
from importlib import resources as _resources
from pathlib import Path as _Path

try:
    __version__ = _metadata.version("hpm-drake")
except _metadata.PackageNotFoundError:  # imported from a source tree, not installed
    __version__ = "0+unknown"

__all__ = ["__version__", "data_path"]


def data_path(*parts: str) -> _Path:
    """A file or folder shipped with the package, e.g. ``data_path("scenarios")``."""
    return _Path(str(_resources.files(__name__).joinpath(*parts)))

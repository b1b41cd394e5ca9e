"""Drawings of the closed-loop Diagrams (Graphviz through pygraphviz)."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path

from hpm.diagrams.variants import build_controller
from hpm.plant.parameters import Scenario
from hpm.systems.trajectories import PaperTrajectory

from .io import atomic_path

__all__ = ["diagram_graphviz", "render_diagram", "render_graphviz", "FORMATS", "STYLES"]

FORMATS = ("svg", "png", "pdf")


STYLES = ("figure", "drake")


def diagram_graphviz(controller: str, scenario: Scenario, style: str = "figure") -> str:
    """The Graphviz source of the variant's Diagram: ``figure``, the Fig. 9
    blocks and their signals (:mod:`hpm.analysis.figure_diagram`), or
    ``drake``, Drake's own graph without the data loggers."""
    if style not in STYLES:
        raise ValueError(f"style = {style!r}: must be one of {list(STYLES)}")
    loop = build_controller(controller, PaperTrajectory(1), scenario, with_logs=style == "figure")
    if style == "figure":
        from .figure_diagram import figure_dot

        return figure_dot(loop.diagram)
    return loop.diagram.GetGraphvizString(max_depth=1)


def render_diagram(controller: str, scenario: Scenario, path, style: str = "figure") -> Path:
    """Draw the diagram the builder of ``controller`` makes, to ``path``."""
    return render_graphviz(diagram_graphviz(controller, scenario, style), path)


@contextlib.contextmanager
def _without_fontconfig_noise():
    """Graphviz renders in this process, through the system's fontconfig,
    which warns on the C side about a configuration element newer than the
    library ("reset-dirs"). Hold the process's stderr while it draws and
    pass on all but that line."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            held.seek(0)
            for line in held.read().decode(errors="replace").splitlines():
                if not line.startswith("Fontconfig warning") and line.strip():
                    print(line, file=sys.stderr)


def render_graphviz(source: str, path) -> Path:
    """Draw Graphviz ``source`` (a Diagram's ``GetGraphvizString``) to ``path``
    (.svg, .png or .pdf), left to right."""
    import pygraphviz

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise ValueError(f"--out = {str(path)!r}: the file must end in one of "
                         f"{['.' + f for f in FORMATS]}")
    graph = pygraphviz.AGraph(string=source)
    graph.graph_attr.update(rankdir="LR", dpi="110")
    with atomic_path(path) as tmp, _without_fontconfig_noise():
        graph.draw(str(tmp), format=fmt, prog="dot")
    return path

"""Drawings of the closed-loop Diagrams (Graphviz through pygraphviz)."""

from __future__ import annotations

from pathlib import Path

from hpm.diagrams.variants import build_controller
from hpm.plant.parameters import Scenario
from hpm.systems.trajectories import PaperTrajectory

from .io import atomic_path

__all__ = ["diagram_graphviz", "render_diagram", "render_graphviz", "FORMATS"]

FORMATS = ("svg", "png", "pdf")


def diagram_graphviz(controller: str, scenario: Scenario) -> str:
    """The variant's Graphviz source, without the data loggers."""
    loop = build_controller(controller, PaperTrajectory(1), scenario, with_logs=False)
    return loop.diagram.GetGraphvizString(max_depth=1)


def render_diagram(controller: str, scenario: Scenario, path) -> Path:
    """Draw the diagram the builder of ``controller`` makes, to ``path``."""
    return render_graphviz(diagram_graphviz(controller, scenario), path)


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
    with atomic_path(path) as tmp:
        graph.draw(str(tmp), format=fmt, prog="dot")
    return path

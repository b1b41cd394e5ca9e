"""A controller variant's Diagram drawn (``hpm diagram``): the Fig. 9 blocks
and their signals, or Drake's own graph."""

from __future__ import annotations

from pathlib import Path

from hpm.diagrams.variants import build_controller
from hpm.plant.parameters import Scenario
from hpm.systems.trajectories import PaperTrajectory

from ..output.drawing import figure_dot, render_graphviz

__all__ = ["diagram_graphviz", "render_diagram", "STYLES"]

STYLES = ("figure", "drake")


def diagram_graphviz(controller: str, scenario: Scenario, style: str = "figure") -> str:
    """The Graphviz source of the variant's Diagram: ``figure``, the Fig. 9
    blocks and their signals (:func:`hpm.analysis.output.drawing.figure_dot`), or
    ``drake``, Drake's own graph without the data loggers."""
    if style not in STYLES:
        raise ValueError(f"style = {style!r}: must be one of {list(STYLES)}")
    loop = build_controller(controller, PaperTrajectory(1), scenario, with_logs=style == "figure")
    if style == "figure":
        return figure_dot(loop.diagram)
    return loop.diagram.GetGraphvizString(max_depth=1)


def render_diagram(controller: str, scenario: Scenario, path, style: str = "figure") -> Path:
    """Draw the diagram the builder of ``controller`` makes, to ``path``."""
    return render_graphviz(diagram_graphviz(controller, scenario, style), path)

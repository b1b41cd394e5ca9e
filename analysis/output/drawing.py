"""Drawings of Diagrams: the Fig. 9 block diagram drawn from a closed loop's
own Diagram, and Graphviz sources rendered to files (through pygraphviz).

Only the figure's blocks and the connections between them are drawn, each
edge labelled with its signal, unit and size (a vector per leg: 3 on the
paper's rig, 6 on a hexapod); the rig's blocks (actuator, plant,
sensors) sit in one ``rig`` cluster, whose plumbing (scene graph, applied
forces) is folded into it, and the logs are left out. Forward path left to
right, the measurement fed back beneath it.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path

from hpm.diagrams.variants import FIG9_BLOCKS

from .files import atomic_path

__all__ = ["SIGNALS", "FORMATS", "figure_edges", "figure_dot", "render_graphviz"]

FORMATS = ("svg", "png", "pdf")

# Signal and unit of each output port the figure's blocks connect.
SIGNALS = {
    "desired_motion": "q_d, q̇_d, q̈_d [m, rad]",
    "desired_lengths": "l_d [m]",
    "desired_length_rates": "l̇_d [m/s]",
    "computed_force": "F_L [N]",
    "contour_error": "E_r [m]",
    "velocity_command": "V [m/s]",
    "valve_command": "u_v [V]",
    "actuator_force": "F [N]",
    "measured_lengths": "l_m [m]",
    "state": "l, l̇ [m, m/s]",
}
RIG = ("stroke_sensors", "plant", "hydraulic_actuator")
# Edges into these run back from the rig: drawn beneath, not ranking the layout.
FEEDBACK_SOURCES = ("stroke_sensors",)


def figure_edges(diagram, *, sizes: bool = False) -> list[tuple]:
    """``(source block, output port, target block, input port)`` of every
    connection of ``diagram`` between two of the Fig. 9 blocks, with the
    vector's size last when ``sizes``."""
    edges = []
    for (target, in_index), (source, out_index) in diagram.connection_map().items():
        src, dst = source.get_name(), target.get_name()
        if src in FIG9_BLOCKS and dst in FIG9_BLOCKS:
            port = source.get_output_port(out_index)
            edge = (src, port.get_name(), dst, target.get_input_port(in_index).get_name())
            edges.append(edge + (port.size(),) if sizes else edge)
    return sorted(edges)


def figure_dot(diagram) -> str:
    """Graphviz source of the Fig. 9 drawing of ``diagram``."""
    present = [name for name in FIG9_BLOCKS if diagram.HasSubsystemNamed(name)]
    lines = [f'digraph "{diagram.get_name()}" {{',
             '  rankdir=LR; nodesep=0.45; ranksep=0.5; newrank=true;',
             '  node [shape=box, style="rounded,filled", fillcolor="#eef3fb", '
             'fontname="Helvetica", fontsize=20, margin="0.2,0.12"];',
             '  edge [fontname="Helvetica", fontsize=14, color="#444444"];']
    lines.append('  subgraph cluster_rig { label="rig"; fontname="Helvetica"; fontsize=18; '
                 'style="rounded,dashed"; color="#888888";')
    lines += [f'    "{name}";' for name in RIG if name in present]
    lines.append('  }')
    # Declared top to bottom: the force path above, the contour loop below.
    order = ("trajectory_source", "inverse_dynamics", "inverse_kinematics", "valve_law", "ccpm",
             "contour_error")
    lines += [f'  "{name}";' for name in order if name in present]
    for src, out_port, dst, in_port, size in figure_edges(diagram, sizes=True):
        label = f"{SIGNALS.get(out_port, out_port)} ({size})"
        attributes = f'id="{src}.{out_port}->{dst}.{in_port}", label="{label}"'
        if src in FEEDBACK_SOURCES:
            # Laid out as a forward edge from its target, drawn back to it:
            # the measurement returns beneath the forward path.
            lines.append(f'  "{dst}" -> "{src}" [{attributes}, dir=back, style=dashed];')
        elif dst in FEEDBACK_SOURCES:
            lines.append(f'  "{src}" -> "{dst}" [{attributes}, constraint=false];')
        else:
            lines.append(f'  "{src}" -> "{dst}" [{attributes}];')
    if "stroke_sensors" in present:
        lines.append('  { rank=same; "stroke_sensors"; "hydraulic_actuator"; }')
    lines.append('}')
    return "\n".join(lines) + "\n"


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

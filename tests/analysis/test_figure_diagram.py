"""The Fig. 9 drawing of each variant, rendered in a browser at page width."""

from __future__ import annotations

import html
import json
import re

import pytest

from browser import browser
from hpm.analysis.output.drawing import figure_dot
from hpm.analysis.output.drawing import render_graphviz
from hpm.diagrams.registry import controller_entry
from hpm.diagrams.variants import CONTROLLERS, build_controller
from hpm.plant.parameters import Scenario
from hpm.systems.trajectories import PaperTrajectory

# Starts a browser, several busy processes: never beside a test that starts more.
pytestmark = pytest.mark.xdist_group(name="both_cores")

# Measures every text and lists every edge of the inlined drawing, into #result.
PAGE = """<!doctype html><html><body style="margin:0">
<div id="drawing" style="width:1000px">{svg}</div><pre id="result"></pre>
<script>
const svg = document.querySelector("#drawing svg");
svg.setAttribute("width", "1000px"); svg.removeAttribute("height");
const texts = [...svg.querySelectorAll("text")].map(
  t => [t.textContent, t.getBoundingClientRect().height]);
const edges = [...svg.querySelectorAll("g.edge")].map(g => g.id);
document.getElementById("result").textContent = JSON.stringify({{texts, edges}});
</script></body></html>"""


def _connections(diagram, blocks):
    """Connections between the named blocks, read from the Diagram itself."""
    out = set()
    for (target, i), (source, o) in diagram.connection_map().items():
        if source.get_name() in blocks and target.get_name() in blocks:
            out.add(f"{source.get_name()}.{source.get_output_port(o).get_name()}->"
                    f"{target.get_name()}.{target.get_input_port(i).get_name()}")
    return out


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_figure_drawing_is_legible_at_page_width_and_draws_the_diagram(controller, tmp_path):
    loop = build_controller(controller, PaperTrajectory(1), Scenario(name="paper"), duration=1.0)
    svg_path = render_graphviz(figure_dot(loop.diagram), tmp_path / f"{controller}.svg")
    svg = svg_path.read_text()
    svg = svg[svg.index("<svg"):]
    page = tmp_path / "page.html"
    page.write_text(PAGE.format(svg=svg))
    dom = browser(page, tmp_path, dump_dom=True, size="1200,900")
    found = json.loads(html.unescape(re.search(r'<pre id="result">(.*?)</pre>', dom, re.S)
                                     .group(1)))
    heights = {}
    for text, height in found["texts"]:
        heights[text] = max(heights.get(text, 0.0), height)
    blocks = controller_entry(controller).blocks
    for name in blocks:
        assert heights.get(name, 0.0) >= 10.0, (name, heights.get(name))
    assert set(found["edges"]) == _connections(loop.diagram, set(blocks))
    assert len(found["edges"]) >= len(blocks)

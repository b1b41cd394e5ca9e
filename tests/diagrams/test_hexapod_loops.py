"""The four controllers on the reference hexapod (scenarios/hexapod.yaml):
each closes its loops on the three reference motions, holds home under
gravity as eqs. 23 and 25 say it must, and is drawn and animated with its six
legs."""

from __future__ import annotations

import html
import json
import re

import numpy as np
import pytest

from hpm.analysis.run.metrics import run_metrics
from hpm.analysis.run.simulation import run_log
from hpm.diagrams.variants import CONTROLLERS, build_controller
from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics
from hpm.plant.multibody import constraint_gaps
from hpm.plant.scenario import load_scenario
from hpm.systems.motions import resolve_path
from hpm.systems.trajectories import CallableTrajectory

MOTIONS = ("heave", "roll_yaw", "sway")

@pytest.fixture(scope="module")
def hexapod():
    return load_scenario("hexapod")


@pytest.fixture(scope="module")
def runs(hexapod):
    """Each controller on each motion for 2 s in Drake's Simulator: the log,
    its metrics and the widest ball-constraint gap at the end."""
    out = {}
    for name in MOTIONS:
        path = resolve_path(name, hexapod)
        for controller in CONTROLLERS:
            loop = build_controller(controller, path, hexapod, duration=2.0)
            simulator = loop.make_simulator()
            simulator.AdvanceTo(2.0)
            context = simulator.get_context()
            gap = constraint_gaps(loop.rig.model, loop.rig.model.plant.GetMyContextFromRoot(context))
            log = run_log(loop, context)
            out[name, controller] = (log, run_metrics(log), float(np.max(gap)))
    return out


@pytest.mark.parametrize("name", list(MOTIONS))
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_each_controller_closes_its_loops_on_each_motion(runs, name, controller):
    log, metrics, gap = runs[name, controller]
    assert log.legs == 6 and log.data.shape == (201, 1 + 12 + 6 * 8)
    assert np.all(np.isfinite(log.data))
    assert gap < 1e-4, gap
    iae = np.array(metrics["iae_mm_s"])
    assert np.all(iae < 20.0), iae  # a few mm at most over 2 s
    if name == "heave":
        assert max(metrics["saturated_share"]) == 0.0, metrics["saturated_share"]


@pytest.mark.parametrize("name", list(MOTIONS))
def test_computed_force_lowers_the_summed_iae(runs, name):
    for plain, forced in (("velocity", "velocity_force"), ("ccpm", "ccpm_force")):
        assert sum(runs[name, forced][1]["iae_mm_s"]) < sum(runs[name, plain][1]["iae_mm_s"])


def test_holding_home_under_gravity(hexapod):
    """At rest at home: with computed force every leg's error stays below
    0.1 mm; under velocity control the valve must be opened by ``k2 F`` to
    carry the load ``F``, which the proportional law gives only from an error
    ``e = k2 F / (k1 K_p)`` (eqs. 23, 25)."""
    home = np.array(hexapod.rig.support.home_pose)
    hold = CallableTrajectory(lambda t: (home.copy(), np.zeros(6), np.zeros(6)), name="home")
    logs = {}
    for controller in ("velocity", "velocity_force"):
        loop = build_controller(controller, hold, hexapod, duration=2.0)
        simulator = loop.make_simulator()
        simulator.AdvanceTo(2.0)
        logs[controller] = run_log(loop, simulator.get_context())
    error = logs["velocity_force"].per_leg("l{i}_ref_m") - logs["velocity_force"].per_leg("l{i}_m")
    assert np.max(np.abs(error)) < 1e-4
    c = hexapod.controller
    force = inverse_dynamics(RigDynamicsModel.from_rig(hexapod.rig), home)
    expected = (np.asarray(c.k2_V_per_N) * force
                / (np.asarray(c.k1_V_per_mm_s) * 1e3 * c.kp_per_s))
    log = logs["velocity"]
    steady = (log.per_leg("l{i}_ref_m") - log.per_leg("l{i}_m"))[-20:].mean(axis=0)
    np.testing.assert_allclose(steady, expected, rtol=0.02)
    assert np.all(expected > 5e-4)  # a load the test can see: about 1 mm


def test_the_drawing_is_the_hexapods_diagram_with_vectors_of_six(hexapod):
    from hpm.analysis.output.drawing import figure_dot, figure_edges

    loop = build_controller("ccpm_force", resolve_path("heave", hexapod),
                            hexapod, duration=1.0)
    edges = figure_edges(loop.diagram, sizes=True)
    dot = figure_dot(loop.diagram)
    drawn = set(re.findall(r'id="([^"]+)"', dot))
    assert drawn == {f"{s}.{o}->{d}.{i}" for s, o, d, i, _ in edges}
    sizes = {o: size for _, o, _, _, size in edges}
    assert sizes["desired_motion"] == 18 and sizes["valve_command"] == 6
    assert sizes["state"] == loop.rig.model.plant.num_multibody_states()
    assert all(size == 6 for o, size in sizes.items()
               if o not in ("desired_motion", "state")), sizes
    assert 'label="l_d [m] (6)"' in dot


def _synchronous(page: str) -> str:
    """The recording's commands handled as the page loads (it fetches them from
    data: URLs after loading), then the names of every object in the scene
    written into ``#result`` for --dump-dom to read."""
    page = re.sub(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)\s*'
                  r'\.then\(res => res\.arrayBuffer\(\)\)\s*'
                  r'\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);',
                  r'viewer.handle_command_bytearray(Uint8Array.from(atob("\1"), '
                  r'c => c.charCodeAt(0)));', page)
    listing = ('<pre id="result"></pre><script>const names = []; '
               'viewer.scene.traverse(o => names.push(o.name)); '
               'document.getElementById("result").textContent = JSON.stringify(names);</script>')
    return page.replace("</body>", listing + "</body>")


@pytest.mark.xdist_group(name="both_cores")  # a browser
def test_a_browser_finds_the_six_legs_of_the_hexapods_animation(hexapod, tmp_path):
    from browser import browser

    from hpm.analysis.run.animation import animate

    path, _ = animate("velocity_force", resolve_path("heave", hexapod), hexapod,
                      tmp_path / "animation.html", 0.5)
    page = tmp_path / "inspected.html"
    page.write_text(_synchronous(path.read_text()))
    dom = browser(page, tmp_path, dump_dom=True, size="900,700")
    names = json.loads(html.unescape(re.search(r'<pre id="result">(.*?)</pre>', dom, re.S)
                                     .group(1)))
    for i in range(1, 7):
        assert f"barrel_{i}" in names and f"rod_{i}" in names, i
        assert f"actual_{i}" in names and f"desired_{i}" in names, i
    assert "barrel_7" not in names and "platform" in names and "support_column" not in names

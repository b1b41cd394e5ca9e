"""The valve's linear law from either description: the paper's k1, k2 as they
are; a rated valve's as the chord of its full-command orifice
characteristic, checked against the orifice law written here."""

import math

import numpy as np
import pytest

from hpm.plant.parameters import Cylinder, Friction, Geometry, RatedValve, Valve
from hpm.plant.scenario import load_scenario, scenario_from_document
from hpm.plant.valves import linear_valve, rig_valve
from hpm.systems.hydraulics import actuator_constants, rig_actuator_constants

HEXAPOD = load_scenario("hexapod")


def _orifice_flow(u, p_load, rated_flow, rated_drop, supply, limit):
    """Merritt's critically centred four-way valve, return at 0 [m^3/s]:
    ``Q_N (u / u_max) sqrt((P_s - sgn(u) P_L) / dp_N)``."""
    return rated_flow * (u / limit) * np.sqrt((supply - np.sign(u) * p_load) / rated_drop)


def test_the_paper_valve_gives_its_own_constants_to_the_bit():
    law = linear_valve(Valve(), Cylinder(), 3)
    assert np.array_equal(law.k1_V_per_mm_s, Valve().k1_V_per_mm_s)
    assert np.array_equal(law.k1, np.asarray(Valve().k1_V_per_mm_s) / 1e-3)
    assert np.array_equal(law.k2, Valve().k2_V_per_N)
    # Its flow at full command and no load, A u_max / k1, by hand.
    area = math.pi * 0.025**2 / 4
    np.testing.assert_allclose(law.flow_limit, area * 10.0 / (np.array([20.6, 19.1, 20.2])),
                               rtol=1e-14)


def test_a_rated_valve_by_hand():
    valve = RatedValve(rated_flow_l_min=[30.0, 40.0, 50.0], rated_pressure_drop_Pa=5e6,
                       command_limit_V=8.0)
    cylinder = Cylinder(bore_m=0.04, supply_pressure_Pa=1.2e7)
    law = linear_valve(valve, cylinder, 3)
    area = math.pi * 0.04**2 / 4
    no_load = np.array([30.0, 40.0, 50.0]) / 60_000 * math.sqrt(12.0 / 5.0)
    np.testing.assert_allclose(law.k1, area * 8.0 / no_load, rtol=1e-14)
    np.testing.assert_allclose(law.k2, 8.0 / (area * 1.2e7), rtol=1e-14)
    np.testing.assert_allclose(law.flow_limit, no_load, rtol=1e-14)


def test_the_chord_meets_the_orifice_law_at_no_load_and_stall_and_asks_no_less_between():
    valve, cylinder = RatedValve(), Cylinder(bore_m=0.05, supply_pressure_Pa=7e6)
    law = linear_valve(valve, cylinder, 1)
    area, supply, limit = law.area, cylinder.supply_pressure_Pa, valve.command_limit_V
    rated = valve.rated_flow_l_min / 60_000

    def orifice(u, p):
        return _orifice_flow(u, p, rated, valve.rated_pressure_drop_Pa, supply, limit)

    # Full command: the no-load speed and the stall force are the law's.
    np.testing.assert_allclose(law.command(orifice(limit, 0.0) / area, 0.0), limit, rtol=1e-14)
    np.testing.assert_allclose(law.command(0.0, area * supply), limit, rtol=1e-14)
    # Resisting loads (F >= 0 with v >= 0): wherever the linear law's command
    # is in range, the orifice valve's is no larger.
    rng = np.random.default_rng(7)
    speed_share, force_share = rng.uniform(0, 1, (2, 20_000))
    v = speed_share * orifice(limit, 0.0) / area
    f = force_share * area * supply
    u_linear = law.command(v, f)
    inside = u_linear <= limit
    u_orifice = limit * (area * v) / orifice(limit, f / area)  # flow is linear in u
    assert inside.sum() > 5_000
    assert np.all(u_orifice[inside] <= u_linear[inside] * (1 + 1e-12))


def test_the_actuator_and_the_rig_take_the_valve_constants_from_the_one_law():
    law = rig_valve(HEXAPOD.rig)
    c = rig_actuator_constants(HEXAPOD.rig)
    assert np.array_equal(c.k1, law.k1) and np.array_equal(c.k2, law.k2)
    assert c.area == law.area
    # The hexapod's controller holds the same constants, as written to 5 digits.
    np.testing.assert_allclose(HEXAPOD.controller.k1_V_per_mm_s, law.k1_V_per_mm_s, rtol=2e-5)
    np.testing.assert_allclose(HEXAPOD.controller.k2_V_per_N, law.k2, rtol=2e-5)
    paper = actuator_constants(Valve(), Cylinder(), Friction(), Geometry())
    assert np.array_equal(paper.k1, np.asarray(Valve().k1_V_per_mm_s) / 1e-3)


def test_the_hexapod_valve_is_a_rated_one_on_its_own_cylinder():
    rig = HEXAPOD.rig
    assert isinstance(rig.valve, RatedValve)
    area = math.pi * rig.cylinder.bore_m**2 / 4
    no_load = 40.0 / 60_000 * math.sqrt(rig.cylinder.supply_pressure_Pa / 7e6)
    np.testing.assert_allclose(rig_valve(rig).k1, area * 10.0 / no_load, rtol=1e-14)


def test_a_rated_valve_is_chosen_by_its_tag_and_checked_as_any_field():
    from hpm.plant.errors import ScenarioError
    from hpm.plant.files import Tagged

    tagged = {"rig": {"valve": Tagged("RatedValve", {"rated_flow_l_min": [20.0, 30.0, 40.0]})}}
    rig = scenario_from_document(tagged, "t", "t").rig
    area = math.pi * 0.025**2 / 4
    np.testing.assert_allclose(rig_valve(rig).flow_limit,
                               np.array([20.0, 30.0, 40.0]) / 60_000 * math.sqrt(1e6 / 7e6),
                               rtol=1e-14)
    np.testing.assert_allclose(rig_valve(rig).k2, 10.0 / (area * 1e6), rtol=1e-14)
    # Untagged, the valve is the paper's, which has no rated flow.
    with pytest.raises(ScenarioError, match=r"rig\.valve\.rated_flow_l_min"):
        scenario_from_document({"rig": {"valve": {"rated_flow_l_min": 40.0}}}, "t", "t")
    short = {"rig": {"valve": Tagged("RatedValve", {"rated_flow_l_min": [20.0, 30.0]})}}
    with pytest.raises(ScenarioError, match=r"rig\.valve\.rated_flow_l_min"):
        scenario_from_document(short, "t", "t")

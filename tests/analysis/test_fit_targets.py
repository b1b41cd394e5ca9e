"""The fit's data files: the paper's targets, the candidates, and refusals
that name the field, the value and what is allowed. No simulation runs."""

import math
import textwrap

import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.errors import TargetsError
from hpm.analysis.fit.candidates import load_candidates
from hpm.analysis.fit.targets import load_targets, select_targets

# NOTES.md section 7, Table 3 [mm s]: (trajectory, controller) -> cylinders 1-3.
TABLE3 = {("1", "velocity"): (41.0597, 46.7235, 47.2582),
          ("1", "velocity_force"): (39.8707, 43.7352, 24.9348),
          ("2", "velocity"): (162.8768, 202.9674, 88.6916),
          ("2", "velocity_force"): (97.3378, 176.5577, 83.3361)}


def test_paper_targets_are_table_3():
    targets = load_targets("paper_table3")
    iae = {(t.trajectory, t.controller, t.cylinder): t.value for t in targets.values
           if t.kind == "iae"}
    assert len(iae) == 12
    for (trajectory, controller), values in TABLE3.items():
        for cylinder, value in enumerate(values, start=1):
            assert iae[(trajectory, controller, cylinder)] == value
    # Section 5.2's constants
    k1 = [t.value for t in targets.values if t.kind == "k1"]
    k2 = [t.value for t in targets.values if t.kind == "k2"]
    assert k1 == [0.0206, 0.0191, 0.0202] and k2 == [0.0470, 0.0314, 0.0314]
    # Section 5.3: cylinder 3 of trajectory 1 falls "to 52.7 %" (52.76 %, truncated).
    assert iae[("1", "velocity_force", 3)] / iae[("1", "velocity", 3)] == pytest.approx(
        0.527, abs=1e-3)


def test_table4_statements_are_checkable_relations():
    targets = load_targets("paper_table3")
    relations = {r.name: r for r in targets.relations}
    assert len(relations) == 4
    ccpm = {("ccpm", "1"): [10.0, 10.0, 10.0], ("ccpm", "2"): [10.0, 10.0, 10.0]}
    # under CCPM, force computation: cylinder 1 of trajectory 1 much better,
    # 2 and 3 worse (3 by 1.86x), trajectory 2 a little better
    iae = {**ccpm, ("ccpm_force", "1"): [5.0, 12.0, 18.6], ("ccpm_force", "2"): [9.0, 9.0, 9.0]}
    for relation in relations.values():
        assert relation.holds(relation.ratio(iae)), relation.name
        assert relation.residual(relation.ratio(iae)) == pytest.approx(0.0, abs=1e-12)
    iae[("ccpm_force", "1")] = [9.0, 9.0, 10.0]
    assert not relations["t1_cylinder_1_improves_markedly"].holds(0.9)
    r3 = relations["t1_cylinder_3_worse_186"]
    assert not r3.holds(1.0) and r3.residual(1.0) == pytest.approx(math.log(1.0 / 1.86))
    r2 = relations["t2_mild_improvement"]
    assert not r2.holds(1.05) and not r2.holds(0.5)
    assert r2.residual(1.05) == pytest.approx(math.log(1.05)) and r2.residual(0.85) == 0.0
    assert r2.ratio({("ccpm_force", "2"): [1, 2, 3], ("ccpm", "2"): [2, 2, 2]}) == 1.0
    assert targets.runs == {(c, t) for c in ("velocity", "velocity_force", "ccpm", "ccpm_force")
                            for t in ("1", "2")}


@pytest.mark.parametrize("selection, labels", [
    ("a", {"a1.1", "a1.2", "a1.3", "a2.1", "a2.2", "a2.3"}),
    ("velocity_force:2", {"b2.1", "b2.2", "b2.3"}),
    ("1,calibration", {"a1.1", "a1.2", "a1.3", "b1.1", "b1.2", "b1.3", "k1.1", "k1.2", "k1.3",
                       "k2.1", "k2.2", "k2.3"}),
])
def test_fit_on_selects_the_union(selection, labels):
    targets = load_targets("paper_table3")
    fitted, held, fitted_relations, held_relations = select_targets(targets, selection)
    assert {t.label for t in fitted} == labels
    assert len(fitted) + len(held) == len(targets.values)
    assert not fitted_relations and len(held_relations) == 4


def test_fit_on_all_takes_everything():
    targets = load_targets("paper_table3")
    fitted, held, fitted_relations, _ = select_targets(targets, "all")
    assert len(fitted) == 18 and not held and len(fitted_relations) == 4


def test_fit_on_that_selects_nothing_is_refused():
    targets = load_targets("paper_table3")
    for word in ("c", "3", "a:3", "bogus"):
        with pytest.raises(TargetsError, match=f"'--fit-on' = '{word}'.*selects nothing"):
            select_targets(targets, word)


def _targets(tmp_path, body: str):
    path = tmp_path / "mine.yaml"
    path.write_text(textwrap.dedent(body))
    return path


GOOD = """\
    name: mine
    iae:
      - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: 30.0}
"""


def test_a_users_own_targets_file(tmp_path):
    path = _targets(tmp_path, GOOD + """\
      - {trajectory: 2, controller: velocity_force, cylinder: 3, iae_mm_s: 12.5}
    calibration:
      k1_V_per_mm_s: [0.02, 0.02, 0.02]
    """)
    targets = load_targets(path)
    assert [t.label for t in targets.values] == ["a1.1", "b2.3", "k1.1", "k1.2", "k1.3"]
    assert targets.runs == {("velocity", "1"), ("velocity_force", "2")}


@pytest.mark.parametrize("body, field, words", [
    ("iae:\n  - {trajectory: 1, controller: e, cylinder: 1, iae_mm_s: 3}\n",
     "iae[0].controller", "unknown controller"),
    ("iae:\n  - {trajectory: 3, controller: a, cylinder: 1, iae_mm_s: 3}\n",
     "iae[0].trajectory", "unknown trajectory"),
    ("iae:\n  - {trajectory: missing.yaml, controller: a, cylinder: 1, iae_mm_s: 3}\n",
     "iae[0].trajectory", "unknown trajectory: no such waypoint file"),
    ("iae:\n  - {trajectory: 1, controller: a, cylinder: 4, iae_mm_s: 3}\n",
     "iae[0].cylinder", "cylinder out of range"),
    ("iae:\n  - {trajectory: 1, controller: a, cylinder: 0, iae_mm_s: 3}\n",
     "iae[0].cylinder", "cylinder out of range"),
    ("iae:\n  - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: 0}\n",
     "iae[0].iae_mm_s", "must be a finite number in [1e-06, 1e+07]"),
    ("iae:\n  - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: -2.5}\n",
     "iae[0].iae_mm_s", "must be a finite number in [1e-06, 1e+07]"),
    ("iae:\n  - {trajectory: 1, controller: a, cylinder: 1, iae_mm: 3}\n",
     "iae[0].iae_mm", "unknown key"),
    ("iae:\n  - {trajectory: 1, controller: a, cylinder: 1}\n",
     "iae[0].iae_mm_s", "missing"),
    ("iea:\n  - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: 3}\n",
     "iea", "unknown key"),
    ("iae:\n  - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: 3}\n"
     "  - {trajectory: 1, controller: velocity, cylinder: 1, iae_mm_s: 4}\n",
     "iae[1]", "gives the same value as iae[0]"),
    ("calibration:\n  k1_V_per_mm_s: [0.02, 0.02]\n",
     "calibration.k1_V_per_mm_s", "list of 3 constants"),
    ("calibration:\n  k2_V_per_N: [0.02, -0.02, 0.03]\n",
     "calibration.k2_V_per_N[1]", "must be a finite number in [1e-06, 10]"),
])
def test_bad_targets_are_refused_naming_the_field(tmp_path, body, field, words):
    path = _targets(tmp_path, body)
    with pytest.raises(TargetsError) as err:
        load_targets(path)
    assert err.value.field == field
    assert words in err.value.allowed
    assert str(path) in str(err.value)


RELATION = """\
    relations:
      - name: r
        numerator: {trajectory: 1, controller: d, cylinder: 1}
        denominator: {trajectory: 1, controller: c, cylinder: 1}
"""


@pytest.mark.parametrize("extra, field, words", [
    ("", "relations[0]", "bad relation: needs 'below', 'above'"),
    ("        below: 0\n", "relations[0].below", "a ratio must be a finite number in [1e-06, 1e+06]"),
    ("        about: 1.8\n        below: 2\n", "relations[0].about", "takes no 'below'"),
    ("        below: 0.5\n        above: 0.9\n", "relations[0].below", "must be > above = 0.9"),
    ("        below: 0.8\n        tolerance: 0.1\n", "relations[0].tolerance",
     "a tolerance goes with 'about'"),
    ("        about: 1.8\n        tolerance: 2\n", "relations[0].tolerance", "in (0, 1)"),
    ("        below: 0.8\n        over: 2\n", "relations[0].over", "unknown key"),
])
def test_bad_relations_are_refused(tmp_path, extra, field, words):
    path = _targets(tmp_path, RELATION + extra)
    with pytest.raises(TargetsError) as err:
        load_targets(path)
    assert err.value.field == field and words in err.value.allowed


def test_relation_sides_are_checked(tmp_path):
    body = RELATION.replace("cylinder: 1}\n        denominator", "cylinder: [1, 4]}\n"
                            "        denominator") + "        below: 1\n"
    with pytest.raises(TargetsError) as err:
        load_targets(_targets(tmp_path, body))
    assert err.value.field == "relations[0].numerator.cylinder"
    same = RELATION.replace("controller: c", "controller: d") + "        below: 1\n"
    with pytest.raises(TargetsError, match="numerator and denominator are the same"):
        load_targets(_targets(tmp_path, same))


def test_the_command_line_refuses_a_bad_targets_file_before_anything_runs(tmp_path, capsys):
    path = _targets(tmp_path, "iae:\n  - {trajectory: 1, controller: z, cylinder: 1, "
                              "iae_mm_s: 3}\n")
    code = main(["fit", "--targets", str(path), "--fit-on", "a", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "iae[0].controller" in err[0] and "'z'" in err[0] and "velocity" in err[0]
    assert not (tmp_path / "o").exists()


def test_shipped_candidates_are_argued_and_bounded():
    candidates = load_candidates("candidates")
    keys = candidates.keys
    for key in ("rig.support.counterbalance_force_N", "rig.valve.k1_V_per_mm_s[0]",
                "rig.valve.k2_V_per_N[2]", "rig.valve.dead_zone_V[1]", "rig.friction.coulomb_N[2]",
                "rig.friction.viscous_N_s_per_m[0]", "rig.valve.null_offset_V[2]",
                "rig.valve.bandwidth_hz", "controller.computation_delay_s",
                "rig.actuator.bulk_modulus_Pa", "rig.actuator.hose_volume_m3",
                "rig.sensors.filter_hz", "simulation.duration_s"):
        assert key in keys
    orifice = load_candidates("candidates_orifice")
    assert set(orifice.keys) == set(keys) - {"rig.actuator.bulk_modulus_Pa",
                                             "rig.actuator.hose_volume_m3"}
    assert orifice.document["rig"]["actuator"].tag == "OrificeActuator"
    for p in candidates.parameters:
        assert p.low < p.high and p.low <= p.start <= p.high
        assert len(p.reason.split()) >= 8, p.key
        for u in (0.0, 0.37, 1.0):
            assert p.low <= p.from_unit(u) <= p.high
        assert p.from_unit(p.to_unit(p.start)) == pytest.approx(p.start, rel=1e-9)
    # the authors' support model: about 100 N per cylinder at the home pose
    per_cylinder = (8.5 + 38.5) * 9.81 / 3 + 6.5 * 9.81 - candidates.controller_counterbalance_N / 3
    assert per_cylinder == pytest.approx(100.0, abs=1.0)
    delay = next(p for p in candidates.parameters if p.key == "controller.computation_delay_s")
    assert {delay.from_unit(u) for u in [i / 70 for i in range(71)]} == {
        round(0.002 + 0.001 * k, 3) for k in range(8)}


def _candidates(tmp_path, parameters: str):
    path = tmp_path / "cands.yaml"
    path.write_text("scenario: paper\nparameters:\n" + textwrap.indent(
        textwrap.dedent(parameters), "  "))
    return path


REASON = "reason: because the rig says so"


@pytest.mark.parametrize("parameters, field, words", [
    (f"rig.friction.coulomb_Nm: {{low: 0, high: 1, {REASON}}}\n",
     "parameters.rig.friction.coulomb_Nm", "not a scenario key"),
    (f"rig.sensors.seed: {{low: 0, high: 1, {REASON}}}\n",
     "parameters.rig.sensors.seed", "must be a number field"),
    (f"controller.k1_V_per_mm_s[0]: {{low: 0.01, high: 0.03, {REASON}}}\n",
     "parameters.controller.k1_V_per_mm_s[0]", "derived for each candidate rig"),
    (f"rig.friction.coulomb_N: {{low: -5, high: 10, {REASON}}}\n",
     "parameters.rig.friction.coulomb_N.low", "the scenario refuses it"),
    (f"rig.friction.coulomb_N: {{low: 0, high: 10, scale: log, {REASON}}}\n",
     "parameters.rig.friction.coulomb_N.low", "must be > 0 on a log scale"),
    (f"rig.friction.coulomb_N: {{low: 10, high: 5, {REASON}}}\n",
     "parameters.rig.friction.coulomb_N.high", "must be > low"),
    (f"rig.friction.coulomb_N: {{low: 0, high: 10, scale: cubic, {REASON}}}\n",
     "parameters.rig.friction.coulomb_N.scale", "must be one of"),
    ("rig.friction.coulomb_N: {low: 0, high: 10}\n",
     "parameters.rig.friction.coulomb_N.reason", "missing"),
    ("rig.friction.coulomb_N: {low: 0, high: 10, reason: why}\n",
     "parameters.rig.friction.coulomb_N.reason", "must say in words"),
    (f"controller.computation_delay_s: {{low: 0.002, high: 0.009, step: 0.002, {REASON}}}\n",
     "parameters.controller.computation_delay_s.step", "whole steps"),
    (f"rig.friction.coulomb_N: {{low: 0, high: 10, start: 20, {REASON}}}\n",
     "parameters.rig.friction.coulomb_N.start", "must be in [0, 10]"),
    (f"rig.friction.coulomb_N: {{low: 0, high: 10, bounds: 3, {REASON}}}\n",
     "parameters.rig.friction.coulomb_N.bounds", "unknown key"),
])
def test_bad_candidates_are_refused_naming_the_field(tmp_path, parameters, field, words):
    with pytest.raises(TargetsError) as err:
        load_candidates(_candidates(tmp_path, parameters))
    assert err.value.field == field, err.value
    assert words in err.value.allowed


def test_a_field_of_the_other_actuator_needs_it_set(tmp_path):
    path = _candidates(tmp_path, f"rig.actuator.bulk_modulus_Pa: {{low: 1.0e+8, high: 1.0e+9, "
                                 f"{REASON}}}\n")
    with pytest.raises(TargetsError, match="SteadyActuator"):
        load_candidates(path)
    text = path.read_text().replace("parameters:", "set:\n  rig.actuator: "
                                    "!CompressibleActuator {}\nparameters:")
    path.write_text(text)
    (p,) = load_candidates(path).parameters
    assert p.start == 7.0e8

"""Sweep files and --set: checked before anything runs, samples from the seed alone."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy import stats

from hpm import data_path
from hpm.analysis.cli.main import main
from hpm.analysis.sweep.spec import load_sweep
from hpm.plant.scenario import apply_overrides, parse_assignment
from hpm.plant.errors import InputError, ScenarioError
from hpm.plant.scenario import load_scenario

GOOD = {
    "scenario": "paper",
    "parameters": {"rig.friction.coulomb_N": {"distribution": "uniform", "low": 0.0,
                                              "high": 20.0}},
    "controllers": ["a"],
    "trajectories": [1],
    "duration_s": 1.0,
    "samples": 2,
}


def _with(**changes):
    doc = {k: v for k, v in GOOD.items()}
    for key, value in changes.items():
        if value is None:
            doc.pop(key, None)
        else:
            doc[key] = value
    return doc


def _param(spec):
    return _with(parameters={"rig.friction.coulomb_N": spec})


BAD = [
    # (document or text, field named)
    ("name: [unclosed", "document"),
    ("- a list", "document"),
    (_with(sample=3), "sample"),
    (_with(scenario="no_such_rig"), "scenario"),
    (_with(parameters={"rig.friction.colomb_N": {"distribution": "uniform", "low": 0,
                                                 "high": 1}}),
     "parameters.rig.friction.colomb_N"),
    (_with(parameters={"controller.k1_V_per_mm_s[3]": {"distribution": "normal", "std": 0.01,
                                                       "low": -1, "high": 1,
                                                       "relative": True}}),
     "parameters.controller.k1_V_per_mm_s[3]"),
    (_with(parameters={"rig.sensors.seed": {"distribution": "uniform", "low": 0, "high": 1}}),
     "parameters.rig.sensors.seed.distribution"),
    (_param({"distribution": "lognormal", "low": 0, "high": 1}),
     "parameters.rig.friction.coulomb_N.distribution"),
    (_param({"distribution": "uniform", "low": 5.0, "high": 1.0}),
     "parameters.rig.friction.coulomb_N.high"),
    (_param({"distribution": "uniform", "low": 0.0}), "parameters.rig.friction.coulomb_N.high"),
    (_param({"distribution": "normal", "mean": 5.0, "std": 1.0, "low": 0.0}),
     "parameters.rig.friction.coulomb_N.high"),
    (_param({"distribution": "normal", "mean": 5.0, "std": -1.0, "low": 0.0, "high": 9.0}),
     "parameters.rig.friction.coulomb_N.std"),
    (_param({"distribution": "choice", "values": []}),
     "parameters.rig.friction.coulomb_N.values"),
    (_param({"distribution": "choice", "values": [1.0, 2.0], "weights": [1.0]}),
     "parameters.rig.friction.coulomb_N.weights"),
    (_param({"distribution": "grid", "low": 0.0, "high": 1.0, "count": 0}),
     "parameters.rig.friction.coulomb_N.count"),
    (_param({"distribution": "uniform", "low": 0.0, "high": 1.0, "values": [1]}),
     "parameters.rig.friction.coulomb_N.values"),
    (_param({"distribution": "uniform", "lo": 0.0, "high": 1.0}),
     "parameters.rig.friction.coulomb_N.lo"),
    (_param({"distribution": "uniform", "low": -0.1, "high": 0.1, "relative": True}),
     "parameters.rig.friction.coulomb_N.relative"),  # the base value is 0
    (_with(controllers=["velocity", "pid"]), "controllers[1]"),
    (_with(trajectories=[1, 3]), "trajectories[1]"),
    (_with(trajectories=["missing.yaml"]), "trajectories[0]"),
    (_with(trajectories=["heav"]), "trajectories[0]"),
    (_with(trajectories=[1, "sway"]), "trajectories[1]"),  # the paper's rig has no x
    (_with(duration_s=0), "duration_s"),
    (_with(samples=0), "samples"),
    (_with(samples=2.5), "samples"),
    (_with(seed=-1), "seed"),
    (_with(uncertainty="no_such_set"), "uncertainty"),
    (_with(set={"rig.friction.coulomb_N": -5.0}), "rig.friction.coulomb_N"),
]


@pytest.mark.parametrize("document, field", BAD, ids=[f"{k}-{f}" for k, (_, f) in
                                                       enumerate(BAD)])
def test_bad_sweep_files_are_refused_naming_the_field(tmp_path, document, field):
    path = tmp_path / "bad.yaml"
    path.write_text(document if isinstance(document, str) else yaml.safe_dump(document))
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.field == field, str(err.value)
    assert f"'{field}'" in str(err.value)


def test_a_bad_sweep_file_ends_the_command_with_status_2(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_with(samples=0)))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "field 'samples' = 0" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_samples_depend_on_the_seed_and_sample_alone(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_with(samples=3, seed=7)))
    three = load_sweep(path).runs()
    five = load_sweep(path).with_options(samples=5).runs()
    assert [r.values for r in five[:3]] == [r.values for r in three]
    assert len({r.values["rig.friction.coulomb_N"] for r in five}) == 5
    path.write_text(yaml.safe_dump(_with(samples=3, seed=8)))
    assert load_sweep(path).runs()[0].values != three[0].values


def test_a_truncated_relative_normal_has_the_moments_of_its_formula(tmp_path):
    path = tmp_path / "n.yaml"
    path.write_text(yaml.safe_dump(_with(parameters={
        "controller.k2_V_per_N[1]": {"distribution": "normal", "std": 0.04, "low": -0.05,
                                     "high": 0.1, "relative": True}}, samples=4000)))
    spec = load_sweep(path)
    x = np.array([spec.sample_values(i)["controller.k2_V_per_N[1]"] for i in range(4000)])
    x = x / 0.0314 - 1.0
    expected = stats.truncnorm(-0.05 / 0.04, 0.1 / 0.04, loc=0.0, scale=0.04)
    assert x.min() >= -0.05 and x.max() <= 0.1
    # 4000 draws: the mean to 4 standard errors
    assert abs(x.mean() - expected.mean()) < 4 * expected.std() / np.sqrt(4000)
    assert x.std() == pytest.approx(expected.std(), rel=0.05)


def test_grid_crosses_grids_and_choice_takes_listed_values(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump(_with(parameters={
        "controller.ccpm.kv_per_s": {"distribution": "grid", "low": 10.0, "high": 40.0,
                                     "count": 4},
        "rig.sensors.seed": {"distribution": "grid", "values": [3, 4]},
        "rig.payload.mass_kg": {"distribution": "choice", "values": [30.0, 40.0],
                                "weights": [0.0, 1.0]},
    }, controllers=["a", "b"], trajectories=[1, 2], samples=2)))
    runs = load_sweep(path).runs()
    assert len(runs) == 2 * 8 * 2 * 2
    points = {(r.values["controller.ccpm.kv_per_s"], r.values["rig.sensors.seed"])
              for r in runs}
    assert points == {(kv, m) for kv in (10.0, 20.0, 30.0, 40.0) for m in (3, 4)}
    assert {r.values["rig.payload.mass_kg"] for r in runs} == {40.0}


def test_motions_are_placed_on_the_base_rig_and_travel_to_workers(tmp_path):
    """A shipped motion by name and a motion file beside the sweep: each is
    its sines about the base rig's home, labelled by its name, and the same
    path after a round trip through pickle (as a worker receives it)."""
    import pickle

    (tmp_path / "nod.yaml").write_text(
        "duration_s: 2.0\nmotion:\n  pitch_rad:\n"
        "    - {amplitude: 0.02, frequency_hz: 0.25, phase_rad: 0.5}\n")
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(_with(scenario="hexapod", parameters=None,
                                         trajectories=["heave", "nod.yaml"])))
    spec = load_sweep(path)
    assert [label for label, _ in spec.trajectories] == ["heave", "nod"]
    home = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # scenarios/hexapod.yaml
    t = np.linspace(0.0, 1.0, 11)
    heave, nod = (home + np.outer(np.sin(2 * np.pi * 0.5 * t), [0, 0, 0.05, 0, 0, 0]),
                  home + np.outer(np.sin(2 * np.pi * 0.25 * t + 0.5), [0, 0, 0, 0, 0.02, 0]))
    for (_, data), expected in zip(spec.trajectories, (heave, nod)):
        for trajectory in (data, pickle.loads(pickle.dumps(data))):
            np.testing.assert_allclose(trajectory.evaluate(t)[0], expected, rtol=0,
                                       atol=1e-15)
    path.write_text(yaml.safe_dump(_with(scenario="hexapod", parameters=None,
                                         trajectories=["heave", "heaves"])))
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert str(err.value).endswith("field 'trajectories[1]' = 'heaves': must be 1, 2, a "
                                   "motion (heave, roll_yaw, sway) or a waypoint or motion "
                                   "file *.yaml")


def test_a_sweep_cannot_vary_the_home_a_motion_is_placed_about(tmp_path):
    """A motion is placed once about the base home: varying the home beside
    it is refused, naming the key, before anything runs."""
    varied = {"rig.support.home_pose[2]": {"distribution": "uniform", "low": 0.98,
                                           "high": 1.02}}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(_with(scenario="hexapod", parameters=varied,
                                         trajectories=["heave"])))
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert "'rig.support.home_pose[2]': cannot vary the home pose beside a motion ('heave'" \
        in str(err.value)


def test_the_shipped_sweep_and_uncertainty_set_load():
    spec = load_sweep("monte_carlo")
    assert spec.source == str(data_path("sweeps", "monte_carlo.yaml"))
    keys = [p.key for p in spec.parameters]
    for key in ("rig.payload.mass_kg", "controller.k1_V_per_mm_s[2]", "controller.k2_V_per_N[0]",
                "rig.friction.coulomb_N", "rig.valve.dead_zone_V",
                "rig.actuator.bulk_modulus_Pa"):
        assert key in keys
    assert all(p.reason for p in spec.parameters)
    assert spec.scenario_document["rig"]["actuator"].tag == "CompressibleActuator"
    # every sample of the shipped set is a usable scenario
    for sample in range(20):
        load_scenario("paper", [parse_assignment("rig.actuator=!CompressibleActuator {}"),
                                *spec.sample_values(sample).items()])


def test_the_shipped_hexapod_sweep_and_uncertainty_set_load():
    """Every leg's friction and valve constants, the payload's mass and centre
    of mass, each with its reason; 6 samples of 4 controllers on 3 motions;
    every sample a usable hexapod scenario, its mass within 20 % of 250 kg."""
    spec = load_sweep("hexapod_monte_carlo")
    assert spec.legs == 6 and spec.run_count == 6 * 4 * 3
    assert [label for label, _ in spec.trajectories] == ["heave", "roll_yaw", "sway"]
    keys = [p.key for p in spec.parameters]
    assert keys == (["rig.platform.mass_kg"] + [f"rig.platform.com_m[{i}]" for i in range(3)]
                    + [f"rig.friction.viscous_N_s_per_m[{i}]" for i in range(6)]
                    + [f"controller.k1_V_per_mm_s[{i}]" for i in range(6)]
                    + [f"controller.k2_V_per_N[{i}]" for i in range(6)])
    assert all(p.reason for p in spec.parameters)
    for sample in range(spec.samples):
        values = spec.sample_values(sample)
        assert 200.0 <= values["rig.platform.mass_kg"] <= 300.0
        scenario = load_scenario("hexapod", values)
        assert abs(scenario.rig.platform.com_m[2] - 0.10) <= 0.05


# --set


def test_set_changes_a_list_item_the_file_leaves_out():
    base = load_scenario("realistic")
    changed = load_scenario("realistic", [parse_assignment("rig.valve.k1_V_per_mm_s[2]=0.03"),
                                          parse_assignment("simulation.time_step_s=5e-4")])
    assert changed.rig.valve.k1_V_per_mm_s == base.rig.valve.k1_V_per_mm_s[:2] + [0.03]
    assert changed.simulation.time_step_s == 5e-4
    assert changed.controller == base.controller and changed.name == "realistic"


def test_set_gives_the_message_the_file_gives(tmp_path):
    text = data_path("scenarios", "paper.yaml").read_text().replace("coulomb_N: 0.0",
                                                                    "coulomb_N: -3.0")
    path = tmp_path / "paper.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as in_file:
        load_scenario(path)
    with pytest.raises(ScenarioError) as from_set:
        load_scenario("paper", [parse_assignment("rig.friction.coulomb_N=-3")])
    assert (from_set.value.field, from_set.value.value, from_set.value.allowed) == \
        (in_file.value.field, in_file.value.value, in_file.value.allowed)


@pytest.mark.parametrize("text, field", [
    ("rig.friction.coulomb=1", "rig.friction.coulomb"),
    ("controller.k2_V_per_N[5]=1", "controller.k2_V_per_N[5]"),
    ("rig.payload.mass_kg[0]=1", "rig.payload.mass_kg[0]"),
    ("rig.cylinder.model=3", "rig.cylinder.model"),
    ("simulation.duration_s=[1", "simulation.duration_s"),
    ("no_equals_sign", "--set"),
])
def test_bad_set_is_refused_before_anything_runs(tmp_path, capsys, text, field):
    code = main(["simulate", "--controller", "a", "--trajectory", "1", "--out",
                 str(tmp_path / "run"), "--set", text])
    assert code == 2
    assert f"'{field}'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_overrides_leave_the_document_given_alone():
    document = {"rig": {"friction": {"coulomb_N": 1.0}}}
    changed = apply_overrides(document, {"rig.friction.coulomb_N": 2.0,
                                         "controller.k1_V_per_mm_s[1]": 0.02})
    assert document == {"rig": {"friction": {"coulomb_N": 1.0}}}
    assert changed["controller"]["k1_V_per_mm_s"] == [0.0206, 0.02, 0.0202]


@pytest.mark.parametrize("command", [
    ["simulate", "--controller", "a", "--trajectory", "1"],
    ["reproduce", "--no-animation"],
    ["sweep", "monte_carlo"],
])
def test_every_command_with_set_checks_it_first(tmp_path, capsys, command):
    out = tmp_path / "out"
    code = main(command + ["--out", str(out), "--set", "rig.friction.coulomb_N=-2"])
    assert code == 2
    assert "field 'rig.friction.coulomb_N' = -2.0: must be a finite number in [0, " in \
        capsys.readouterr().err
    assert not (out / "results.parquet").exists() and not (out / "report.html").exists()

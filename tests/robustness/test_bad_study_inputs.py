"""Bad input to the study commands, as a careless or hostile user would give it:
sweep files and the files they name (scenarios, uncertainty sets, waypoints),
targets and candidates files, run folders given to ``hpm compare``, ``--set``,
``hpm tune``, ``hpm linearize``, ``hpm fit`` and ``hpm reproduce`` arguments,
output paths. Each
case exits 2 before anything runs, with one line of at most 300 characters
naming the file and the field, no traceback, and leaves nothing in or beside
its folder."""

import json
import os
import shutil
import time
from pathlib import Path

import pytest
import yaml

from hpm.analysis.cli.main import main

BIG = 50 * 2**20  # a 50 MB file, sparse: refused by its size, never read

SWEEP = {"name": "s", "scenario": "paper",
         "parameters": {"rig.friction.coulomb_N": {"distribution": "uniform", "low": 0.0,
                                                   "high": 20.0}},
         "controllers": ["a"], "trajectories": [1], "duration_s": 0.1, "samples": 1}
WAYPOINTS = ("waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
             "  - {t_s: 1, z_m: 0.62, alpha_rad: 0, beta_rad: 0}\n")
# A free platform's (the hexapod's) six coordinates.
WAYPOINTS_6 = ("waypoints:\n"
               "  - {t_s: 0, x_m: 0, y_m: 0, z_m: 1.0, roll_rad: 0, pitch_rad: 0, yaw_rad: 0}\n"
               "  - {t_s: 1, x_m: 0, y_m: 0, z_m: 1.01, roll_rad: 0, pitch_rad: 0, yaw_rad: 0}\n")


def _sweep(**changes):
    doc = dict(SWEEP)
    for key, value in changes.items():
        if value is None:
            doc.pop(key)
        else:
            doc[key] = value
    return doc


def _param(key, spec):
    return _sweep(parameters={key: spec})


def _uniform(low, high, **more):
    return {"distribution": "uniform", "low": low, "high": high, **more}


# (case, sweep document (a mapping over SWEEP's, YAML text or bytes), other files, needles)
SWEEP_FILES = [
    ("sweep not UTF-8", b"name: s\xff\n", {}, ["s.yaml", "not UTF-8"]),
    ("sweep larger than the cap", b"#" * 300_000, {}, ["s.yaml", "larger than"]),
    ("sweep of 50 MB", "sparse", {}, ["s.yaml", "larger than"]),
    ("sweep is a folder", "dir", {}, ["s.yaml", "not a regular file"]),
    ("sweep is a FIFO", "fifo", {}, ["s.yaml", "not a regular file"]),
    ("sweep link to a device", ("link", "/dev/zero"), {}, ["s.yaml", "not a regular file"]),
    ("sweep with a duplicate key", "samples: 1\nsamples: 2\n", {}, ["s.yaml", "'samples'"]),
    ("sweep is a list", "- 1\n- 2\n", {}, ["s.yaml", "'document'"]),
    ("sweep is a string", "just words\n", {}, ["s.yaml", "'document'"]),
    ("sweep YAML syntax", "name: [s\n", {}, ["s.yaml", "'document'"]),
    ("sweep nested too deep", "name: " + "[" * 100 + "]" * 100 + "\n", {},
     ["s.yaml", "nests deeper"]),
    ("sweep python tag", "name: !!python/object/apply:os.system ['true']\n", {},
     ["s.yaml", "'document'"]),
    ("sweep unknown key", _sweep(sample=3), {}, ["s.yaml", "'sample'"]),
    ("sweep name with newlines", _sweep(name="a\nb\nc"), {}, ["s.yaml", "'name'"]),
    ("sweep name empty", _sweep(name=""), {}, ["s.yaml", "'name'"]),
    ("sweep name a number", _sweep(name=5), {}, ["s.yaml", "'name'"]),
    ("sweep name a path", _sweep(name="../up"), {}, ["s.yaml", "'name'"]),
    ("sweep description a list", _sweep(description=["a"]), {}, ["s.yaml", "'description'"]),
    # the base scenario and the files named inside
    ("scenario /etc/passwd", _sweep(scenario="/etc/passwd"), {}, ["s.yaml", "'scenario'"]),
    ("scenario /proc/version", _sweep(scenario="/proc/version"), {}, ["s.yaml", "'scenario'"]),
    ("scenario file missing", _sweep(scenario="gone.yaml"), {}, ["s.yaml", "'scenario'"]),
    ("scenario name unknown", _sweep(scenario="no_such_rig"), {}, ["s.yaml", "'scenario'"]),
    ("scenario a number", _sweep(scenario=5), {}, ["s.yaml", "'scenario'"]),
    ("scenario a folder", _sweep(scenario="rig.yaml"), {"rig.yaml": "dir"},
     ["rig.yaml", "not a regular file"]),
    ("scenario not UTF-8", _sweep(scenario="rig.yaml"), {"rig.yaml": b"name: \xe9\n"},
     ["rig.yaml", "not UTF-8"]),
    ("scenario with a bad value", _sweep(scenario="rig.yaml"),
     {"rig.yaml": "rig:\n  payload:\n    mass_kg: -1\n"}, ["rig.yaml", "'rig.payload.mass_kg'"]),
    ("scenario is a list", _sweep(scenario="rig.yaml"), {"rig.yaml": "- a\n- b\n"},
     ["rig.yaml", "'document'"]),
    ("scenario link to /etc/passwd", _sweep(scenario="rig.yaml"),
     {"rig.yaml": ("link", "/etc/passwd")}, ["rig.yaml", "'document'"]),
    ("set not a mapping", _sweep(set=[1]), {}, ["s.yaml", "'set'"]),
    ("set unknown key", _sweep(set={"rig.friction.colomb_N": 1}), {},
     ["s.yaml", "'rig.friction.colomb_N'"]),
    ("set a bad value", _sweep(set={"rig.payload.mass_kg": -1.0}), {},
     ["'rig.payload.mass_kg'"]),
    ("set an index out of range", _sweep(set={"controller.k1_V_per_mm_s[5]": 0.02}), {},
     ["s.yaml", "'controller.k1_V_per_mm_s[5]'"]),
    ("set an unknown actuator", "name: s\nset:\n  rig.actuator: !TurboActuator {}\n"
     "controllers: [a]\ntrajectories: [1]\nduration_s: 0.1\n", {}, ["'rig.actuator'"]),
    ("uncertainty set missing", _sweep(uncertainty="no_such_set"), {},
     ["s.yaml", "'uncertainty'"]),
    ("uncertainty /etc/passwd", _sweep(uncertainty="/etc/passwd"), {},
     ["s.yaml", "'uncertainty'"]),
    ("uncertainty a number", _sweep(uncertainty=3), {}, ["s.yaml", "'uncertainty'"]),
    ("uncertainty with an unknown key", _sweep(uncertainty="u.yaml"),
     {"u.yaml": "parameters: {}\nsamples: 3\n"}, ["u.yaml", "'samples'"]),
    ("uncertainty without parameters", _sweep(uncertainty="u.yaml"), {"u.yaml": "name: u\n"},
     ["u.yaml", "'parameters'"]),
    ("uncertainty not UTF-8", _sweep(uncertainty="u.yaml"), {"u.yaml": b"\xff\xfe"},
     ["u.yaml", "not UTF-8"]),
    # parameters
    ("parameters a list", _sweep(parameters=[1]), {}, ["s.yaml", "'parameters'"]),
    ("parameter not a scenario key", _param("rig.friction.colomb_N", _uniform(0, 1)), {},
     ["s.yaml", "'parameters.rig.friction.colomb_N'"]),
    ("parameter key malformed", _param("rig..x", _uniform(0, 1)), {},
     ["s.yaml", "'parameters.rig..x'"]),
    ("parameter index out of range", _param("controller.k1_V_per_mm_s[3]", _uniform(0, 1)), {},
     ["s.yaml", "'parameters.controller.k1_V_per_mm_s[3]'"]),
    ("parameter not a mapping", _param("rig.friction.coulomb_N", 5), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N'"]),
    ("parameter named like a result column", _param("controller", {
        "distribution": "choice", "values": [1, 2]}), {}, ["s.yaml", "'parameters.controller'",
                                                           "results column"]),
    ("parameter named status", _param("status", {"distribution": "choice", "values": [1]}),
     {}, ["s.yaml", "'parameters.status'"]),
    ("parameter over a tagged section", _param("rig.actuator", {
        "distribution": "grid", "values": ["a", "b"]}), {}, ["s.yaml", "'parameters.rig.actuator'"]),
    ("parameter over a section", _param("rig.friction", {
        "distribution": "choice", "values": [{"coulomb_N": 1.0}]}), {},
     ["s.yaml", "'parameters.rig.friction'"]),
    ("parameter over the geometry's kind", _param("rig.geometry", {
        "distribution": "choice", "values": ["a", "b"]}), {},
     ["s.yaml", "'parameters.rig.geometry'", "section"]),
    ("parameter of another geometry's kind", _param("rig.geometry.base_angles_deg[0]",
                                                    _uniform(0, 40)), {},
     ["s.yaml", "'parameters.rig.geometry.base_angles_deg[0]"]),
    ("parameter index beyond the hexapod's legs", _sweep(
        scenario="hexapod", parameters={"controller.k1_V_per_mm_s[6]": _uniform(0.01, 0.02)}),
     {}, ["s.yaml", "'parameters.controller.k1_V_per_mm_s[6]'", "6 items"]),
    ("parameters overlapping", _sweep(parameters={
        "controller.k1_V_per_mm_s": {"distribution": "choice", "values": [[0.02, 0.02, 0.02]]},
        "controller.k1_V_per_mm_s[0]": _uniform(0.01, 0.02)}), {},
     ["s.yaml", "'parameters.controller.k1_V_per_mm_s[0]'"]),
    ("distribution unknown", _param("rig.friction.coulomb_N", _uniform(0, 1, distribution="beta")),
     {}, ["s.yaml", "'parameters.rig.friction.coulomb_N.distribution'"]),
    ("distribution missing", _param("rig.friction.coulomb_N", {"low": 0, "high": 1}), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.distribution'"]),
    ("setting unknown", _param("rig.friction.coulomb_N", _uniform(0, 1, lo=0)), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.lo'"]),
    ("setting of another distribution", _param("rig.friction.coulomb_N",
                                               _uniform(0, 1, values=[1])), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.values'"]),
    ("reason not a string", _param("rig.friction.coulomb_N", _uniform(0, 1, reason=[1])), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.reason'"]),
    ("relative not a bool", _param("rig.friction.coulomb_N", _uniform(0, 1, relative="yes")),
     {}, ["s.yaml", "'parameters.rig.friction.coulomb_N.relative'"]),
    ("relative on a base of 0", _param("rig.friction.coulomb_N",
                                       _uniform(-0.1, 0.1, relative=True)), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.relative'"]),
    ("uniform low above high", _param("rig.friction.coulomb_N", _uniform(5, 1)), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.high'"]),
    ("uniform low missing", _param("rig.friction.coulomb_N", {"distribution": "uniform",
                                                              "high": 1}), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.low'"]),
    ("uniform low NaN", "name: s\nparameters:\n  rig.friction.coulomb_N: {distribution: "
     "uniform, low: .nan, high: 1}\ncontrollers: [a]\ntrajectories: [1]\nduration_s: 0.1\n", {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.low'"]),
    ("uniform high infinite", "name: s\nparameters:\n  rig.friction.coulomb_N: {distribution: "
     "uniform, low: 0, high: .inf}\ncontrollers: [a]\ntrajectories: [1]\nduration_s: 0.1\n", {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.high'"]),
    ("uniform high 1e309", "name: s\nparameters:\n  rig.friction.coulomb_N: {distribution: "
     "uniform, low: 0, high: 1e309}\ncontrollers: [a]\ntrajectories: [1]\nduration_s: 0.1\n", {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.high'"]),
    ("uniform high of 400 digits", "name: s\nparameters:\n  rig.friction.coulomb_N: "
     "{distribution: uniform, low: 0, high: " + "9" * 400 + "}\ncontrollers: [a]\n"
     "trajectories: [1]\nduration_s: 0.1\n", {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.high'"]),
    ("uniform low a string", _param("rig.friction.coulomb_N", _uniform("zero", 1)), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.low'"]),
    ("uniform below the field's range", _param("rig.payload.mass_kg", _uniform(-10, 20)), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.low'", "refuses"]),
    ("uniform above the field's range", _param("rig.friction.coulomb_N", _uniform(0, 1e6)), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.high'", "refuses"]),
    ("uniform above another field's value", _param("rig.valve.dead_zone_V", _uniform(0, 12)),
     {}, ["s.yaml", "'parameters.rig.valve.dead_zone_V.high'"]),
    ("uniform of infinite width", _param("rig.payload.com_height_m", _uniform(-1e308, 1e308)),
     {}, ["s.yaml", "'parameters.rig.payload.com_height_m.high'"]),
    ("uniform relative out of range", _param("rig.payload.mass_kg",
                                             _uniform(-2.0, 0.1, relative=True)), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.low'"]),
    ("uniform on a whole-number field", _param("rig.sensors.seed", _uniform(0, 5)), {},
     ["s.yaml", "'parameters.rig.sensors.seed.distribution'"]),
    ("uniform on a string field", _param("name", _uniform(0, 5)), {},
     ["s.yaml", "'parameters.name.distribution'"]),
    ("normal std 0", _param("rig.friction.coulomb_N", {"distribution": "normal", "std": 0,
                                                       "low": 0, "high": 9}), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.std'"]),
    ("normal std negative", _param("rig.friction.coulomb_N", {
        "distribution": "normal", "std": -1, "low": 0, "high": 9}), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.std'"]),
    ("normal std NaN", "name: s\nparameters:\n  rig.friction.coulomb_N: {distribution: normal,"
     " std: .nan, low: 0, high: 9}\ncontrollers: [a]\ntrajectories: [1]\nduration_s: 0.1\n", {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.std'"]),
    ("normal mean outside its bounds", _param("rig.friction.coulomb_N", {
        "distribution": "normal", "mean": 20, "std": 1, "low": 0, "high": 9}), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.high'"]),
    ("normal without high", _param("rig.friction.coulomb_N", {
        "distribution": "normal", "std": 1, "low": 0}), {},
     ["s.yaml", "'parameters.rig.friction.coulomb_N.high'"]),
    ("normal below the field's range", _param("rig.payload.mass_kg", {
        "distribution": "normal", "std": 1, "low": -5, "high": 40}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.low'"]),
    ("choice values empty", _param("rig.payload.mass_kg", {"distribution": "choice",
                                                           "values": []}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.values'"]),
    ("choice values not a list", _param("rig.payload.mass_kg", {"distribution": "choice",
                                                                "values": 30}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.values'"]),
    ("choice of mixed types", _param("rig.payload.mass_kg", {"distribution": "choice",
                                                             "values": [30.0, "abc"]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.values'"]),
    ("choice out of the field's range", _param("rig.payload.mass_kg", {
        "distribution": "choice", "values": [30.0, -1.0]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.values'"]),
    ("choice of lists for a number", _param("rig.payload.mass_kg", {
        "distribution": "choice", "values": [[30.0], [40.0]]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.values'"]),
    ("choice of numbers and lists", _param("controller.k1_V_per_mm_s", {
        "distribution": "choice", "values": [0.02, [0.02, 0.02, 0.02]]}), {},
     ["s.yaml", "'parameters.controller.k1_V_per_mm_s.values'"]),
    ("choice of booleans for a number", _param("rig.payload.mass_kg", {
        "distribution": "choice", "values": [True, False]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.values'"]),
    ("choice weights of another length", _param("rig.payload.mass_kg", {
        "distribution": "choice", "values": [30.0, 40.0], "weights": [1.0]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.weights'"]),
    ("choice weights negative", _param("rig.payload.mass_kg", {
        "distribution": "choice", "values": [30.0, 40.0], "weights": [1.0, -1.0]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.weights'"]),
    ("choice weights all 0", _param("rig.payload.mass_kg", {
        "distribution": "choice", "values": [30.0, 40.0], "weights": [0, 0]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.weights'"]),
    ("choice weights whose sum overflows", _param("rig.payload.mass_kg", {
        "distribution": "choice", "values": [30.0, 40.0], "weights": [1e308, 1e308]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.weights'"]),
    ("choice weights NaN", "name: s\nparameters:\n  rig.payload.mass_kg: {distribution: choice,"
     " values: [30, 40], weights: [1, .nan]}\ncontrollers: [a]\ntrajectories: [1]\n"
     "duration_s: 0.1\n", {}, ["s.yaml", "'parameters.rig.payload.mass_kg.weights'"]),
    ("grid count 0", _param("rig.payload.mass_kg", {"distribution": "grid", "low": 30,
                                                    "high": 40, "count": 0}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.count'"]),
    ("grid count 20000", _param("rig.payload.mass_kg", {"distribution": "grid", "low": 30,
                                                        "high": 40, "count": 20000}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.count'"]),
    ("grid count fractional", _param("rig.payload.mass_kg", {"distribution": "grid", "low": 30,
                                                             "high": 40, "count": 2.5}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.count'"]),
    ("grid values and count", _param("rig.payload.mass_kg", {
        "distribution": "grid", "values": [30.0], "count": 2}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.values'"]),
    ("grid of mixed types", _param("rig.payload.mass_kg", {
        "distribution": "grid", "values": [30.0, "abc"]}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.values'"]),
    ("grid out of the field's range", _param("rig.payload.mass_kg", {
        "distribution": "grid", "low": -10, "high": 40, "count": 3}), {},
     ["s.yaml", "'parameters.rig.payload.mass_kg.low'"]),
    ("grid of infinite width", _param("rig.payload.com_height_m", {
        "distribution": "grid", "low": -1e308, "high": 1e308, "count": 3}), {},
     ["s.yaml", "'parameters.rig.payload.com_height_m.high'"]),
    ("grid by count on a string field", _param("name", {
        "distribution": "grid", "low": 0, "high": 1, "count": 2}), {},
     ["s.yaml", "'parameters.name.values'"]),
    ("grid of 10^12 points", _sweep(parameters={
        key: {"distribution": "grid", "low": 1, "high": 2, "count": 10000}
        for key in ("rig.friction.coulomb_N", "rig.friction.viscous_N_s_per_m",
                    "rig.payload.mass_kg")}), {}, ["s.yaml", "'samples'", "runs"]),
    # controllers, trajectories and the files they name
    ("controllers empty", _sweep(controllers=[]), {}, ["s.yaml", "'controllers'"]),
    ("controllers a string", _sweep(controllers="a"), {}, ["s.yaml", "'controllers'"]),
    ("controller unknown", _sweep(controllers=["a", "pid"]), {}, ["s.yaml", "'controllers[1]'"]),
    ("controller twice", _sweep(controllers=["a", "velocity"]), {}, ["s.yaml", "'controllers'"]),
    ("trajectories empty", _sweep(trajectories=[]), {}, ["s.yaml", "'trajectories'"]),
    ("trajectory 3", _sweep(trajectories=[1, 3]), {}, ["s.yaml", "'trajectories[1]'"]),
    ("trajectory twice", _sweep(trajectories=[1, "1"]), {}, ["s.yaml", "'trajectories'"]),
    ("trajectory /etc/passwd", _sweep(trajectories=["/etc/passwd"]), {},
     ["s.yaml", "'trajectories[0]'"]),
    ("waypoint file missing", _sweep(trajectories=["gone.yaml"]), {},
     ["s.yaml", "'trajectories[0]'", "no such"]),
    ("waypoint file a folder", _sweep(trajectories=["w.yaml"]), {"w.yaml": "dir"},
     ["w.yaml", "'trajectories[0]'", "not a regular file"]),
    ("waypoint file not UTF-8", _sweep(trajectories=["w.yaml"]), {"w.yaml": b"waypoints: \xff\n"},
     ["w.yaml", "'trajectories[0]'", "not UTF-8"]),
    ("waypoint file of 50 MB", _sweep(trajectories=["w.yaml"]), {"w.yaml": "sparse"},
     ["w.yaml", "'trajectories[0]'", "larger than"]),
    ("waypoint time of 400 digits", _sweep(trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS.replace("t_s: 1,", "t_s: " + "9" * 400 + ",")},
     ["w.yaml", "'waypoints[1].t_s'"]),
    ("waypoint time beyond any run", _sweep(trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS.replace("t_s: 1,", "t_s: 1e9,")},
     ["w.yaml", "'waypoints[1].t_s'"]),
    ("waypoint height NaN", _sweep(trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS.replace("z_m: 0.62", "z_m: .nan")},
     ["w.yaml", "'waypoints[1].z_m'"]),
    ("waypoint angle written no", _sweep(trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS.replace("beta_rad: 0}\n  - {t_s: 1", "beta_rad: no}\n  - {t_s: 1")},
     ["w.yaml", "'waypoints[0].beta_rad'"]),
    ("waypoint key missing", _sweep(trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS.replace(", beta_rad: 0}\n", "}\n", 1)},
     ["w.yaml", "'waypoints[0]'"]),
    ("waypoint times not rising", _sweep(trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS.replace("t_s: 1,", "t_s: 0,")},
     ["w.yaml", "times must increase"]),
    ("waypoint file with a duplicate key", _sweep(trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS + "waypoints: []\n"}, ["w.yaml", "'waypoints'"]),
    ("waypoint roll beyond pi", _sweep(scenario="hexapod", parameters={},
                                       trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS_6.replace("roll_rad: 0, pitch_rad: 0, yaw_rad: 0}\n  - {t_s: 1",
                                    "roll_rad: 4, pitch_rad: 0, yaw_rad: 0}\n  - {t_s: 1")},
     ["w.yaml", "'waypoints[0].roll_rad'"]),
    ("waypoints of six coordinates and of three", _sweep(scenario="hexapod", parameters={},
                                                         trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS_6 + "  - {t_s: 2, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"},
     ["w.yaml", "'waypoints[2]'"]),
    ("six-coordinate waypoints on the paper rig", _sweep(trajectories=["w.yaml"]),
     {"w.yaml": WAYPOINTS_6}, ["s.yaml", "'trajectories[0]'", "gives 6 coordinates"]),
    ("waypoint path out of the workspace", _sweep(trajectories=["w.yaml"], duration_s=1.0),
     {"w.yaml": WAYPOINTS.replace("z_m: 0.62", "z_m: 0.98")},
     ["s.yaml", "'trajectories[0]'", "cylinder"]),
    ("paper path on the hexapod", _sweep(scenario="hexapod", parameters={}), {},
     ["s.yaml", "'trajectories[0]'", "scenario 'hexapod' has 6"]),
    ("paper path too long for the workspace", _sweep(duration_s=3600), {},
     ["s.yaml", "'trajectories[0]'", "cylinder"]),
    # run length, samples, seed
    ("duration 0", _sweep(duration_s=0), {}, ["s.yaml", "'duration_s'"]),
    ("duration negative", _sweep(duration_s=-1), {}, ["s.yaml", "'duration_s'"]),
    ("duration NaN", "name: s\ncontrollers: [a]\ntrajectories: [1]\nduration_s: .nan\n", {},
     ["s.yaml", "'duration_s'"]),
    ("duration of a billion seconds", _sweep(duration_s=1e9), {}, ["s.yaml", "'duration_s'"]),
    ("duration a string", _sweep(duration_s="10"), {}, ["s.yaml", "'duration_s'"]),
    ("duration below a sample", _sweep(duration_s=0.004), {}, ["s.yaml", "'duration_s'"]),
    ("samples 0", _sweep(samples=0), {}, ["s.yaml", "'samples'"]),
    ("samples fractional", _sweep(samples=2.5), {}, ["s.yaml", "'samples'"]),
    ("samples true", _sweep(samples=True), {}, ["s.yaml", "'samples'"]),
    ("samples ten million", _sweep(samples=10**7), {}, ["s.yaml", "'samples'"]),
    ("runs beyond the limit", _sweep(samples=10**6, controllers=["a", "b"]), {},
     ["s.yaml", "'samples'", "runs"]),
    ("seed negative", _sweep(seed=-1), {}, ["s.yaml", "'seed'"]),
    ("seed fractional", _sweep(seed=1.5), {}, ["s.yaml", "'seed'"]),
    ("seed a string", _sweep(seed="x"), {}, ["s.yaml", "'seed'"]),
]


def _results_of_another_sweep(d):
    import pyarrow as pa
    import pyarrow.parquet as pq

    (d / "out").mkdir()
    table = pa.table({"run": [0]}).replace_schema_metadata({"hpm.sweep.digest": "another"})
    pq.write_table(table, d / "out" / "results.parquet")


# (case, arguments after `hpm sweep {d}/s.yaml`, made before (a name, "name/" a folder, or a
# function of the folder), needles)
SWEEP_ARGUMENTS = [
    ("--samples 0", ["--samples", "0"], [], ["--samples"]),
    ("--samples a word", ["--samples", "many"], [], ["--samples"]),
    ("--duration negative", ["--duration", "-1"], [], ["--duration"]),
    ("--duration below a sample", ["--duration", "0.004"], [], ["--duration"]),
    ("--duration too long for the path", ["--duration", "3600"], [], ["--duration"]),
    ("--set without =", ["--set", "rig.payload.mass_kg"], [], ["--set"]),
    ("--set without a key", ["--set", "=1"], [], ["--set"]),
    ("--set unknown key", ["--set", "rig.nope=1"], [], ["'rig.nope'"]),
    ("--set out of range", ["--set", "rig.payload.mass_kg=-1"], [], ["'rig.payload.mass_kg'"]),
    ("--set a word for a number", ["--set", "rig.payload.mass_kg=abc"], [],
     ["'rig.payload.mass_kg'"]),
    ("--set 1e400", ["--set", "rig.payload.mass_kg=1e400"], [], ["'rig.payload.mass_kg'"]),
    ("--set 400 digits", ["--set", "rig.payload.mass_kg=" + "9" * 400], [],
     ["'rig.payload.mass_kg'"]),
    ("--set unclosed list", ["--set", "rig.payload.size_m=[1"], [], ["'rig.payload.size_m'"]),
    ("--set a section to a number", ["--set", "rig=5"], [], ["'rig'"]),
    ("--set an unknown actuator", ["--set", "rig.actuator=!TurboActuator {}"], [],
     ["'rig.actuator'"]),
    ("--set a name with a space", ["--set", "name=my rig"], [], ["'name'"]),
    ("--set a name with a newline", ["--set", "name=a\nb"], [], ["'name'"]),
    ("--set index of an index", ["--set", "controller.k1_V_per_mm_s[0][1]=1"], [],
     ["'controller.k1_V_per_mm_s[0][1]'"]),
    ("--set malformed key", ["--set", "rig..payload=1"], [], ["'rig..payload'"]),
    ("--jobs 0", ["--jobs", "0"], [], ["--jobs"]),
    ("--jobs 65", ["--jobs", "65"], [], ["--jobs"]),
    ("--dask-local 0", ["--dask-local", "0"], [], ["--dask-local"]),
    ("--scheduler not tcp", ["--scheduler", "http://127.0.0.1:8786"], [], ["--scheduler"]),
    ("--jobs with --scheduler", ["--jobs", "2", "--scheduler", "tcp://127.0.0.1:1"], [],
     ["--scheduler"]),
    ("--dashboard without Dask", ["--dashboard"], [], ["--dashboard", "--dask-local"]),
    ("--dashboard port beyond 65535", ["--dask-local", "1", "--dashboard", "127.0.0.1:99999"],
     [], ["--dashboard", "65535"]),
    ("--dashboard without a port", ["--dask-local", "1", "--dashboard", "localhost"], [],
     ["--dashboard", "HOST:PORT"]),
    ("--runs-per-task 0", ["--runs-per-task", "0"], [], ["--runs-per-task"]),
    ("--max-memory-per-run 10", ["--max-memory-per-run", "10"], [], ["--max-memory-per-run"]),
    ("--max-memory-per-run a word", ["--max-memory-per-run", "lots"], [],
     ["--max-memory-per-run"]),
    ("--out an existing file", [], ["out"], ["--out", "not a folder"]),
    ("--out below a file", ["--out", "{d}/file/out"], ["file"], ["--out", "not a folder"]),
    ("--out where nothing can be written", ["--out", "/proc/hpm_sweep"], [], ["/proc/hpm_sweep"]),
    ("--resume over a damaged table", ["--resume"], ["out/results.parquet"],
     ["results.parquet", "cannot be read"]),
    ("--resume over another sweep's table", ["--resume"], [_results_of_another_sweep],
     ["results.parquet", "another sweep"]),
]

TARGETS = "name: t\niae:\n  - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: 41.0}\n"
CANDIDATES = ("scenario: paper\nparameters:\n  rig.support.counterbalance_force_N:\n"
              "    {low: 300.0, high: 500.0, reason: a support force the rig may have}\n")


def _iae(**entry):
    row = {"trajectory": 1, "controller": "a", "cylinder": 1, "iae_mm_s": 41.0, **entry}
    return yaml.safe_dump({"name": "t", "iae": [{k: v for k, v in row.items()
                                                  if v is not None}]})


def _relation(**changes):
    relation = {"name": "r", "numerator": {"trajectory": 1, "controller": "b", "cylinder": 1},
                "denominator": {"trajectory": 1, "controller": "a", "cylinder": 1},
                "below": 0.9, **changes}
    return TARGETS + yaml.safe_dump({"relations": [{k: v for k, v in relation.items()
                                                    if v is not None}]})


# (case, targets file (text, bytes or a marker), other files, needles)
TARGET_FILES = [
    ("targets not UTF-8", b"name: t\xff\n", {}, ["t.yaml", "not UTF-8"]),
    ("targets of 50 MB", "sparse", {}, ["t.yaml", "larger than"]),
    ("targets a FIFO", "fifo", {}, ["t.yaml", "not a regular file"]),
    ("targets a list", "- 1\n", {}, ["t.yaml", "'document'"]),
    ("targets with a duplicate key", TARGETS + "name: u\n", {}, ["t.yaml", "'name'"]),
    ("targets unknown key", TARGETS + "measured: 1\n", {}, ["t.yaml", "'measured'"]),
    ("targets name with a newline", TARGETS.replace("name: t", 'name: "a\\nb"'), {},
     ["t.yaml", "'name'"]),
    ("targets without a value", "name: t\n", {}, ["t.yaml", "'iae'"]),
    ("iae not a list", "name: t\niae: 41\n", {}, ["t.yaml", "'iae'"]),
    ("iae entry not a mapping", "name: t\niae: [41]\n", {}, ["t.yaml", "'iae[0]'"]),
    ("iae entry unknown key", _iae(cyl=1), {}, ["t.yaml", "'iae[0].cyl'"]),
    ("iae value missing", _iae(iae_mm_s=None), {}, ["t.yaml", "'iae[0].iae_mm_s'"]),
    ("iae of 5e-324", _iae(iae_mm_s=5e-324), {}, ["t.yaml", "'iae[0].iae_mm_s'"]),
    ("iae of 1e300", _iae(iae_mm_s=1e300), {}, ["t.yaml", "'iae[0].iae_mm_s'"]),
    ("iae NaN", TARGETS.replace("41.0", ".nan"), {}, ["t.yaml", "'iae[0].iae_mm_s'"]),
    ("iae infinite", TARGETS.replace("41.0", ".inf"), {}, ["t.yaml", "'iae[0].iae_mm_s'"]),
    ("iae negative", _iae(iae_mm_s=-41.0), {}, ["t.yaml", "'iae[0].iae_mm_s'"]),
    ("iae a word", _iae(iae_mm_s="forty"), {}, ["t.yaml", "'iae[0].iae_mm_s'"]),
    ("iae of 400 digits", TARGETS.replace("41.0", "9" * 400), {},
     ["t.yaml", "'iae[0].iae_mm_s'"]),
    ("cylinder 4", _iae(cylinder=4), {}, ["t.yaml", "'iae[0].cylinder'"]),
    ("cylinder true", _iae(cylinder=True), {}, ["t.yaml", "'iae[0].cylinder'"]),
    ("target controller unknown", _iae(controller="pid"), {}, ["t.yaml", "'iae[0].controller'"]),
    ("target trajectory 3", _iae(trajectory=3), {}, ["t.yaml", "'iae[0].trajectory'"]),
    ("target trajectory /etc/passwd", _iae(trajectory="/etc/passwd"), {},
     ["t.yaml", "'iae[0].trajectory'"]),
    ("trajectory file missing", _iae(trajectory="gone.yaml"), {},
     ["t.yaml", "'iae[0].trajectory'"]),
    ("trajectory waypoint of 400 digits", _iae(trajectory="w.yaml"),
     {"w.yaml": WAYPOINTS.replace("t_s: 1,", "t_s: " + "9" * 400 + ",")},
     ["w.yaml", "'waypoints[1].t_s'"]),
    ("trajectory waypoints not UTF-8", _iae(trajectory="w.yaml"),
     {"w.yaml": b"waypoints: \xff\n"}, ["w.yaml", "'iae[0].trajectory'", "not UTF-8"]),
    ("the same value twice", TARGETS + "  - {trajectory: 1, controller: velocity, cylinder: 1, "
     "iae_mm_s: 40.0}\n", {}, ["t.yaml", "'iae[1]'"]),
    ("calibration not a mapping", TARGETS + "calibration: [1]\n", {},
     ["t.yaml", "'calibration'"]),
    ("calibration of two constants", TARGETS + "calibration:\n  k1_V_per_mm_s: [0.02, 0.02]\n",
     {}, ["t.yaml", "'calibration.k1_V_per_mm_s'"]),
    ("calibration constant 5e-324", TARGETS + "calibration:\n  k1_V_per_mm_s: "
     "[5.0e-324, 0.02, 0.02]\n", {}, ["t.yaml", "'calibration.k1_V_per_mm_s[0]'"]),
    ("calibration constant above the valve's range", TARGETS + "calibration:\n  k2_V_per_N: "
     "[0.05, 50.0, 0.03]\n", {}, ["t.yaml", "'calibration.k2_V_per_N[1]'"]),
    ("relations not a list", TARGETS + "relations: 5\n", {}, ["t.yaml", "'relations'"]),
    ("relation without a bound", _relation(below=None), {}, ["t.yaml", "'relations[0]'"]),
    ("relation of a run with itself", _relation(numerator={
        "trajectory": 1, "controller": "a", "cylinder": 1}), {}, ["t.yaml", "'relations[0]'"]),
    ("relation bound of 1e300", _relation(below=1e300), {}, ["t.yaml", "'relations[0].below'"]),
    ("relation bound of 5e-324", _relation(below=5e-324), {},
     ["t.yaml", "'relations[0].below'"]),
    ("relation tolerance 1.5", _relation(below=None, about=0.9, tolerance=1.5), {},
     ["t.yaml", "'relations[0].tolerance'"]),
    ("relation about and below", _relation(about=0.9), {}, ["t.yaml", "'relations[0].about'"]),
    ("relation side missing", _relation(denominator=None), {},
     ["t.yaml", "'relations[0].denominator'"]),
]


def _candidate(**spec):
    entry = {"low": 300.0, "high": 500.0, "reason": "a support force the rig may have", **spec}
    return yaml.safe_dump({"scenario": "paper", "parameters": {
        "rig.support.counterbalance_force_N": {k: v for k, v in entry.items() if v is not None}}})


def _candidate_key(key, low, high):
    return yaml.safe_dump({"scenario": "paper", "parameters": {key: {
        "low": low, "high": high, "reason": "a range this rig may have"}}})


# (case, candidates file, other files, needles)
CANDIDATE_FILES = [
    ("candidates not UTF-8", b"scenario: \xe9\n", {}, ["c.yaml", "not UTF-8"]),
    ("candidates a list", "- 1\n", {}, ["c.yaml", "'document'"]),
    ("candidates unknown key", CANDIDATES + "budget: 5\n", {}, ["c.yaml", "'budget'"]),
    ("candidates name with a newline", 'name: "a\\nb"\n' + CANDIDATES, {}, ["c.yaml", "'name'"]),
    ("candidates scenario /proc/version", CANDIDATES.replace("paper", "/proc/version"), {},
     ["c.yaml", "'scenario'"]),
    ("candidates scenario missing", CANDIDATES.replace("paper", "gone.yaml"), {},
     ["c.yaml", "'scenario'"]),
    ("candidates set a bad value", CANDIDATES + "set: {rig.payload.mass_kg: -3.0}\n", {},
     ["'rig.payload.mass_kg'"]),
    ("candidates without parameters", "scenario: paper\nparameters: {}\n", {},
     ["c.yaml", "'parameters'"]),
    ("candidate not a scenario key", _candidate_key("rig.nope", 0.0, 1.0), {},
     ["c.yaml", "'parameters.rig.nope'"]),
    ("candidate a string field", _candidate_key("name", 0.0, 1.0), {},
     ["c.yaml", "'parameters.name'"]),
    ("candidate a derived key", _candidate_key("controller.k1_V_per_mm_s[0]", 0.01, 0.03), {},
     ["c.yaml", "'parameters.controller.k1_V_per_mm_s[0]'"]),
    ("candidate without a reason", _candidate(reason=None), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.reason'"]),
    ("candidate reason of two words", _candidate(reason="looks fine"), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.reason'"]),
    ("candidate low above high", _candidate(low=600.0), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.high'"]),
    ("candidate low NaN", CANDIDATES.replace("low: 300.0", "low: .nan"), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.low'"]),
    ("candidate scale unknown", _candidate(scale="exp"), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.scale'"]),
    ("candidate log scale from 0", _candidate(low=0.0, scale="log"), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.low'"]),
    ("candidate step negative", _candidate(step=-1.0), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.step'"]),
    ("candidate step not dividing", _candidate(step=30.0), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.step'"]),
    ("candidate start outside", _candidate(start=900.0), {},
     ["c.yaml", "'parameters.rig.support.counterbalance_force_N.start'"]),
    ("candidate bound the scenario refuses", _candidate_key("rig.payload.mass_kg", 10.0, 1e6),
     {}, ["c.yaml", "'parameters.rig.payload.mass_kg.high'"]),
    ("candidate run length beyond the path", _candidate_key("simulation.duration_s", 1.0, 3600.0),
     {}, ["c.yaml", "'simulation.duration_s'"]),
    ("calibration run of 0 s", CANDIDATES + "controller:\n  calibration: {duration_s: 0}\n", {},
     ["c.yaml", "'controller.calibration.duration_s'"]),
    ("calibration window past the run", CANDIDATES + "controller:\n  calibration: "
     "{duration_s: 0.5, window_start_s: 0.5}\n", {},
     ["c.yaml", "'controller.calibration.window_start_s'"]),
    ("mass estimate factor 0", CANDIDATES + "controller:\n  mass_estimate_factor: 0\n", {},
     ["c.yaml", "'controller.mass_estimate_factor'"]),
    ("support model NaN", CANDIDATES + "controller:\n  counterbalance_force_N: .nan\n", {},
     ["c.yaml", "'controller.counterbalance_force_N'"]),
]

# (case, arguments after `hpm fit --targets {d}/t.yaml --candidates {d}/c.yaml`, made, needles)
FIT_ARGUMENTS = [
    ("--targets /etc/passwd", ["--targets", "/etc/passwd"], [], ["/etc/passwd", "'targets'"]),
    ("--targets missing", ["--targets", "{d}/gone.yaml"], [], ["gone.yaml", "'targets'"]),
    ("--candidates /proc/version", ["--candidates", "/proc/version"], [],
     ["/proc/version", "'candidates'"]),
    ("--fit-on a word", ["--fit-on", "everything"], [], ["--fit-on"]),
    ("--fit-on a trajectory not there", ["--fit-on", "a:3"], [], ["--fit-on"]),
    ("--budget 1", ["--budget", "1"], [], ["--budget"]),
    ("--seed negative", ["--seed", "-1"], [], ["--seed"]),
    ("fit --out an existing file", [], ["out"], ["--out", "not a folder"]),
    ("fit --out a folder of other files", [], ["out/notes.txt"], ["--out", "holds files"]),
    ("fit --resume over a damaged checkpoint", ["--resume", "--jobs", "1"],
     ["out/checkpoint.pkl"], ["checkpoint.pkl", "cannot be read"]),
    ("fit --scheduler not tcp", ["--scheduler", "udp://x:1"], [], ["--scheduler"]),
]

# (case, arguments after `hpm tune`, made, needles)
TUNE_ARGUMENTS = [
    ("tune --controller unknown", ["--controller", "pid", "--trajectory", "1"], [],
     ["--controller"]),
    ("tune --trajectory 3", ["--controller", "a", "--trajectory", "3"], [], ["--trajectory"]),
    ("tune --trajectory missing", ["--controller", "a", "--trajectory", "{d}/gone.yaml"], [],
     ["--trajectory", "no such"]),
    ("tune --trajectory not UTF-8", ["--controller", "a", "--trajectory", "{d}/w.yaml"],
     [("w.yaml", b"waypoints: \xff\n")], ["w.yaml", "not UTF-8"]),
    ("tune --trajectory of 400 digits", ["--controller", "a", "--trajectory", "{d}/w.yaml"],
     [("w.yaml", WAYPOINTS.replace("t_s: 1,", "t_s: " + "9" * 400 + ","))],
     ["w.yaml", "waypoints[1].t_s"]),
    ("tune --scenario /etc/passwd", ["--controller", "a", "--trajectory", "1", "--scenario",
                                     "/etc/passwd"], [], ["/etc/passwd", "'scenario'"]),
    ("tune --scenario with a bad value", ["--controller", "a", "--trajectory", "1",
                                          "--scenario", "{d}/rig.yaml"],
     [("rig.yaml", "controller:\n  kp_per_s: -1\n")], ["rig.yaml", "'controller.kp_per_s'"]),
    ("tune --population 1", ["--controller", "a", "--trajectory", "1", "--population", "1"],
     [], ["--population"]),
    ("tune --generations negative", ["--controller", "a", "--trajectory", "1",
                                     "--generations", "-1"], [], ["--generations"]),
    ("tune --seed negative", ["--controller", "a", "--trajectory", "1", "--seed", "-1"], [],
     ["--seed"]),
    ("tune --max-saturated-share 2", ["--controller", "a", "--trajectory", "1",
                                      "--max-saturated-share", "2"], [],
     ["--max-saturated-share"]),
    ("tune --min-gain-margin NaN", ["--controller", "a", "--trajectory", "1",
                                    "--min-gain-margin", "nan"], [], ["--min-gain-margin"]),
    ("tune --min-phase-margin infinite", ["--controller", "a", "--trajectory", "1",
                                          "--min-phase-margin", "inf"], [],
     ["--min-phase-margin"]),
    ("tune --check-poses negative", ["--controller", "a", "--trajectory", "1",
                                     "--check-poses", "-1"], [], ["--check-poses"]),
    ("tune --revert-tolerance 2", ["--controller", "a", "--trajectory", "1",
                                   "--revert-tolerance", "2"], [], ["--revert-tolerance"]),
    ("tune --duration below a sample", ["--controller", "a", "--trajectory", "1",
                                        "--duration", "0.004"], [], ["duration"]),
    ("tune --duration beyond the path", ["--controller", "a", "--trajectory", "1",
                                         "--duration", "3600"], [], ["trajectory", "cylinder"]),
    ("tune --samples without --robust", ["--controller", "a", "--trajectory", "1",
                                         "--samples", "3"], [], ["--samples"]),
    ("tune --jobs without --robust", ["--controller", "a", "--trajectory", "1", "--jobs", "2"],
     [], ["--jobs"]),
    ("tune --max-memory-per-run without --robust", ["--controller", "a", "--trajectory", "1",
                                                    "--max-memory-per-run", "2000"], [],
     ["--max-memory-per-run"]),
    ("tune --robust missing", ["--controller", "a", "--trajectory", "1", "--robust",
                               "{d}/gone.yaml"], [], ["gone.yaml", "'sweep'"]),
    ("tune --robust varying its gain", ["--controller", "a", "--trajectory", "1", "--robust",
                                        "{d}/s.yaml"],
     [("s.yaml", yaml.safe_dump(_param("controller.kp_per_s", _uniform(10.0, 30.0))))],
     ["s.yaml", "'parameters.controller.kp_per_s'"]),
    ("tune --robust not UTF-8", ["--controller", "a", "--trajectory", "1", "--robust",
                                 "{d}/s.yaml"], [("s.yaml", b"\xff")], ["s.yaml", "not UTF-8"]),
    ("tune --out an existing file", ["--controller", "a", "--trajectory", "1"], ["out"],
     ["--out", "not a folder"]),
    ("tune --out where nothing can be written", ["--controller", "a", "--trajectory", "1",
                                                 "--out", "/proc/hpm_tune"], [],
     ["/proc/hpm_tune"]),
]

# (case, arguments after `hpm linearize`, made, needles)
LINEARIZE_ARGUMENTS = [
    ("--pose of words", ["--pose", "a,b,c"], [], ["--pose"]),
    ("--pose of two values", ["--pose", "0.6,0"], [], ["--pose"]),
    ("--pose NaN", ["--pose", "nan,0,0"], [], ["--pose"]),
    ("--pose 1e400", ["--pose", "1e400,0,0"], [], ["--pose"]),
    ("--pose out of the workspace", ["--pose", "0.2,0,0"], [], ["pose"]),
    ("linearize --trajectory 3", ["--pose", "0.6,0,0", "--trajectory", "3"], [],
     ["--trajectory"]),
    ("linearize --trajectory of 400 digits", ["--pose", "0.6,0,0", "--trajectory",
                                              "{d}/w.yaml"],
     [("w.yaml", WAYPOINTS.replace("t_s: 1,", "t_s: " + "9" * 400 + ","))],
     ["w.yaml", "waypoints[1].t_s"]),
    ("linearize --trajectory a folder", ["--pose", "0.6,0,0", "--trajectory", "{d}/w.yaml"],
     ["w.yaml/"], ["w.yaml", "not a regular file"]),
    ("linearize the hexapod about a path of the paper's rig",
     ["--pose", "0,0,1,0,0,0", "--scenario", "hexapod", "--trajectory", "1"], [],
     ["trajectory '1'", "scenario 'hexapod' has 6"]),
    ("linearize --format xls", ["--pose", "0.6,0,0", "--format", "xls"], [], ["--format"]),
    ("linearize the hexapod at a pose of the paper's rig", ["--pose", "0.6,0,0", "--scenario",
                                                             "hexapod", "--trajectory", "heave"],
     [], ["--pose", "scenario 'hexapod'", "x,y,z,roll,pitch,yaw (m, m, m, rad, rad, rad)"]),
    ("linearize the hexapod out of its stroke", ["--pose", "0,0,1.5,0,0,0", "--scenario",
                                                 "hexapod", "--trajectory", "heave"],
     [], ["pose", "(0.8, 1.3) m"]),
    ("--path-time negative", ["--pose", "0.6,0,0", "--path-time", "-1"], [], ["--path-time"]),
    ("--path-time of a billion seconds", ["--pose", "0.6,0,0", "--path-time", "1e9"], [],
     ["--path-time"]),
    ("linearize --scenario /etc/passwd", ["--pose", "0.6,0,0", "--scenario", "/etc/passwd"],
     [], ["/etc/passwd", "'scenario'"]),
    ("linearize --scenario missing", ["--pose", "0.6,0,0", "--scenario", "{d}/gone.yaml"], [],
     ["gone.yaml", "'scenario'"]),
    ("linearize --out an existing file", ["--pose", "0.6,0,0"], ["out"],
     ["--out", "not a folder"]),
    ("linearize --out where nothing can be written", ["--pose", "0.6,0,0", "--out",
                                                      "/proc/hpm_linear"], [],
     ["/proc/hpm_linear"]),
]


# (case, arguments after `hpm reproduce --jobs 1 --no-animation`, made, needles)
REPRODUCE_ARGUMENTS = [
    ("reproduce the hexapod", ["--scenario", "hexapod"], [],
     ["trajectory '1'", "scenario 'hexapod' has 6"]),
    ("reproduce longer than the paths stay in the workspace", ["--duration", "3600"], [],
     ["trajectory '1'", "cylinder"]),
    ("reproduce --duration below a sample", ["--duration", "0.004"], [], ["duration"]),
    ("reproduce a scenario twice", ["--scenario", "paper", "--scenario", "paper"], [],
     ["'name'", "its own name"]),
    ("reproduce --out an existing file", [], ["out"], ["--out", "not a folder"]),
]


def _drop(name):
    def change(run):
        (run / name).unlink()
    return change


def _write(name, content):
    def change(run):
        path = run / name
        path.unlink()
        if content == "fifo":
            os.mkfifo(path)
        elif isinstance(content, tuple):
            os.symlink(content[1], path)
        else:
            (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return change


def _log(edit):
    def change(run):
        lines = (run / "log.csv").read_text().splitlines()
        (run / "log.csv").write_text("\n".join(edit(lines)) + "\n")
    return change


def _metrics(**changes):
    def change(run):
        metrics = json.loads((run / "metrics.json").read_text())
        for key, value in changes.items():
            if value is None:
                metrics.pop(key)
            else:
                metrics[key] = value
        (run / "metrics.json").write_text(json.dumps(metrics))
    return change


def _cell(row, column, value):
    def edit(lines):
        cells = lines[row].split(",")
        cells[column] = value
        return lines[:row] + [",".join(cells)] + lines[row + 1:]
    return edit


def _not_a_folder(run):
    shutil.rmtree(run)
    run.write_text("a file\n")


# (case, change to the first of two good run folders, needles)
RUN_FOLDERS = [
    ("run folder missing", shutil.rmtree, ["'run folder' = nothing"]),
    ("run folder a file", _not_a_folder, ["'run folder' = a file"]),
    ("run folder empty", lambda run: [p.unlink() for p in run.iterdir()],
     ["metrics.json", "cannot be read"]),
    ("run stopped by a guard", lambda run: [p.unlink() for p in run.iterdir()
                                            if p.name != "log.csv"],
     ["metrics.json", "cannot be read"]),
    ("log.csv missing", _drop("log.csv"), ["log.csv", "cannot be read"]),
    ("log.csv empty", _write("log.csv", ""), ["log.csv", "'header'"]),
    ("log.csv header only", _log(lambda lines: lines[:1]), ["log.csv", "'rows'"]),
    ("log.csv of one row", _log(lambda lines: lines[:2]), ["log.csv", "'rows'"]),
    ("log.csv cut short in a row", _log(lambda lines: lines[:-1] + [lines[-1][:20]]),
     ["log.csv", "'row 51'"]),
    ("log.csv cut short between rows", _log(lambda lines: lines[:30]), ["log.csv", "'t_s'"]),
    ("log.csv a word for a number", _log(_cell(3, 4, "abc")), ["log.csv", "'row 3, z_m'"]),
    ("log.csv with NaN", _log(_cell(3, 10, "nan")), ["log.csv", "'row 3, l1_m'"]),
    ("log.csv with infinity", _log(_cell(5, 16, "inf")), ["log.csv", "'row 5, u1_V'"]),
    ("log.csv columns renamed", _log(lambda lines: [lines[0].replace("l1_m", "l1")]
                                     + lines[1:]), ["log.csv", "'header'"]),
    ("log.csv times not rising", _log(_cell(4, 0, "0.02")), ["log.csv", "'t_s'"]),
    ("log.csv not UTF-8", _write("log.csv", b"t_s\xff\n"), ["log.csv", "not UTF-8"]),
    ("log.csv a FIFO", _write("log.csv", "fifo"), ["log.csv", "not a regular file"]),
    ("log.csv link to a device", _write("log.csv", ("link", "/dev/zero")),
     ["log.csv", "not a regular file"]),
    ("metrics.json missing", _drop("metrics.json"), ["metrics.json", "cannot be read"]),
    ("metrics.json a list", _write("metrics.json", "[1, 2]"), ["metrics.json", "'document'"]),
    ("metrics.json not JSON", _write("metrics.json", "{controller: a"),
     ["metrics.json", "'document'"]),
    ("metrics.json with NaN", _metrics(contour_iae_mm_s=float("nan")),
     ["metrics.json", "'document'"]),
    ("metrics.json not UTF-8", _write("metrics.json", b"{\"a\": \"\xff\"}"),
     ["metrics.json", "not UTF-8"]),
    ("metrics.json of 50 MB", lambda run: os.truncate(run / "metrics.json", BIG),
     ["metrics.json", "larger than"]),
    ("metrics.json without the controller", _metrics(controller=None),
     ["metrics.json", "'controller'"]),
    ("metrics.json without the trajectory", _metrics(trajectory=None),
     ["metrics.json", "'trajectory'"]),
    ("metrics.json controller a number", _metrics(controller=3),
     ["metrics.json", "'controller'"]),
    ("metrics.json scenario with a newline", _metrics(scenario="a\nb"),
     ["metrics.json", "'scenario'"]),
    ("metrics.json duration 0", _metrics(duration_s=0), ["metrics.json", "'duration_s'"]),
    ("metrics.json duration longer than the log", _metrics(duration_s=7.0),
     ["log.csv", "'t_s'"]),
    ("metrics.json format 99", _metrics(format_version=99),
     ["metrics.json", "'format_version'", "run format 99"]),
    ("metrics.json format a string", _metrics(format_version="3"),
     ["metrics.json", "'format_version'"]),
    ("metrics.json format true", _metrics(format_version=True),
     ["metrics.json", "'format_version'"]),
    ("metrics.json without the command limit", _metrics(command_limit_V=None),
     ["metrics.json", "'command_limit_V'"]),
    ("metrics.json end stops reversed", _metrics(stroke_limits_m=[0.9, 0.5]),
     ["metrics.json", "'stroke_limits_m'"]),
    ("metrics.json end stops for two legs", _metrics(stroke_limits_m=[[0.5, 0.5], [0.9, 0.9]]),
     ["metrics.json", "'stroke_limits_m'", "the log's 3"]),
    ("metrics.json end stops of two lengths", _metrics(stroke_limits_m=[[0.5, 0.5, 0.5],
                                                                        [0.9, 0.9]]),
     ["metrics.json", "'stroke_limits_m'"]),
    ("log.csv without its last column",
     _log(lambda lines: [",".join(lines[0].split(",")[:-1])]
          + [",".join(r.split(",")[:-1]) for r in lines[1:]]), ["log.csv", "'header'"]),
]

# (case, arguments after `hpm compare`, made, needles)
COMPARE_ARGUMENTS = [
    ("compare one run", ["{d}/a"], [], ["runs"]),
    ("compare --out an existing file", ["{d}/a", "{d}/b"], ["out"], ["--out", "not a folder"]),
    ("compare --out where nothing can be written", ["{d}/a", "{d}/b", "--out", "/proc/hpm_c"],
     [], ["/proc/hpm_c"]),
]


def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.lstat().st_mode, p.lstat().st_size)
            for p in sorted(folder.rglob("*"))}


def _make(d: Path, name, content=None):
    """``name`` in ``d``: ``name/`` a folder; a function of ``d``; a file
    with ``content``, or these markers: ``dir``, ``fifo``, ``sparse`` (50 MB,
    never written), ``("link", target)``."""
    if callable(name):
        return name(d)
    path = d / name.rstrip("/")
    path.parent.mkdir(parents=True, exist_ok=True)
    if name.endswith("/") or content == "dir":
        path.mkdir()
    elif content == "fifo":
        os.mkfifo(path)
    elif content == "sparse":
        path.touch()
        os.truncate(path, BIG)
    elif isinstance(content, tuple):
        os.symlink(content[1], path)
    elif isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text("someone's file\n" if content is None else content)


def _check_failure(argv, needles, folder, capsys, code=2):
    """``main(argv)`` fails with ``code`` before anything runs, with one
    short line naming each of ``needles``, and ``folder`` (which holds the
    output) is as it was, and so is its parent."""
    before = _tree(folder)
    beside = sorted(p.name for p in folder.parent.iterdir())
    start = time.perf_counter()
    assert main(argv) == code
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err.strip()
    for needle in needles:
        assert needle.replace("{d}", str(folder)) in err, err
    assert len(err.splitlines()) == 1 and len(err) <= 300, err  # one readable line
    assert "Traceback" not in err
    assert "root:" not in err and "Linux version" not in err  # no other file quoted
    assert _tree(folder) == before  # nothing left behind
    assert sorted(p.name for p in folder.parent.iterdir()) == beside  # nor beside
    assert elapsed < 20, f"refused, but after {elapsed:.1f} s"
    return err


def _folder(tmp_path) -> Path:
    d = tmp_path / "case"
    d.mkdir()
    return d


def _file(d: Path, name: str, content) -> None:
    if isinstance(content, dict):
        content = yaml.safe_dump(content)
    if content in ("dir", "fifo", "sparse") or isinstance(content, (tuple, bytes)):
        _make(d, name, content)
    else:
        (d / name).write_text(content)


@pytest.mark.parametrize("case, document, files, needles", SWEEP_FILES,
                         ids=[c[0] for c in SWEEP_FILES])
def test_bad_sweep_file(tmp_path, capsys, case, document, files, needles):
    d = _folder(tmp_path)
    _file(d, "s.yaml", document)
    for name, content in files.items():
        _file(d, name, content)
    _check_failure(["sweep", str(d / "s.yaml"), "--out", str(d / "out")], needles, d, capsys)


@pytest.mark.parametrize("case, argv, made, needles", SWEEP_ARGUMENTS,
                         ids=[c[0] for c in SWEEP_ARGUMENTS])
def test_bad_sweep_argument(tmp_path, capsys, case, argv, made, needles):
    d = _folder(tmp_path)
    _file(d, "s.yaml", SWEEP)
    for name in made:
        _make(d, name)
    argv = [a.replace("{d}", str(d)) for a in argv]
    out = [] if "--out" in argv else ["--out", str(d / "out")]
    _check_failure(["sweep", str(d / "s.yaml"), *argv, *out], needles, d, capsys)


@pytest.mark.parametrize("case, document, files, needles", TARGET_FILES,
                         ids=[c[0] for c in TARGET_FILES])
def test_bad_targets_file(tmp_path, capsys, case, document, files, needles):
    d = _folder(tmp_path)
    _file(d, "t.yaml", document)
    _file(d, "c.yaml", CANDIDATES)
    for name, content in files.items():
        _file(d, name, content)
    _check_failure(["fit", "--targets", str(d / "t.yaml"), "--candidates", str(d / "c.yaml"),
                    "--fit-on", "all", "--out", str(d / "out")], needles, d, capsys)


@pytest.mark.parametrize("case, document, files, needles", CANDIDATE_FILES,
                         ids=[c[0] for c in CANDIDATE_FILES])
def test_bad_candidates_file(tmp_path, capsys, case, document, files, needles):
    d = _folder(tmp_path)
    _file(d, "t.yaml", TARGETS)
    _file(d, "c.yaml", document)
    _check_failure(["fit", "--targets", str(d / "t.yaml"), "--candidates", str(d / "c.yaml"),
                    "--fit-on", "all", "--out", str(d / "out")], needles, d, capsys)


def _with_defaults(argv, defaults):
    """``argv`` with each ``(flag, value)`` of ``defaults`` it does not give."""
    for flag, value in defaults:
        if flag not in argv:
            argv = [*argv, flag, value]
    return argv


@pytest.mark.parametrize("case, argv, made, needles", FIT_ARGUMENTS,
                         ids=[c[0] for c in FIT_ARGUMENTS])
def test_bad_fit_argument(tmp_path, capsys, case, argv, made, needles):
    d = _folder(tmp_path)
    _file(d, "t.yaml", TARGETS)
    _file(d, "c.yaml", CANDIDATES)
    for name in made:
        _make(d, name)
    argv = _with_defaults([a.replace("{d}", str(d)) for a in argv], [
        ("--targets", str(d / "t.yaml")), ("--candidates", str(d / "c.yaml")),
        ("--fit-on", "all"), ("--out", str(d / "out"))])
    _check_failure(["fit", *argv], needles, d, capsys)


@pytest.mark.parametrize("case, argv, made, needles", TUNE_ARGUMENTS + LINEARIZE_ARGUMENTS,
                         ids=[c[0] for c in TUNE_ARGUMENTS + LINEARIZE_ARGUMENTS])
def test_bad_tune_or_linearize_argument(tmp_path, capsys, case, argv, made, needles):
    d = _folder(tmp_path)
    for name in made:
        _make(d, *name) if isinstance(name, tuple) else _make(d, name)
    command = "linearize" if "--pose" in argv else "tune"
    argv = _with_defaults([a.replace("{d}", str(d)) for a in argv], [("--out", str(d / "out"))])
    _check_failure([command, *argv], needles, d, capsys)


@pytest.mark.parametrize("case, argv, made, needles", REPRODUCE_ARGUMENTS,
                         ids=[c[0] for c in REPRODUCE_ARGUMENTS])
def test_bad_reproduce_argument(tmp_path, capsys, case, argv, made, needles):
    d = _folder(tmp_path)
    for name in made:
        _make(d, name)
    argv = _with_defaults([a.replace("{d}", str(d)) for a in argv], [("--out", str(d / "out"))])
    _check_failure(["reproduce", "--jobs", "1", "--no-animation", *argv], needles, d, capsys)


@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("good") / "run"
    assert main(["simulate", "--controller", "a", "--trajectory", "1", "--duration", "0.5",
                 "--out", str(run)]) == 0
    return run


@pytest.mark.parametrize("case, change, needles", RUN_FOLDERS, ids=[c[0] for c in RUN_FOLDERS])
def test_bad_run_folder_to_compare(tmp_path, capsys, good_run, case, change, needles):
    d = _folder(tmp_path)
    for name in ("a", "b"):
        shutil.copytree(good_run, d / name)
    change(d / "a")
    _check_failure(["compare", str(d / "a"), str(d / "b"), "--out", str(d / "out")], needles,
                   d, capsys)


@pytest.mark.parametrize("case, argv, made, needles", COMPARE_ARGUMENTS,
                         ids=[c[0] for c in COMPARE_ARGUMENTS])
def test_bad_compare_argument(tmp_path, capsys, good_run, case, argv, made, needles):
    d = _folder(tmp_path)
    for name in ("a", "b"):
        shutil.copytree(good_run, d / name)
    for name in made:
        _make(d, name)
    argv = _with_defaults([a.replace("{d}", str(d)) for a in argv], [("--out", str(d / "out"))])
    _check_failure(["compare", *argv], needles, d, capsys)


ALL = (SWEEP_FILES + SWEEP_ARGUMENTS + TARGET_FILES + CANDIDATE_FILES + FIT_ARGUMENTS
       + TUNE_ARGUMENTS + LINEARIZE_ARGUMENTS + REPRODUCE_ARGUMENTS + RUN_FOLDERS
       + COMPARE_ARGUMENTS)


def test_at_least_150_distinct_cases():
    cases = [c[0] for c in ALL]
    assert len(cases) >= 150 and len(set(cases)) == len(cases)

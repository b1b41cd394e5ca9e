"""Bad input of every kind, as a careless or hostile user would give it: scenario
files, numbers, names, waypoint files, output paths, signals and a second
writer. Each case exits with its status and one line of at most 300
characters naming the field or path, prints no traceback, and leaves nothing
behind: the test's folder is the same before and after."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.output.files import locked_folder
from hpm.plant.parameters import Scenario
from hpm.plant.ranges import field_range
from hpm.plant.scenario import _ranged_fields, _resolver

from cli_processes import group_alive, start_cli, stop_group, wait_for

# (case, scenario document or None, extra arguments, text the message must name)
SCENARIOS = [
    ("unknown key", "rig:\n  geometry:\n    radius_mm: 400\n", "rig.geometry.radius_mm"),
    ("misspelt section", "simulaton:\n  duration_s: 5\n", "simulaton"),
    ("wrong type", "rig:\n  geometry:\n    radius_m: abc\n", "rig.geometry.radius_m"),
    ("negative mass", "rig:\n  platform:\n    mass_kg: -8.5\n", "rig.platform.mass_kg"),
    ("zero bore", "rig:\n  cylinder:\n    bore_m: 0\n", "rig.cylinder.bore_m"),
    ("negative bulk modulus", "rig:\n  actuator: !CompressibleActuator\n    bulk_modulus_Pa: -1e9\n",
     "rig.actuator.bulk_modulus_Pa"),
    ("zero hose volume", "rig:\n  actuator: !CompressibleActuator\n    hose_volume_m3: 0.0\n",
     "rig.actuator.hose_volume_m3"),
    ("zero sensor period", "rig:\n  sensors:\n    sample_period_s: 0\n", "rig.sensors.sample_period_s"),
    ("negative controller period", "controller:\n  sample_period_s: -0.01\n",
     "controller.sample_period_s"),
    ("stroke limits reversed", "rig:\n  geometry:\n    min_length_m: 0.9\n    max_length_m: 0.5\n",
     "rig.geometry.max_length_m"),
    ("negative Kp", "controller:\n  kp_per_s: -20\n", "controller.kp_per_s"),
    ("negative Kv", "controller:\n  ccpm:\n    kv_per_s: -1\n", "controller.ccpm.kv_per_s"),
    ("negative Kiv", "controller:\n  ccpm:\n    kiv_per_s2: -5\n", "controller.ccpm.kiv_per_s2"),
    ("two k1 values", "rig:\n  valve:\n    k1_V_per_mm_s: [0.02, 0.02]\n", "rig.valve.k1_V_per_mm_s"),
    ("negative controller k2", "controller:\n  k2_V_per_N: [0.047, -0.03, 0.03]\n",
     "controller.k2_V_per_N"),
    ("unknown actuator model", "rig:\n  actuator: !TurboActuator {}\n", "rig.actuator"),
    ("steady field on the compressible model",
     "rig:\n  actuator: !CompressibleActuator\n    implicit_damping_share: 0.5\n",
     "rig.actuator.implicit_damping_share"),
    ("leakage share above 1", "rig:\n  actuator: !CompressibleActuator\n    leakage_share: 1.5\n",
     "rig.actuator.leakage_share"),
    ("dead zone beyond range", "rig:\n  valve:\n    dead_zone_V: 12\n", "rig.valve.dead_zone_V"),
    ("plant step too long", "simulation:\n  time_step_s: 0.02\n", "simulation.time_step_s"),
    ("negative friction", "rig:\n  friction:\n    coulomb_N: -3\n", "rig.friction.coulomb_N"),
    ("negative quantisation", "rig:\n  sensors:\n    quantization_m: -0.001\n",
     "rig.sensors.quantization_m"),
    ("negative seed", "rig:\n  sensors:\n    seed: -1\n", "rig.sensors.seed"),
    ("fractional seed", "rig:\n  sensors:\n    seed: 1.5\n", "rig.sensors.seed"),
    ("payload size of two", "rig:\n  payload:\n    size_m: [0.3, 0.3]\n", "rig.payload.size_m"),
    ("YAML syntax", "rig: [1\n", "document"),
    ("document is a list", "- 1\n- 2\n", "document"),
    ("negative duration", "simulation:\n  duration_s: -10\n", "simulation.duration_s"),
    ("zero guard interval", "simulation:\n  guard_interval_s: 0\n", "simulation.guard_interval_s"),
    ("zero mass estimate", "controller:\n  mass_estimate_factor: 0\n", "controller.mass_estimate_factor"),
    ("section not a mapping", "rig: 5\n", "rig"),
    ("delay below two steps", "controller:\n  computation_delay_s: 0.0005\n",
     "controller.computation_delay_s"),
    ("zero bandwidth", "rig:\n  valve:\n    bandwidth_hz: 0\n", "rig.valve.bandwidth_hz"),
    ("zero integral clamp", "controller:\n  ccpm:\n    integral_limit_m_s: 0\n",
     "controller.ccpm.integral_limit_m_s"),
    ("inertia not physical", "rig:\n  platform:\n    izz_kg_m2: 5.0\n", "rig.platform.izz_kg_m2"),
    ("damping share above one", "rig:\n  actuator: !SteadyActuator\n    implicit_damping_share: 1.5\n",
     "rig.actuator.implicit_damping_share"),
    # 0.0002 s: 50 steps per sample, but k * 0.01 and (50 k) * 0.0002 round
    # apart for 18 % of k, so those samples would fall after their step.
    ("samples off the step grid in floating point",
     "simulation:\n  time_step_s: 0.0002\n", "controller.sample_period_s"),
    ("sensor period not a step multiple", "rig:\n  sensors:\n    sample_period_s: 0.0105\n",
     "rig.sensors.sample_period_s"),
]

ARGUMENTS = [
    ("unknown controller", ["simulate", "--controller", "e", "--trajectory", "1"], "--controller"),
    ("no such trajectory", ["simulate", "--controller", "a", "--trajectory", "3"], "--trajectory"),
    ("no such motion", ["feasibility", "--trajectory", "surge"],
     "--trajectory = 'surge': must be 1, 2, a motion (heave, roll_yaw, sway)"),
    ("negative --duration", ["simulate", "--controller", "a", "--trajectory", "1", "--duration", "-1"],
     "--duration"),
    ("duration not a number", ["simulate", "--controller", "a", "--trajectory", "1",
                               "--duration", "abc"], "--duration"),
    ("missing scenario file", ["simulate", "--controller", "a", "--trajectory", "1",
                               "--scenario", "/nonexistent/rig.yaml"], "scenario"),
    ("diagram format", ["diagram", "--controller", "a"], "--out"),
    ("zero jobs", ["reproduce", "--jobs", "0"], "--jobs"),
    ("animation format", ["animate", "--controller", "a", "--trajectory", "1"], "--out"),
    ("missing waypoint file", ["simulate", "--controller", "a", "--trajectory", "/nonexistent.yaml"],
     "--trajectory"),
]

WAYPOINTS = [
    # YAML 1.1 would read `no` as false, that is 0 rad
    ("waypoint angle written no", "waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
     "  - {t_s: 1, z_m: 0.6, alpha_rad: 0, beta_rad: no}\n", "waypoints[1]"),
    ("waypoint missing a key", "waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
     "  - {t_s: 1, z_m: 0.7, alpha_rad: 0}\n", "waypoints[1]"),
    ("waypoint beyond the stroke", "waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
     "  - {t_s: 2, z_m: 0.95, alpha_rad: 0, beta_rad: 0}\n", "cylinder 1 length"),
    ("waypoint times not increasing", "waypoints:\n  - {t_s: 1, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
     "  - {t_s: 1, z_m: 0.7, alpha_rad: 0, beta_rad: 0}\n", "times must increase"),
]



SIM = ["simulate", "--controller", "a", "--trajectory", "1", "--duration", "0.5"]


def _bomb(levels: int, width: int = 9) -> str:
    """Nested aliases inside one real field: ``width ** levels`` values."""
    lines = ["rig:", "  geometry:", "    joint_angles_rad:",
             "      - &a0 [" + ", ".join(["1.0"] * width) + "]"]
    lines += [f"      - &a{k} [" + ", ".join([f"*a{k - 1}"] * width) + "]"
              for k in range(1, levels)]
    return "\n".join(lines) + "\n"


def _nested_aliases(depth: int) -> str:
    """Two anchors each ``depth`` deep, the second holding the first."""
    return (f"a: &a {'[' * depth}1{']' * depth}\n"
            f"b: {'[' * depth}*a{']' * depth}\n")


# (case, file bytes or a function of the test folder giving the path, text to name)
FILES = [
    ("FIFO", lambda d: (os.mkfifo(d / "fifo.yaml"), d / "fifo.yaml")[1], "not a regular file"),
    ("character device", lambda d: Path("/dev/zero"), "/dev/zero"),
    ("link to a device", lambda d: (os.symlink("/dev/zero", d / "z.yaml"), d / "z.yaml")[1],
     "not a regular file"),
    ("dangling link", lambda d: (os.symlink(d / "gone", d / "l.yaml"), d / "l.yaml")[1],
     "cannot be read"),
    ("folder", lambda d: ((d / "dir.yaml").mkdir(), d / "dir.yaml")[1], "not a regular file"),
    ("larger than the cap", b"# padding\n" * 30000, "larger than"),
    ("UTF-16", "name: utf16\n".encode("utf-16"), "not UTF-8"),
    ("UTF-16 big-endian without BOM", "name: x\n".encode("utf-16-be"), "document"),
    ("Latin-1 byte", b"name: caf\xe9\n", "not UTF-8"),
    ("NUL byte", b"name: a\x00b\n", "'document'"),
    ("control character", b"name: a\x1fb\n", "'document'"),
    ("unclosed bracket", b"rig: [1\n", "'document'"),
    ("unclosed quote", b"name: 'abc\n", "'document'"),
    ("tab indentation", b"rig:\n\tgeometry: {}\n", "'document'"),
    ("two documents", b"name: a\n---\nname: b\n", "'document'"),
    ("duplicate top-level key", b"name: a\nname: b\n", "'name'"),
    ("duplicate nested key", b"rig:\n  valve:\n    bandwidth_hz: 100\n    bandwidth_hz: 1\n",
     "'rig.valve.bandwidth_hz'"),
    ("duplicate section", b"rig: {}\nrig: {}\n", "'rig'"),
    ("nested aliases in one real field", _bomb(6).encode(), "rig.geometry.joint_angles_rad"),
    ("one level more of nested aliases", _bomb(7).encode(), "rig.geometry.joint_angles_rad"),
    ("aliases nesting past the limit", _nested_aliases(20).encode(), "nests deeper"),
    ("alias to itself", b"rig: &r {geometry: *r}\n", "refers to its own node"),
    ("5000-deep flow nesting", ("[" * 5000 + "]" * 5000).encode(), "nests deeper"),
    ("5000-deep flow mappings", ("{a: " * 5000 + "1" + "}" * 5000).encode(), "nests deeper"),
    ("100-deep block nesting", "".join(" " * k + "a:\n" for k in range(100)).encode(),
     "nests deeper"),
    ("a long list", b"rig:\n  geometry:\n    joint_angles_rad:\n" + b"      - 1\n" * 25000,
     "values"),
    ("python object tag", b"name: !!python/object/apply:os.system ['touch pwned']\n",
     "'document'"),
    ("explicit int tag on a time", b"simulation:\n  duration_s: !!int 1:30\n", "'document'"),
    ("binary tag", b"name: !!binary aGVsbG8=\n", "'name'"),
    ("set tag", b"name: !!set {a, b}\n", "'name'"),
    ("merge key", b"base: &b {radius_m: 0.4}\nrig:\n  geometry:\n    <<: *b\n", "'base'"),
    ("unhashable key", b"? [a, b]\n: 1\n", "'document'"),
    ("integer of 5000 digits", b"rig:\n  sensors:\n    seed: " + b"9" * 5000 + b"\n",
     "'document'"),
    ("integer beyond any float", b"rig:\n  platform:\n    mass_kg: " + b"9" * 400 + b"\n",
     "'rig.platform.mass_kg'"),
    ("document is a number", b"42\n", "'document'"),
    ("document is a string", b"just text\n", "'document'"),
]

# (case, YAML text, field the message must name)
NUMBERS = [
    ("sexagesimal time is a string", "simulation:\n  duration_s: 1:30\n", "simulation.duration_s"),
    ("yes is a string", "simulation:\n  duration_s: yes\n", "simulation.duration_s"),
    ("a date is a string", "rig:\n  geometry:\n    radius_m: 2001-01-01\n",
     "rig.geometry.radius_m"),
    ("true is no number", "rig:\n  payload:\n    mass_kg: true\n", "rig.payload.mass_kg"),
    ("null is no number", "rig:\n  payload:\n    mass_kg: ~\n", "rig.payload.mass_kg"),
    ("underscored number is a string", "rig:\n  actuator: !CompressibleActuator\n    bulk_modulus_Pa: 7_0e8\n",
     "rig.actuator.bulk_modulus_Pa"),
    ("NaN mass", "rig:\n  platform:\n    mass_kg: .nan\n", "rig.platform.mass_kg"),
    ("infinite bore", "rig:\n  cylinder:\n    bore_m: .inf\n", "rig.cylinder.bore_m"),
    ("minus infinite height", "rig:\n  payload:\n    com_height_m: -.inf\n",
     "rig.payload.com_height_m"),
    ("1e309 overflows to infinity", "rig:\n  actuator: !CompressibleActuator\n    bulk_modulus_Pa: 1e309\n",
     "rig.actuator.bulk_modulus_Pa"),
    ("1e308 bulk modulus", "rig:\n  actuator: !CompressibleActuator\n    bulk_modulus_Pa: 1.0e308\n",
     "rig.actuator.bulk_modulus_Pa"),
    ("1e308 payload", "rig:\n  payload:\n    mass_kg: 1e308\n", "rig.payload.mass_kg"),
    ("1e308 supply pressure", "rig:\n  cylinder:\n    supply_pressure_Pa: 1e308\n",
     "rig.cylinder.supply_pressure_Pa"),
    ("1e308 gain", "controller:\n  kp_per_s: 1e308\n", "controller.kp_per_s"),
    ("1e-300 stroke", "rig:\n  geometry:\n    min_length_m: 1e-300\n",
     "rig.geometry.min_length_m"),
    ("1e-9 guard interval", "simulation:\n  guard_interval_s: 1e-9\n",
     "simulation.guard_interval_s"),
    ("duration of a billion seconds", "simulation:\n  duration_s: 1e9\n", "simulation.duration_s"),
    ("duration shorter than a sample", "simulation:\n  duration_s: 0.004\n",
     "simulation.duration_s"),
    ("seed written as a float", "rig:\n  sensors:\n    seed: 1e3\n", "rig.sensors.seed"),
    ("NaN in a list", "rig:\n  valve:\n    k1_V_per_mm_s: [0.02, .nan, 0.02]\n",
     "rig.valve.k1_V_per_mm_s"),
    ("strings in a list", "controller:\n  k1_V_per_mm_s: [a, b, c]\n", "controller.k1_V_per_mm_s"),
    ("list of lists", "rig:\n  payload:\n    size_m: [[0.3], [0.3], [0.1]]\n",
     "rig.payload.size_m"),
    ("four angles", "rig:\n  geometry:\n    joint_angles_rad: [0, 1, 2, 3]\n",
     "rig.geometry.joint_angles_rad"),
    ("mapping for a number", "simulation:\n  time_step_s: {value: 0.001}\n",
     "simulation.time_step_s"),
    ("number for a section", "rig:\n  geometry: 5\n", "rig.geometry"),
    ("list for a section", "controller:\n  ccpm: [1, 2]\n", "controller.ccpm"),
    ("number for a string", "name: 1\n", "name"),
    ("tag on a number", "rig:\n  actuator: !SteadyActuator 5\n", "document"),
]

# (case, name as written in YAML)
NAMES = [
    ("parent folder", "../escaped_dir"),
    ("absolute path", "/tmp/hpm_absolute"),
    ("nested path", "a/b"),
    ("hidden", ".hidden"),
    ("leading dash", "-rf"),
    ("two dots", "'..'"),
    ("space", "'my rig'"),
    ("non-ASCII", "naïve"),
    ("too long", "x" * 65),
    ("backslash", "'a\\b'"),
    ("a number", "5"),
    ("a list", "[a, b]"),
]


def _out_of_range():
    """For every field with a declared range: a value just outside each
    finite bound (the bound itself where it is open), as YAML."""
    default = Scenario(name="x")
    resolve = _resolver(default)
    cases = []
    for path, value, f in _ranged_fields(default):
        rng = field_range(f)
        if rng.choices:
            cases.append((f"{path} not a choice", path, "'none of these'"))
            continue
        if rng.pattern is not None:
            continue
        low, high = rng.bounds(resolve)
        bad = []
        if low != float("-inf"):
            bad.append(("below", low if rng.low_open else (low / 2 if low > 0 else
                                                           low - 1 if low == 0 else low * 2)))
        if high != float("inf"):
            bad.append(("above", high if rng.high_open else high * 2))
        if isinstance(value, list) and not value:
            continue  # an empty list (no universal axes given) has no item to push out
        for side, x in bad:
            x = int(x) if isinstance(value, int) else x
            if isinstance(value, list) and isinstance(value[0], list):  # points: the first one
                shown = repr([[x, *value[0][1:]], *value[1:]])
            elif isinstance(value, list):
                shown = repr([x, *value[1:]])
            else:
                shown = repr(x)
            cases.append((f"{path} {side} its range", path, shown))
    return cases


RANGES = _out_of_range()


def _yaml_at(path: str, text: str) -> str:
    *sections, key = path.split(".")
    lines = [f"{'  ' * k}{s}:" for k, s in enumerate(sections)]
    return "\n".join(lines + [f"{'  ' * len(sections)}{key}: {text}"]) + "\n"


# (case, command line with {d} for the test folder, made before, text to name)
OUTPUTS = [
    ("simulate into a file", SIM + ["--out", "{d}/file"], ["file"], "exists and is not a folder"),
    ("simulate below a file", SIM + ["--out", "{d}/file/run"], ["file"], "is not a folder"),
    ("simulate where nothing can be written", SIM + ["--out", "/proc/hpm_run"], [],
     "/proc/hpm_run"),
    ("simulate over a folder of other files", SIM + ["--out", "{d}/mine"], ["mine/notes.txt"],
     "holds files that are not a run's"),
    ("simulate with a duration below a sample", ["simulate", "--controller", "a",
                                                 "--trajectory", "1", "--duration", "0.004",
                                                 "--out", "{d}/run"], [], "duration"),
    ("reproduce into a file", ["reproduce", "--duration", "0.5", "--out", "{d}/file"], ["file"],
     "exists and is not a folder"),
    ("reproduce where nothing can be written", ["reproduce", "--duration", "0.5", "--out",
                                                "/proc/hpm_results"], [], "/proc/hpm_results"),
    ("reproduce with a duration below a sample", ["reproduce", "--duration", "0.004", "--out",
                                                  "{d}/results"], [], "duration"),
    ("reproduce where a scenario's folder is a file", ["reproduce", "--scenario", "paper",
                                                       "--duration", "0.5", "--out",
                                                       "{d}/results"], ["results/paper"],
     "results/paper exists and is not a folder"),
    ("reproduce where the report is a folder", ["reproduce", "--scenario", "paper",
                                                "--duration", "0.5", "--out", "{d}/results"],
     ["results/report.html/"], "report.html is a folder"),
    ("reproduce where the scenario stamp is a FIFO", ["reproduce", "--scenario", "paper",
                                                      "--duration", "0.5", "--out",
                                                      "{d}/results"],
     ["results/paper/scenario.yaml|"], "not a regular file"),
    ("reproduce one scenario twice", ["reproduce", "--scenario", "paper", "--scenario", "paper",
                                      "--duration", "0.5", "--out", "{d}/results"], [], "'name'"),
    ("compare into a file", ["compare", "{d}/a", "{d}/b", "--out", "{d}/file"], ["file"],
     "exists and is not a folder"),
    ("feasibility into a file", ["feasibility", "--trajectory", "1", "--out", "{d}/file"],
     ["file"], "exists and is not a folder"),
    ("feasibility over another folder", ["feasibility", "--trajectory", "1", "--out",
                                         "{d}/results"], ["results/notes.txt"],
     "holds files that are not a run's (notes.txt)"),
    ("diagram onto a folder", ["diagram", "--controller", "a", "--out", "{d}/d.svg"], ["d.svg/"],
     "is a folder"),
    ("diagram where nothing can be written", ["diagram", "--controller", "a", "--out",
                                              "/proc/hpm.svg"], [], "/proc/hpm.svg"),
    ("animation onto a folder", ["animate", "--controller", "a", "--trajectory", "1",
                                 "--duration", "0.5", "--out", "{d}/a.html"], ["a.html/"],
     "is a folder"),
    ("animation below a sample", ["animate", "--controller", "a", "--trajectory", "1",
                                  "--duration", "0.005", "--out", "{d}/a.html"], [], "duration"),
    ("calibration onto a folder", ["calibrate", "--out", "{d}/c.json"], ["c.json/"], "is a folder"),
    ("calibration where nothing can be written", ["calibrate", "--out", "/proc/hpm.json"], [],
     "/proc/hpm.json"),
    ("waypoints from a FIFO", ["simulate", "--controller", "a", "--trajectory", "{d}/t.yaml",
                               "--out", "{d}/run"], ["t.yaml|"], "not a regular file"),
    ("waypoints from a folder", ["simulate", "--controller", "a", "--trajectory", "{d}/t.yaml",
                                 "--out", "{d}/run"], ["t.yaml/"], "not a regular file"),
    ("scenario name that is a path", SIM + ["--scenario", "../paper", "--out", "{d}/run"], [],
     "../paper"),
]

# (case, waypoint file bytes, text to name)
WAYPOINT_FILES = [
    ("waypoints not UTF-8", b"waypoints: [{t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0\xff}]\n",
     "not UTF-8"),
    ("waypoints with a duplicate key", b"waypoints: []\nwaypoints: []\n", "'waypoints'"),
    ("waypoints nested too deep", ("waypoints: " + "[" * 100 + "]" * 100 + "\n").encode(),
     "nests deeper"),
]

def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.lstat().st_mode, p.lstat().st_size)
            for p in sorted(folder.rglob("*"))}


def _check_failure(argv, needle, folder, capsys, code=2):
    """``main(argv)`` fails with ``code`` and one short line naming ``needle``,
    and ``folder`` (which holds the output) is as it was."""
    before = _tree(folder)
    escaped = sorted(p.name for p in folder.parent.iterdir())
    assert main(argv) == code
    err = capsys.readouterr().err.strip()
    assert needle in err, err
    assert len(err.splitlines()) == 1 and len(err) <= 300, err  # one readable line
    assert "Traceback" not in err
    assert _tree(folder) == before  # nothing left behind
    assert sorted(p.name for p in folder.parent.iterdir()) == escaped  # nor beside
    return err


def _scenario_failure(tmp_path, capsys, text, needle, code=2):
    d = tmp_path / "case"
    d.mkdir()
    path = d / "rig.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    err = _check_failure(SIM + ["--scenario", str(path), "--out", str(d / "out")], needle, d,
                         capsys, code)
    return err, path





def test_at_least_120_distinct_cases():
    cases = [c[0] for c in (SCENARIOS + ARGUMENTS + WAYPOINTS + FILES + NUMBERS + NAMES + RANGES
                            + OUTPUTS + WAYPOINT_FILES + SIGNALS)]
    assert len(cases) >= 120 and len(set(cases)) == len(cases)


@pytest.mark.parametrize("case, document, field", SCENARIOS, ids=[c[0] for c in SCENARIOS])
def test_bad_scenario(tmp_path, capsys, case, document, field):
    err, path = _scenario_failure(tmp_path, capsys, document, f"'{field}'")
    assert str(path) in err  # names the file


@pytest.mark.parametrize("case, argv, field", ARGUMENTS, ids=[c[0] for c in ARGUMENTS])
def test_bad_argument(tmp_path, capsys, case, argv, field):
    out = tmp_path / "out"
    extra = ["--out", str(out / ("d.gif" if argv[0] == "diagram" else
                                 "a.png" if argv[0] == "animate" else ""))]
    _check_failure(argv + extra, field, tmp_path, capsys)


@pytest.mark.parametrize("case, document, needle", WAYPOINTS, ids=[c[0] for c in WAYPOINTS])
def test_bad_waypoints(tmp_path, capsys, case, document, needle):
    path = tmp_path / "path.yaml"
    path.write_text(document)
    _check_failure(["simulate", "--controller", "a", "--trajectory", str(path), "--out",
                    str(tmp_path / "out")], needle, tmp_path, capsys)


@pytest.mark.parametrize("case, content, needle", FILES, ids=[c[0] for c in FILES])
def test_bad_scenario_file(tmp_path, capsys, case, content, needle):
    d = tmp_path / "case"
    d.mkdir()
    if callable(content):
        path = content(d)
    else:
        path = d / "rig.yaml"
        path.write_bytes(content)
    start = time.perf_counter()
    err = _check_failure(SIM + ["--scenario", str(path), "--out", str(d / "out")], needle, d,
                         capsys)
    assert time.perf_counter() - start < 10, "refused, but slowly"
    assert str(path) in err
    assert not (d / "pwned").exists() and not Path("pwned").exists()


@pytest.mark.parametrize("case, text, field", NUMBERS, ids=[c[0] for c in NUMBERS])
def test_bad_number(tmp_path, capsys, case, text, field):
    _scenario_failure(tmp_path, capsys, text, f"'{field}'")


@pytest.mark.parametrize("case, name", NAMES, ids=[c[0] for c in NAMES])
def test_bad_name(tmp_path, capsys, case, name):
    _scenario_failure(tmp_path, capsys, f"name: {name}\n", "'name'")
    assert not Path("/tmp/hpm_absolute").exists()


@pytest.mark.parametrize("case, field, value", RANGES, ids=[c[0] for c in RANGES])
def test_value_outside_declared_range(tmp_path, capsys, case, field, value):
    err, _ = _scenario_failure(tmp_path, capsys, _yaml_at(field, value), f"'{field}'")
    assert "must be" in err


@pytest.mark.parametrize("case, argv, made, needle", OUTPUTS, ids=[c[0] for c in OUTPUTS])
def test_bad_output(tmp_path, capsys, case, argv, made, needle):
    d = tmp_path / "case"
    d.mkdir()
    for name in made:
        path = d / name.rstrip("/|")
        path.parent.mkdir(parents=True, exist_ok=True)
        if name.endswith("/"):
            path.mkdir()
        elif name.endswith("|"):
            os.mkfifo(path)
        else:
            path.write_text("someone's file\n")
    _check_failure([a.replace("{d}", str(d)) for a in argv], needle.replace("{d}", str(d)), d,
                   capsys)


@pytest.mark.parametrize("case, content, needle", WAYPOINT_FILES,
                         ids=[c[0] for c in WAYPOINT_FILES])
def test_bad_waypoint_file(tmp_path, capsys, case, content, needle):
    path = tmp_path / "path.yaml"
    path.write_bytes(content)
    _check_failure(["simulate", "--controller", "a", "--trajectory", str(path), "--out",
                    str(tmp_path / "out")], needle, tmp_path, capsys)


def test_second_writer_is_refused_at_once(tmp_path, capsys):
    out = tmp_path / "results"
    with locked_folder(out):  # as a running reproduction holds it
        start = time.perf_counter()
        err = _check_failure(["reproduce", "--duration", "0.5", "--out", str(out)],
                             "another hpm command is writing", tmp_path, capsys)
        assert time.perf_counter() - start < 5
    assert str(out) in err


def test_real_exit_status_and_no_traceback(tmp_path):
    path = tmp_path / "rig.yaml"
    path.write_text("rig:\n  cylinder:\n    bore_m: -0.02\n")
    done = subprocess.run([sys.executable, "-m", "hpm.analysis.cli.main", "simulate", "--controller", "a",
                           "--trajectory", "1", "--scenario", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert (f"{path}: field 'rig.cylinder.bore_m' = -0.02: must be a finite number in "
            "[0.001, 1] m") in done.stderr
    assert not (tmp_path / "out").exists()


# (case, command, signal, exit status, message)
SIGNALS = [
    ("SIGTERM to a simulation", ["simulate", "--controller", "d", "--trajectory", "1",
                                 "--duration", "20"], signal.SIGTERM, 143, "terminated"),
    ("SIGINT to a simulation", ["simulate", "--controller", "d", "--trajectory", "1",
                                "--duration", "20"], signal.SIGINT, 130, "interrupted"),
    ("Ctrl-C to a two-worker reproduction", ["reproduce", "--scenario", "paper", "--jobs", "2",
                                             "--duration", "20", "--no-animation"],
     signal.SIGINT, 130, "interrupted"),
    ("SIGTERM to a two-worker reproduction's group", ["reproduce", "--scenario", "paper",
                                                      "--jobs", "2", "--duration", "20",
                                                      "--no-animation"],
     signal.SIGTERM, 143, "terminated"),
]
# The two-worker cases never beside another test that starts workers.
SIGNAL_CASES = [pytest.param(*c, id=c[0], marks=[pytest.mark.xdist_group(name="both_cores")]
                             if "--jobs" in c[1] else []) for c in SIGNALS]


@pytest.mark.parametrize("case, argv, signum, code, message", SIGNAL_CASES)
def test_signal(tmp_path, case, argv, signum, code, message):
    out = tmp_path / "out"
    proc = start_cli([*argv, "--out", str(out)])
    try:
        workers = 2 if "--jobs" in argv else 0
        assert wait_for(lambda: len(group_alive(proc.pid)) > workers, 60)
        time.sleep(1.0)  # into the simulation
        os.killpg(proc.pid, signum)  # as a terminal's Ctrl-C or a supervisor's stop
        _, err = proc.communicate(timeout=30)
    finally:
        stop_group(proc)
    assert proc.returncode == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and len(lines[0]) <= 300, err
    assert wait_for(lambda: not group_alive(proc.pid), 5), "workers left behind"
    assert not out.exists() or not (out / "tables.json").exists()
    assert not out.exists() or not list(out.rglob(".*.partial"))
    if workers == 0:
        assert not out.exists()


def test_a_scenario_made_in_code_cannot_name_a_path(tmp_path):
    from hpm.analysis.paper.reproduction import reproduce
    from hpm.plant.errors import ScenarioError

    with pytest.raises(ScenarioError, match="field 'name' = '../escaped_dir'"):
        reproduce([Scenario(name="../escaped_dir")], tmp_path / "out", duration=0.5)
    assert list(tmp_path.iterdir()) == []

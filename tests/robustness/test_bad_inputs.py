"""Bad scenario files and command-line arguments: each names its field, exits
non-zero with one line and leaves nothing behind."""

import subprocess
import sys

import pytest

from hpm.analysis.cli import main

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
    ("waypoint missing a key", "waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
     "  - {t_s: 1, z_m: 0.7, alpha_rad: 0}\n", "waypoints[1]"),
    ("waypoint beyond the stroke", "waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
     "  - {t_s: 2, z_m: 0.95, alpha_rad: 0, beta_rad: 0}\n", "cylinder 1 length"),
    ("waypoint times not increasing", "waypoints:\n  - {t_s: 1, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
     "  - {t_s: 1, z_m: 0.7, alpha_rad: 0, beta_rad: 0}\n", "times must increase"),
]


def _check_failure(argv, needle, out, capsys):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code != 0
    assert needle in err, err
    assert len(err.splitlines()) == 1, err  # one readable line, no traceback
    assert not out.exists() or not any(out.rglob("*")), list(out.rglob("*"))
    return err


def test_at_least_thirty_distinct_cases():
    cases = [c[0] for c in SCENARIOS + ARGUMENTS + WAYPOINTS]
    assert len(cases) >= 30 and len(set(cases)) == len(cases)


@pytest.mark.parametrize("case, document, field", SCENARIOS, ids=[c[0] for c in SCENARIOS])
def test_bad_scenario(tmp_path, capsys, case, document, field):
    path = tmp_path / "rig.yaml"
    path.write_text(document)
    out = tmp_path / "out"
    err = _check_failure(["simulate", "--controller", "a", "--trajectory", "1", "--scenario",
                          str(path), "--out", str(out)], f"'{field}'", out, capsys)
    assert str(path) in err  # names the file


@pytest.mark.parametrize("case, argv, field", ARGUMENTS, ids=[c[0] for c in ARGUMENTS])
def test_bad_argument(tmp_path, capsys, case, argv, field):
    out = tmp_path / "out"
    extra = ["--out", str(out / ("d.gif" if argv[0] == "diagram" else
                                 "a.png" if argv[0] == "animate" else ""))]
    _check_failure(argv + extra, field, out, capsys)


@pytest.mark.parametrize("case, document, needle", WAYPOINTS, ids=[c[0] for c in WAYPOINTS])
def test_bad_waypoints(tmp_path, capsys, case, document, needle):
    path = tmp_path / "path.yaml"
    path.write_text(document)
    out = tmp_path / "out"
    _check_failure(["simulate", "--controller", "a", "--trajectory", str(path), "--out", str(out)],
                   needle, out, capsys)


def test_real_exit_status_and_no_traceback(tmp_path):
    path = tmp_path / "rig.yaml"
    path.write_text("rig:\n  cylinder:\n    bore_m: -0.02\n")
    done = subprocess.run([sys.executable, "-m", "hpm.analysis.cli", "simulate", "--controller", "a",
                           "--trajectory", "1", "--scenario", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert f"{path}: field 'rig.cylinder.bore_m' = -0.02: must be a finite number > 0" in done.stderr
    assert not (tmp_path / "out").exists()

"""hpm compare: runs overlaid and their metrics tabulated, older run folders read."""

import csv
import json

import numpy as np
import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.run.folder import FORMAT_VERSION, read_run


# The module's tests share two runs: one worker makes them once.
pytestmark = pytest.mark.xdist_group(name="compare_runs")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for controller in ("a", "b"):
        assert main(["simulate", "--controller", controller, "--trajectory", "2",
                     "--duration", "0.5", "--out", str(root / controller)]) == 0
    return root


def test_compare_two_runs_writes_a_figure_and_their_metrics(runs, tmp_path):
    assert main(["compare", str(runs / "a"), str(runs / "b"), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    assert [r["controller"] for r in rows] == ["velocity", "velocity_force"]
    for row, name in zip(rows, ("a", "b")):
        stored = json.loads((runs / name / "metrics.json").read_text())
        assert stored["format_version"] == FORMAT_VERSION
        # Recomputed from log.csv (10 significant digits) against the run's own metrics.
        np.testing.assert_allclose([float(row[f"iae_{i}_mm_s"]) for i in (1, 2, 3)],
                                   stored["iae_mm_s"], rtol=1e-6)
    assert float(rows[1]["iae_1_mm_s"]) < float(rows[0]["iae_1_mm_s"])  # computed force helps
    assert "| run |" in (tmp_path / "compare.md").read_text()


def test_an_older_run_folder_is_read_and_a_newer_one_refused(runs, tmp_path, capsys):
    # Format 1: no format_version, no u_cmd columns.
    old = tmp_path / "old"
    old.mkdir()
    metrics = json.loads((runs / "a" / "metrics.json").read_text())
    del metrics["format_version"]
    (old / "metrics.json").write_text(json.dumps(metrics))
    lines = (runs / "a" / "log.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if "_cmd_" not in name]
    (old / "log.csv").write_text("\n".join(",".join(line.split(",")[i] for i in keep)
                                           for line in lines) + "\n")
    log = read_run(old)
    assert np.all(np.isnan(log.column("u1_cmd_V")))
    np.testing.assert_array_equal(log.column("l1_m"), read_run(runs / "a").column("l1_m"))
    assert main(["compare", str(old), str(runs / "b"), "--out", str(tmp_path / "c")]) == 0

    newer = tmp_path / "newer"
    newer.mkdir()
    (newer / "metrics.json").write_text(json.dumps({**metrics, "format_version": 99}))
    (newer / "log.csv").write_text((runs / "a" / "log.csv").read_text())
    assert main(["compare", str(newer), str(runs / "b"), "--out", str(tmp_path / "d")]) == 2
    message = capsys.readouterr().err.strip().splitlines()
    assert len(message) == 1 and "run format 99" in message[0] and str(newer) in message[0]
    assert main(["compare", str(runs / "a"), "--out", str(tmp_path / "e")]) == 2


def test_compare_judges_each_run_against_its_own_rigs_limits(tmp_path):
    """A rig with a 5 V valve and a 0.55-0.85 m stroke: its folder records
    those limits and compare counts the clipped commands and the end-stop
    contact against them, not against the paper rig's 10 V and 0.5-0.9 m."""
    narrow = ["--set", "rig.valve.command_limit_V=5", "--set", "rig.geometry.min_length_m=0.55",
              "--set", "rig.geometry.max_length_m=0.85"]
    for controller in ("a", "b"):
        assert main(["simulate", "--controller", controller, "--trajectory", "2", "--duration",
                     "1", "--out", str(tmp_path / controller), *narrow]) == 0
    stored = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert stored["command_limit_V"] == 5.0 and stored["stroke_limits_m"] == [0.55, 0.85]
    # One folder's stroke limits moved so that its lowest length touches the lower stop.
    lengths = np.loadtxt(tmp_path / "b" / "log.csv", delimiter=",", skiprows=1)[:, 10:13]
    moved = json.loads((tmp_path / "b" / "metrics.json").read_text())
    moved["stroke_limits_m"] = [float(lengths.min()) - 5e-5, 0.85]
    (tmp_path / "b" / "metrics.json").write_text(json.dumps(moved))
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b"), "--out",
                 str(tmp_path / "c")]) == 0
    rows = list(csv.DictReader((tmp_path / "c" / "metrics.csv").open()))
    for row, name in zip(rows, ("a", "b")):
        commands = np.loadtxt(tmp_path / name / "log.csv", delimiter=",", skiprows=1)[:, 19:22]
        at_5 = np.max(np.mean(np.abs(commands) > 5.0, axis=0))
        assert float(row["saturated_share_max"]) == pytest.approx(at_5, abs=1e-12)
        assert at_5 > np.max(np.mean(np.abs(commands) > 10.0, axis=0))
    assert [r["end_stop_contact"] for r in rows] == ["False", "True"]
    assert read_run(tmp_path / "b").stroke_limits_m == tuple(moved["stroke_limits_m"])


@pytest.fixture(scope="module")
def hexapod_runs(tmp_path_factory):
    """Two 1 s heave runs of the hexapod, by controllers a and b."""
    root = tmp_path_factory.mktemp("hexapod")
    for controller in ("a", "b"):
        assert main(["simulate", "--controller", controller, "--trajectory", "heave",
                     "--scenario", "hexapod", "--duration", "1",
                     "--out", str(root / controller)]) == 0
    return root


def _png_size(path) -> tuple[int, int]:
    """(width, height) in pixels, from the PNG's header chunk."""
    header = path.read_bytes()[16:24]
    return int.from_bytes(header[:4], "big"), int.from_bytes(header[4:], "big")


def test_hexapod_runs_compared_leg_by_leg_against_their_metrics(hexapod_runs, tmp_path):
    """Six legs: the overlay has a row of axes per leg and the table a column
    per leg, each number that of the run's own metrics.json (written from
    the run's full-precision log; the table is recomputed from log.csv, 10
    significant digits)."""
    assert main(["compare", str(hexapod_runs / "a"), str(hexapod_runs / "b"), "--out",
                 str(tmp_path)]) == 0
    # figsize (15, 2.5 + 2 per leg) inches at 100 dpi
    assert _png_size(tmp_path / "compare.png") == (1500, 1450)
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    assert [r["controller"] for r in rows] == ["velocity", "velocity_force"]
    assert [r["trajectory"] for r in rows] == ["heave", "heave"]
    assert [c for c in rows[0] if c.startswith("iae_")] == [
        f"iae_{i}_mm_s" for i in range(1, 7)]
    for row, name in zip(rows, ("a", "b")):
        stored = json.loads((hexapod_runs / name / "metrics.json").read_text())
        assert len(stored["iae_mm_s"]) == 6
        np.testing.assert_allclose([float(row[f"iae_{i}_mm_s"]) for i in range(1, 7)],
                                   stored["iae_mm_s"], rtol=1e-6)
        assert float(row["contour_iae_mm_s"]) == pytest.approx(stored["contour_iae_mm_s"],
                                                               rel=1e-6)
        # lengths near 1.1 m to 10 digits: each of l_ref, l within 0.5e-9 m
        assert float(row["max_abs_error_mm"]) == pytest.approx(max(stored["max_abs_error_mm"]),
                                                               rel=0, abs=1e-6)
        assert float(row["saturated_share_max"]) == max(stored["saturated_share"])
        assert row["end_stop_contact"] == str(any(stored["end_stop_contact"]))
    # the computed force helps on every leg
    assert all(float(rows[1][f"iae_{i}_mm_s"]) < float(rows[0][f"iae_{i}_mm_s"])
               for i in range(1, 7))


def test_hexapod_runs_are_read_back_checked_and_compared(hexapod_runs, tmp_path, capsys):
    """Six legs on a free platform: the folder's log has the rig's
    coordinates and legs, and a folder whose limits do not fit its log is
    refused."""
    import shutil

    log = read_run(hexapod_runs / "a")
    assert log.legs == 6 and log.pose_columns[:3] == ("x_m", "y_m", "z_m")
    # end stops of three legs against a log of six: refused naming the file
    changed = tmp_path / "b"
    shutil.copytree(hexapod_runs / "b", changed)
    metrics = json.loads((changed / "metrics.json").read_text())
    metrics["stroke_limits_m"] = [[0.8] * 3, [1.3] * 3]
    (changed / "metrics.json").write_text(json.dumps(metrics))
    capsys.readouterr()
    assert main(["compare", str(hexapod_runs / "a"), str(changed), "--out",
                 str(tmp_path / "d")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "metrics.json" in line and "'stroke_limits_m'" in line and "the log's 6" in line


def test_compare_overlays_a_run_on_either_plant(runs, tmp_path):
    """The same run on the reduced plant: its metrics.json names the plant
    model, read back with its log; compare tabulates both, their IAE within
    1e-3 of each other."""
    reduced = tmp_path / "a_reduced"
    assert main(["simulate", "--controller", "a", "--trajectory", "2", "--duration", "0.5",
                 "--set", "simulation.plant=!ReducedPlant", "--out", str(reduced)]) == 0
    assert json.loads((reduced / "metrics.json").read_text())["plant_model"] == "ReducedPlant"
    assert json.loads((runs / "a" / "metrics.json").read_text())["plant_model"] == \
        "MultibodyPlant"
    assert read_run(reduced).plant == "ReducedPlant"
    out = tmp_path / "compared"
    assert main(["compare", str(runs / "a"), str(reduced), "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [r["plant_model"] for r in rows] == ["MultibodyPlant", "ReducedPlant"]
    iae = np.array([[float(r[f"iae_{i}_mm_s"]) for i in (1, 2, 3)] for r in rows])
    np.testing.assert_allclose(iae[1], iae[0], rtol=1e-3)

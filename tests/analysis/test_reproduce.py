"""The reproduction on a short duration: tables, verdicts, report, animation."""

import json

import numpy as np
import pytest

from browser import browser
from hpm.analysis.cli.main import main
from hpm.diagrams.variants import CONTROLLERS

# Starts worker processes on both cores: never beside another test that does.
pytestmark = pytest.mark.xdist_group(name="both_cores")

DURATION = "1.5"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert main(["reproduce", "--out", str(out), "--duration", DURATION, "--jobs", "2"]) == 0
    return out


def _metrics(results, scenario, controller, trajectory):
    return json.loads((results / scenario / f"{controller}_{trajectory}" / "metrics.json").read_text())


def test_all_outputs_present(results):
    for name in ("tables.json", "report.md", "report.html", "animation.html"):
        assert (results / name).stat().st_size > 1000, name
    assert len(list((results / "figures").glob("*.png"))) == 3 * 2 * 4
    assert sorted(p.stem for p in (results / "diagrams").glob("*.svg")) == sorted(CONTROLLERS)
    assert not list(results.rglob("*.partial")) and not list(results.rglob("*.tmp*"))


def test_tables_match_each_runs_metrics(results):
    tables = json.loads((results / "tables.json").read_text())
    assert set(tables["iae_mm_s"]) == {"paper", "fitted", "realistic"}
    for scenario, by_traj in tables["iae_mm_s"].items():
        assert tables["duration_s"][scenario] == float(DURATION)
        for trajectory, by_controller in by_traj.items():
            assert set(by_controller) == set(CONTROLLERS)
            for controller, iae in by_controller.items():
                m = _metrics(results, scenario, controller, trajectory)
                assert iae == m["iae_mm_s"]
                assert m["duration_s"] == float(DURATION)


def test_every_verdict_follows_from_the_numbers(results):
    tables = json.loads((results / "tables.json").read_text())
    for scenario, claims in tables["verdicts"].items():
        def total(traj, controller):
            return sum(_metrics(results, scenario, controller, traj)["iae_mm_s"])

        i = all(total("2", c) > total("1", c) for c in CONTROLLERS)
        assert claims["i"]["verdict"] == ("holds" if i else "fails")
        red = {t: 1 - total(t, "velocity_force") / total(t, "velocity") for t in ("1", "2")}
        ii = red["1"] > 0 and red["2"] > 0 and red["2"] > red["1"]
        assert claims["ii"]["verdict"] == ("holds" if ii else "fails")
        ratios = np.array([[_metrics(results, scenario, "ccpm_force", t)["iae_mm_s"][k]
                            / _metrics(results, scenario, "ccpm", t)["iae_mm_s"][k]
                            for k in range(3)] for t in ("1", "2")])
        iii = bool(np.any(ratios < 1) and np.any(ratios > 1))
        assert claims["iii"]["verdict"] == ("holds" if iii else "fails")
        report = (results / "report.md").read_text()
        for key, claim in claims.items():
            assert f"**({key}) {claim['claim']}** — **{claim['verdict']}**" in report


def test_table4_relations_follow_from_the_numbers(results):
    """Each relation's ratio, from the runs' own metrics by hand."""
    tables = json.loads((results / "tables.json").read_text())
    expected = {  # name: (numerator (controller, trajectory, cylinders), denominator)
        "t1_cylinder_1_improves_markedly": (("ccpm_force", "1", [0]), ("ccpm", "1", [0])),
        "t1_cylinder_2_worse": (("ccpm_force", "1", [1]), ("ccpm", "1", [1])),
        "t1_cylinder_3_worse_186": (("ccpm_force", "1", [2]), ("ccpm", "1", [2])),
        "t2_mild_improvement": (("ccpm_force", "2", [0, 1, 2]), ("ccpm", "2", [0, 1, 2])),
    }
    holds = {"t1_cylinder_1_improves_markedly": lambda r: r < 0.8,
             "t1_cylinder_2_worse": lambda r: r > 1.0,
             "t1_cylinder_3_worse_186": lambda r: abs(r / 1.86 - 1) <= 0.1,
             "t2_mild_improvement": lambda r: 0.7 < r < 1.0}
    for scenario, checks in tables["relations"].items():
        assert [c["name"] for c in checks] == list(expected)
        for check in checks:
            sums = [sum(_metrics(results, scenario, c, t)["iae_mm_s"][k] for k in cyl)
                    for c, t, cyl in expected[check["name"]]]
            assert check["ratio"] == pytest.approx(sums[0] / sums[1], rel=1e-12)
            assert check["holds"] == holds[check["name"]](sums[0] / sums[1])


def _pixels(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), dtype=float)


def test_report_renders_in_abrowser(results, tmp_path):
    dom = browser(results / "report.html", tmp_path, dump_dom=True)
    assert dom.count("<table") == 12  # Tables 3, 4, contour IAE and relations per scenario
    assert "41.1" in dom and "162.9" in dom  # the paper's Table 3 beside ours
    assert dom.count('src="data:image/png;base64,') == 24
    assert dom.count("<svg") >= 4
    shot = tmp_path / "report.png"
    browser(results / "report.html", tmp_path, screenshot=shot, size="1200,2400")
    image = _pixels(shot)
    assert image.shape[0] == 2400 and image.std() > 10  # text, tables and plots drawn


def test_animation_canvas_is_not_blank(results, tmp_path):
    shot = tmp_path / "animation.png"
    browser(results / "animation.html", tmp_path, screenshot=shot, size="1000,700")
    image = _pixels(shot)
    centre = image[250:550, 300:700]
    # The rig drawn in the middle of the WebGL canvas: many distinct colours there.
    assert centre.std() > 15
    assert len(np.unique(centre.reshape(-1, 3).round(-1), axis=0)) > 50

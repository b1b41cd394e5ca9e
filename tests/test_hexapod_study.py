"""docs/hexapod.md says what its study's runs gave: the page is the study's
JSON rendered, a run of it re-simulates to its stored numbers, and each
Monte Carlo row of the page is the sweep's own table summarised again."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "docs" / "hexapod" / "study.json"


def _study_module():
    spec = importlib.util.spec_from_file_location("hexapod_study", ROOT / "docs" / "hexapod_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def study():
    return json.loads(STUDY.read_text())


def test_the_page_is_its_study_rendered(study):
    page = (ROOT / "docs" / "hexapod.md").read_text()
    assert page == _study_module().render(study)
    for figure in ("iae_per_leg.png", "monte_carlo.png"):
        assert (STUDY.parent / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_controller_motion_and_payload_was_run(study):
    m = _study_module()
    expected = {f"{load}/{motion}/{c}" for load in ("nominal", "heavy")
                for motion in m.MOTIONS for c in m.CONTROLLERS}
    expected |= {f"heavy_light_model/{motion}/{c}" for motion in m.MOTIONS
                 for c in m.FORCE_CONTROLLERS}
    assert set(study["runs"]) == expected
    assert study["monte_carlo"]["failed"] == 0
    assert study["monte_carlo"]["runs"] == study["monte_carlo"]["samples"] * 12


@pytest.mark.parametrize("key", ["nominal/sway/velocity_force", "heavy/heave/velocity"])
def test_a_run_of_the_study_re_simulates(study, key):
    """The stored per-leg IAE and task-space errors are what the run gives
    now, within 1e-9 relative (the same code, the same machine arithmetic)."""
    from hpm.analysis.run.metrics import iae_mm_s
    from hpm.analysis.run.simulation import simulate
    from hpm.systems.motions import resolve_path

    m = _study_module()
    load, motion, controller = key.split("/")
    scenario = m._scenarios()[load]
    log = simulate(controller, resolve_path(motion, scenario), scenario, m.DURATION_S)
    stored = study["runs"][key]
    np.testing.assert_allclose(iae_mm_s(log), stored["iae_mm_s"], rtol=1e-9)
    errors = m._task_errors(log)
    for name, value in stored["task_errors"].items():
        for what in ("max", "max_after_1s", "integral"):
            np.testing.assert_allclose(errors[name][what], value[what], rtol=1e-9, atol=1e-12)
    # eq. 31's sum on the platform's height by hand: rows after t = 0 at the
    # controller's 10 ms
    from hpm.analysis.run.metrics import pose_iae

    by_hand = np.abs(log.column("z_ref_m") - log.column("z_m"))[1:].sum() * 0.01
    np.testing.assert_allclose(pose_iae(log)[2], by_hand, rtol=1e-12)
    # The task-space error is the legs' error seen through the Jacobian: on a
    # heave the platform's z error is the legs' common error over the
    # leg's vertical share (an independent check of the coordinate labels).
    if motion == "heave":
        lengths = log.per_leg("l{i}_m")
        desired = log.per_leg("l{i}_ref_m")
        z = log.column("z_m")
        z_ref = log.column("z_ref_m")
        leg_error = np.abs(lengths - desired).mean(axis=1)
        share = np.median(np.abs(z - z_ref)[100:] / leg_error[100:])
        assert 1.0 < share < 1.5  # legs lean: a leg's length changes less than the height


def test_the_monte_carlo_rows_summarise_the_sweep(study):
    """The page's percentiles recomputed from the sweep's own results.parquet."""
    from hpm.analysis.sweep.results import read_results

    sweep = STUDY.parent / "sweep"
    if not (sweep / "results.parquet").exists():
        pytest.skip("the sweep's table is not shipped")
    frame = read_results(sweep)
    frame = frame[frame["status"] == "ok"]
    iae = sum(frame[f"iae_mm_s_{i}"] for i in range(1, 7))
    for key, entry in study["monte_carlo"]["by_run"].items():
        motion, controller = key.split("/")
        values = iae[(frame["trajectory"] == motion) & (frame["controller"] == controller)]
        assert len(values) == entry["n"]
        np.testing.assert_allclose(np.percentile(values, [5, 50, 95]),
                                   [entry["p05"], entry["median"], entry["p95"]], rtol=1e-12)

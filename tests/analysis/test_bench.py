"""The benchmark script runs end to end and writes what the README reports."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench  # noqa: E402


@pytest.mark.xdist_group(name="both_cores")  # its eight runs on two workers
def test_benchmark_writes_its_figures(tmp_path):
    out = tmp_path / "results.json"
    assert bench.main(["--duration", "0.3", "--repeats", "1", "--out", str(out)]) == 0
    results = json.loads(out.read_text())
    assert set(results["variants"]) == {f"{c}/{t}" for c in
                                        ("velocity", "velocity_force", "ccpm", "ccpm_force")
                                        for t in (1, 2)}
    for key, v in results["variants"].items():
        # Each ratio is the run over the floor timed just before it, on its trajectory.
        for floor in ("rest", "drifting", "moving"):
            np.testing.assert_allclose(v[f"ratio_to_{floor}_each"],
                                       np.divide(v["advance_each_s"], v["floor_each_s"][floor]),
                                       rtol=1e-12)
            assert v[f"ratio_to_{floor}"] == np.median(v[f"ratio_to_{floor}_each"])
        assert v["advance_s"] == min(v["advance_each_s"])
        assert min(v["floor_each_s"]["moving"]) >= results["moving_plant_s"][key.split("/")[1]]
        assert min(v["floor_each_s"]["rest"]) >= results["bare_plant_s"]
        for floor in ("rest", "drifting", "moving"):  # best over best of as many runs
            assert v[f"ratio_of_best_to_{floor}"] == v["advance_s"] / min(v["floor_each_s"][floor])
    # Under the same constant forces plus the damping force of a steady rise
    # the drifting floor rises by about its share of the stroke above the start
    # (0.3 s: the speed is reached within a few tenths of a second).
    start, end = np.array(results["drifting_start_lengths_m"]), np.array(
        results["drifting_end_lengths_m"])
    assert np.all(end > start + 0.5 * 0.3 * (0.9 - start.max())) and np.all(end < 0.9)
    # Open loop on the exact computed forces the moving floors stay on their paths.
    # (0.3 s: trajectory 1 within 0.01 mm, trajectory 2 within 0.2 mm.)
    assert max(results["moving_plant_final_error_m"].values()) < 1e-3
    assert results["eight_runs_wall_s"] > 0 and results["peak_memory_MiB"] > 0
    for v in results["step_convergence"].values():
        assert len(v["iae_mm_s"]) == 3 and v["max_relative_change"] >= 0
    # The target verdicts follow from the figures beside them.
    targets = results["targets"]
    for name, floor in (("within 1.3x the plant at rest", "rest"),
                        ("within 1.3x the plant drifting", "drifting"),
                        ("within 1.3x the plant moving", "moving")):
        worst = max(v[f"ratio_to_{floor}"] for v in results["variants"].values())
        assert targets[name]["worst_median_of_pairs"]["value"] == worst
        assert targets[name]["worst_best_over_best"]["value"] == max(
            v[f"ratio_of_best_to_{floor}"] for v in results["variants"].values())
        assert targets[name]["met"] == (worst <= 1.3)
    worst_step = max(v["max_relative_change"] for v in results["step_convergence"].values())
    assert targets["step halved changes IAE <= 1 %"]["met"] == (worst_step <= 0.01)
    assert targets["eight runs <= 3.5 s, < 2 GiB"]["met"] == (
        results["eight_runs_wall_s"] <= 3.5 and results["peak_memory_MiB"] < 2048)


def test_python_per_sample_counts_each_blocks_callbacks(tmp_path):
    """Per 10 ms sample of a CCPM run with computed force: one contour
    error, the CCPM's command and integral step, the D/A hold's latch (a
    Python hold, so that Simulator initialization can latch the first
    command), and the three precomputed outputs (inverse kinematics' two,
    inverse dynamics' one); one contour
    search per sample, each ended by the look-up, the nodes' bounds or the
    window search."""
    import python_per_sample

    out = tmp_path / "python.json"
    assert python_per_sample.main(["--duration", "0.5", "--repeats", "1", "--controllers",
                                   "ccpm_force", "--out", str(out)]) == 0
    runs = json.loads(out.read_text())["runs"]
    assert set(runs) == {"ccpm_force/1", "ccpm_force/2"}
    for blocks in runs.values():
        calls = {block: entry["calls_per_sample"] for block, entry in blocks.items()}
        assert calls == {"contour_error": 1.0, "ccpm": 2.0, "valve_law": 1.0,
                         "inverse_kinematics, inverse_dynamics": 3.0}
        # The latch copies a vector: under the profiler's resolution it may show 0 us.
        assert all(entry["us_per_sample"] > 0.0 for block, entry in blocks.items()
                   if block != "valve_law")
        searches = blocks["contour_error"]["searches"]
        assert searches["searches"] == 50
        assert searches["by_bounds"] + searches["window_search"] <= 50

"""The benchmark script runs end to end and writes what the README reports."""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench  # noqa: E402


def test_benchmark_writes_its_figures(tmp_path):
    out = tmp_path / "results.json"
    assert bench.main(["--duration", "0.3", "--repeats", "1", "--out", str(out)]) == 0
    results = json.loads(out.read_text())
    assert set(results["variants"]) == {f"{c}/{t}" for c in
                                        ("velocity", "velocity_force", "ccpm", "ccpm_force")
                                        for t in (1, 2)}
    for v in results["variants"].values():
        assert v["ratio_to_moving"] == v["advance_s"] / results["moving_plant_s"]
    # Open loop on the exact computed forces the moving floor stays on its path.
    assert results["moving_plant_final_error_m"] < 1e-4
    assert results["eight_runs_wall_s"] > 0 and results["peak_memory_MiB"] > 0
    for v in results["step_convergence"].values():
        assert len(v["iae_mm_s"]) == 3 and v["max_relative_change"] >= 0

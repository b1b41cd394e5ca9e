"""The sweep summary: rank correlations and quantiles against hand computations."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pytest

from hpm.analysis.sweep.summary import sensitivity, write_summary
from hpm.analysis.sweep.spec import Parameter, SweepSpec


def _spec(keys):
    parameters = tuple(Parameter(key=k, distribution="uniform", base=1.0, low=0.0, high=1.0,
                                 reason=f"why {k}") for k in keys)
    return SweepSpec(name="synthetic", source="<test>", scenario_source="<test>",
                     scenario_name="paper", scenario_document={}, parameters=parameters,
                     controllers=("velocity", "ccpm"), trajectories=(("1", 1),),
                     duration_s=1.0, samples=40, seed=0)


def _pearson_of_ranks(x, y):
    rx = np.argsort(np.argsort(x)).astype(float)  # no ties in these draws
    ry = np.argsort(np.argsort(y)).astype(float)
    rx -= rx.mean()
    ry -= ry.mean()
    return float(rx @ ry / np.sqrt((rx @ rx) * (ry @ ry)))


@pytest.fixture()
def table():
    rng = np.random.default_rng(5)
    n = 40
    a, b = rng.random(n), rng.random(n)
    noise = rng.random(n)
    rows = []
    for controller in ("velocity", "ccpm"):
        for k in range(n):
            sign = 1.0 if controller == "velocity" else -1.0
            rows.append({
                "run": len(rows), "sample": k, "grid": 0, "controller": controller,
                "trajectory": "1", "p.a": a[k], "p.b": b[k], "status": "ok", "message": "",
                "iae_mm_s_1": np.exp(sign * 3 * a[k]),           # monotone in a
                "iae_mm_s_2": a[k] + 2 * noise[k], "iae_mm_s_3": b[k] ** 3,
                "contour_iae_mm_s": 5.0 + b[k] - a[k],
                "wall_time_s": 1.0, "worker_peak_rss_MiB": 200.0})
    rows.append({**rows[0], "run": len(rows), "status": "guard", "message": "stopped",
                 **{m: None for m in ("iae_mm_s_1", "iae_mm_s_2", "iae_mm_s_3",
                                      "contour_iae_mm_s")}})
    return pa.Table.from_pylist(rows)


def test_rank_correlations_match_the_hand_formula(table):
    rho = sensitivity(table, _spec(["p.a", "p.b"]))
    velocity, ccpm = rho[("velocity", "1")], rho[("ccpm", "1")]
    assert velocity["iae_mm_s_1"]["p.a"] == pytest.approx(1.0, abs=1e-12)
    assert ccpm["iae_mm_s_1"]["p.a"] == pytest.approx(-1.0, abs=1e-12)
    assert velocity["iae_mm_s_3"]["p.b"] == pytest.approx(1.0, abs=1e-12)
    rows = [r for r in table.to_pylist() if r["status"] == "ok" and r["controller"] == "velocity"]
    a = np.array([r["p.a"] for r in rows])
    for metric in ("iae_mm_s_2", "contour_iae_mm_s"):
        y = np.array([r[metric] for r in rows])
        assert velocity[metric]["p.a"] == pytest.approx(_pearson_of_ranks(a, y), abs=1e-12)


def test_summary_files(table, tmp_path):
    summary = write_summary(table, _spec(["p.a", "p.b"]), tmp_path)
    assert summary["status"] == {"ok": 80, "invalid": 0, "guard": 1, "error": 0}
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    q = on_disk["quantiles"]["ccpm / 1"]["contour_iae_mm_s"]
    values = [r["contour_iae_mm_s"] for r in table.to_pylist()
              if r["status"] == "ok" and r["controller"] == "ccpm"]
    assert q["n"] == 40
    assert q["median"] == pytest.approx(float(np.median(values)), rel=1e-12)
    assert q["p95"] == pytest.approx(float(np.percentile(values, 95)), rel=1e-12)
    page = (tmp_path / "summary.html").read_text()
    assert "why p.b" in page and "stopped" in page
    for name in ("distributions.png", "sensitivity.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

"""Sweeps: the same rows on every engine, failures as rows, resume after a kill."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from documented import documented_columns

from hpm.analysis.run.metrics import run_metrics
from hpm.analysis.run.simulation import simulate
from hpm.analysis.sweep.results import (PARTIAL, RESULTS, TIMING_COLUMNS, read_results,
                                        read_table, results_equal)
from hpm.analysis.sweep.engine import sweep
from hpm.analysis.execution.executors import DaskExecutor, ProcessExecutor
from hpm.analysis.sweep.spec import load_sweep
from hpm.plant.scenario import load_scenario
from hpm.systems.motions import resolve_path

# Starts worker processes on both cores: never beside another test that does.
pytestmark = pytest.mark.xdist_group(name="both_cores")

SWEEP = """\
name: eight
scenario: paper
parameters:
  rig.friction.coulomb_N: {distribution: uniform, low: 0.0, high: 20.0}
  controller.k1_V_per_mm_s[0]: {distribution: normal, std: 0.03, low: -0.06, high: 0.06,
                                relative: true}
  rig.payload.mass_kg: {distribution: choice, values: [34.0, 38.5, 43.0]}
controllers: [velocity, ccpm]
trajectories: [1]
duration_s: 1.0
samples: 4
seed: 11
"""


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sweep") / "eight.yaml"
    path.write_text(SWEEP)
    return path


@pytest.fixture(scope="module")
def reference_folder(sweep_file, tmp_path_factory) -> Path:
    """The sweep on one local worker process, uninterrupted."""
    out = tmp_path_factory.mktemp("jobs1")
    with ProcessExecutor(1) as executor:
        sweep(load_sweep(sweep_file), executor, out=out, timeout_s=120, summary=False)
    return out


@pytest.fixture(scope="module")
def reference(reference_folder):
    return read_table(reference_folder / RESULTS)


def test_read_results_is_the_parquet_file_with_the_documented_columns(reference_folder,
                                                                      sweep_file):
    import pandas as pd

    frame = read_results(reference_folder)
    pd.testing.assert_frame_equal(frame, pd.read_parquet(reference_folder / RESULTS))
    pd.testing.assert_frame_equal(read_results(reference_folder / RESULTS), frame)
    documented = documented_columns("A sweep's table")
    keys = [p.key for p in load_sweep(sweep_file).parameters]
    star = documented.index("*")
    assert list(frame.columns) == documented[:star] + keys + documented[star + 1:]
    assert frame["iae_mm_s_1"].dtype == np.float64 and len(frame) == 8


def test_eight_runs_are_one_row_each_and_match_a_direct_run(reference, sweep_file):
    spec = load_sweep(sweep_file)
    assert reference.num_rows == 8
    assert reference.column("run").to_pylist() == list(range(8))
    assert set(reference.column("status").to_pylist()) == {"ok"}
    # sample 0's uniform draw, from (seed, sample) alone
    rng = np.random.default_rng(np.random.SeedSequence(11, spawn_key=(0,)))
    row = reference.slice(1, 1).to_pylist()[0]  # sample 0, ccpm
    assert row["rig.friction.coulomb_N"] == pytest.approx(20.0 * rng.random(), rel=0, abs=1e-15)
    # the row's metrics are those of the same run made directly
    values = {p.key: row[p.key] for p in spec.parameters}
    log = simulate("ccpm", "1", load_scenario("paper", values), 1.0)
    direct = run_metrics(log)
    assert [row[f"iae_mm_s_{j}"] for j in (1, 2, 3)] == direct["iae_mm_s"]
    assert row["contour_iae_mm_s"] == direct["contour_iae_mm_s"]
    assert 100 < row["worker_peak_rss_MiB"] < 1024


def test_the_sweep_on_the_reduced_plant_names_it_in_every_row(reference, tmp_path):
    """The same sweep with ``set: simulation.plant: !ReducedPlant``: each
    row names its plant model, and every IAE is within 1e-3 of the
    MultibodyPlant's row."""
    path = tmp_path / "reduced.yaml"
    path.write_text(SWEEP.replace("name: eight\n", "name: eight_reduced\n"
                                  "set: {simulation.plant: !ReducedPlant {}}\n"))
    with ProcessExecutor(1) as executor:
        table = sweep(load_sweep(path), executor, out=tmp_path / "out", timeout_s=120,
                      summary=False)
    assert table.column("plant_model").to_pylist() == ["ReducedPlant"] * 8
    assert reference.column("plant_model").to_pylist() == ["MultibodyPlant"] * 8
    for j in (1, 2, 3):
        column = f"iae_mm_s_{j}"
        np.testing.assert_allclose(table.column(column).to_pylist(),
                                   reference.column(column).to_pylist(), rtol=1e-3)


@pytest.fixture(scope="module")
def dask_cluster():
    """One LocalCluster of two worker processes for the module's Dask tests
    (each start takes seconds); a start that stalls on a machine busy with
    other work is tried once more."""
    from distributed import Client, LocalCluster

    for attempt in range(2):
        cluster = client = None
        try:
            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None, timeout=60,
                                   silence_logs=logging.ERROR)
            client = Client(cluster, timeout=60)
            client.wait_for_workers(2, timeout=60)
            break
        except (TimeoutError, OSError):
            _close(client, cluster)
            if attempt:
                raise
    try:
        yield cluster, client
    finally:
        _close(client, cluster)


def _close(client, cluster) -> None:
    if client is not None:
        client.close(timeout=30)
    if cluster is not None:
        cluster.close(timeout=30)


def test_two_processes_and_dask_give_the_same_rows(reference, sweep_file, tmp_path,
                                                   dask_cluster):
    spec = load_sweep(sweep_file)
    with ProcessExecutor(2) as executor:
        two = sweep(spec, executor, out=tmp_path / "jobs2", timeout_s=120, summary=False)
    assert results_equal(read_table(tmp_path / "jobs2" / RESULTS), reference)
    assert results_equal(two, reference)

    cluster, client = dask_cluster
    sweep(spec, DaskExecutor(client), out=tmp_path / "dask", timeout_s=120, summary=False)
    # the command line on the same cluster, by its scheduler's address
    from hpm.analysis.cli.main import main

    assert main(["sweep", str(sweep_file), "--scheduler", cluster.scheduler_address,
                 "--out", str(tmp_path / "scheduler")]) == 0
    assert results_equal(read_table(tmp_path / "dask" / RESULTS), reference)
    assert results_equal(read_table(tmp_path / "scheduler" / RESULTS), reference)


HEXAPOD_SWEEP = """\
name: hexapod_eight
scenario: hexapod
uncertainty: hexapod
controllers: [velocity, ccpm_force]
trajectories: [heave, sway]
duration_s: 1.0
samples: 2
seed: 5
"""


def _largest_difference(a, b) -> float:
    """The largest absolute difference of two tables' numbers, timing aside
    (0 for equal tables; what differs, not only whether)."""
    keep = [c for c in a.column_names if c not in TIMING_COLUMNS]
    largest = 0.0
    for name in keep:
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        if isinstance(x[0], float):
            largest = max(largest, float(np.nanmax(np.abs(np.subtract(x, y, dtype=float)))))
    return largest


def test_a_hexapod_sweep_gives_the_same_rows_on_every_engine(tmp_path, dask_cluster):
    """Eight 1 s runs of the hexapod's uncertainty set on two motions: the
    same rows on one process, two and a LocalCluster; a row's metrics are
    those of the same run made directly, and the summary has the six legs."""
    path = tmp_path / "hexapod_eight.yaml"
    path.write_text(HEXAPOD_SWEEP)
    spec = load_sweep(path)
    assert spec.run_count == 8 and spec.legs == 6
    tables = []
    for jobs in (1, 2):
        with ProcessExecutor(jobs) as executor:
            tables.append(sweep(spec, executor, out=tmp_path / f"jobs{jobs}", timeout_s=120,
                                summary=jobs == 1))
    _, client = dask_cluster
    tables.append(sweep(spec, DaskExecutor(client), out=tmp_path / "dask", timeout_s=120,
                        summary=False))
    one = tables[0]
    assert one.column("status").to_pylist() == ["ok"] * 8, one.column("message").to_pylist()
    documented = documented_columns("A sweep's table", legs=6)
    star = documented.index("*")
    assert one.column_names == (documented[:star] + [p.key for p in spec.parameters]
                                + documented[star + 1:])
    assert one.column("trajectory").to_pylist() == ["heave", "sway"] * 4
    for other in tables[1:]:
        assert _largest_difference(other, one) == 0.0
        assert results_equal(other, one)
    # run 7: sample 1, ccpm_force on sway, made directly with its drawn values
    row = one.slice(7, 1).to_pylist()[0]
    assert (row["sample"], row["controller"], row["trajectory"]) == (1, "ccpm_force", "sway")
    scenario = load_scenario("hexapod", {p.key: row[p.key] for p in spec.parameters})
    direct = run_metrics(simulate("ccpm_force", resolve_path("sway", scenario), scenario, 1.0))
    assert [row[f"iae_mm_s_{j}"] for j in range(1, 7)] == direct["iae_mm_s"]
    assert row["contour_iae_mm_s"] == direct["contour_iae_mm_s"]
    # the summary's quantiles, per leg, against numpy's on the table
    summary = json.loads((tmp_path / "jobs1" / "summary.json").read_text())
    heave = [r for r in one.to_pylist() if (r["controller"], r["trajectory"])
             == ("velocity", "heave")]
    for j in (1, 6):
        q = summary["quantiles"]["velocity / heave"][f"iae_mm_s_{j}"]
        assert q["median"] == pytest.approx(np.median([r[f"iae_mm_s_{j}"] for r in heave]),
                                            rel=1e-12)
    assert "iae_mm_s_6" in (tmp_path / "jobs1" / "summary.html").read_text()


def test_a_hexapod_sweep_has_a_column_per_leg(tmp_path):
    """The table's per-leg metrics follow the base rig: six legs, six
    columns each, known before any run."""
    (tmp_path / "w.yaml").write_text(
        "waypoints:\n"
        "  - {t_s: 0, x_m: 0, y_m: 0, z_m: 1.0, roll_rad: 0, pitch_rad: 0, yaw_rad: 0}\n"
        "  - {t_s: 1, x_m: 0, y_m: 0, z_m: 1.01, roll_rad: 0, pitch_rad: 0, yaw_rad: 0}\n")
    (tmp_path / "hex.yaml").write_text("name: hex\nscenario: hexapod\ncontrollers: [a]\n"
                                       "trajectories: [w.yaml]\nduration_s: 0.1\n")
    spec = load_sweep(tmp_path / "hex.yaml")
    assert spec.legs == 6
    with ProcessExecutor(1) as executor:
        table = sweep(spec, executor, timeout_s=120, summary=False)
    (row,) = table.to_pylist()
    assert row["status"] == "ok", row["message"]
    assert [c for c in table.column_names if c.startswith("iae_mm_s_")] == [
        f"iae_mm_s_{i}" for i in range(1, 7)]
    assert all(row[f"iae_mm_s_{i}"] > 0 for i in range(1, 7))


def test_a_failing_sample_is_a_row_and_the_rest_run(tmp_path):
    """Each value is in its field's range (checked when the file is read);
    a platform moment that breaks the triangle inequality with the others
    is refused when its run's scenario is built, a gap bound of 1e-13 m by
    the run's guard."""
    path = tmp_path / "fails.yaml"
    path.write_text("""\
scenario: paper
parameters:
  rig.payload.mass_kg: {distribution: grid, values: [38.5, 45.0]}
  rig.platform.izz_kg_m2: {distribution: grid, values: [1.2467, 5.0]}
  simulation.max_constraint_gap_m: {distribution: grid, values: [1.0e-4, 1.0e-13]}
controllers: [velocity]
trajectories: [1]
duration_s: 0.6
""")
    with ProcessExecutor(2) as executor:
        table = sweep(load_sweep(path), executor, out=tmp_path / "out", timeout_s=120)
    rows = table.to_pylist()
    status = [(r["rig.payload.mass_kg"], r["rig.platform.izz_kg_m2"],
               r["simulation.max_constraint_gap_m"], r["status"]) for r in rows]
    assert status == [(38.5, 1.2467, 1e-4, "ok"), (38.5, 1.2467, 1e-13, "guard"),
                      (38.5, 5.0, 1e-4, "invalid"), (38.5, 5.0, 1e-13, "invalid"),
                      (45.0, 1.2467, 1e-4, "ok"), (45.0, 1.2467, 1e-13, "guard"),
                      (45.0, 5.0, 1e-4, "invalid"), (45.0, 5.0, 1e-13, "invalid")]
    assert "field 'rig.platform.izz_kg_m2' = 5.0" in rows[2]["message"]
    assert "max_constraint_gap_m" in rows[1]["message"]
    assert rows[1]["iae_mm_s_1"] is None and rows[0]["iae_mm_s_1"] > 0
    # the heavier payload sinks more under velocity control
    assert rows[4]["iae_mm_s_1"] > rows[0]["iae_mm_s_1"]
    assert (tmp_path / "out" / "summary.html").is_file()
    assert not (tmp_path / "out" / PARTIAL).exists()


def _rows_done(path: Path) -> int:
    import pyarrow.parquet as pq

    try:
        return pq.read_metadata(path).num_rows
    except Exception:  # not there yet, or being replaced
        return 0


def test_kill_then_resume_equals_an_uninterrupted_sweep(reference, sweep_file, tmp_path):
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "hpm.analysis.cli.main", "sweep", str(sweep_file), "--jobs", "1",
               "--runs-per-task", "1", "--out", str(out)]
    proc = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while _rows_done(out / PARTIAL) < 2:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    partial = read_table(out / PARTIAL)
    assert 2 <= partial.num_rows < 8
    assert not (out / RESULTS).exists()

    from hpm.analysis.cli.main import main

    # resumed on the other engine, through the command line's --dask-local
    assert main(["sweep", str(sweep_file), "--dask-local", "2", "--resume", "--out",
                 str(out)]) == 0
    resumed = read_table(out / RESULTS)
    assert results_equal(resumed, reference)
    # the rows that were done were kept, not run again
    kept = resumed.filter(np.isin(resumed.column("run").to_numpy(),
                                  partial.column("run").to_numpy()))
    assert kept.column("wall_time_s").to_pylist() == partial.column("wall_time_s").to_pylist()
    assert not (out / PARTIAL).exists()


def test_resume_refuses_results_of_another_sweep(sweep_file, tmp_path, capsys):
    from hpm.analysis.cli.main import main

    out = tmp_path / "other"
    assert main(["sweep", str(sweep_file), "--samples", "1", "--out", str(out)]) == 0
    assert main(["sweep", str(sweep_file), "--samples", "1", "--resume", "--out", str(out),
                 "--set", "rig.friction.viscous_N_s_per_m=5"]) == 2
    assert "made by another sweep" in capsys.readouterr().err



def test_a_worker_killed_mid_batch_fails_its_runs_only(reference, sweep_file, tmp_path,
                                                       monkeypatch):
    from hpm.analysis.sweep import engine as sweep_module

    original = sweep_module.run_batch

    def dies_on_run_three(job):  # inherited by the forked workers
        if any(run[0] == 3 for run in job["runs"]):
            os.kill(os.getpid(), signal.SIGKILL)
        return original(job)

    monkeypatch.setattr(sweep_module, "run_batch", dies_on_run_three)
    with ProcessExecutor(2) as executor:
        table = sweep(load_sweep(sweep_file), executor, out=tmp_path, runs_per_task=1,
                      timeout_s=120, summary=False)
    rows = table.to_pylist()
    assert [r["status"] for r in rows] == ["ok"] * 3 + ["error"] + ["ok"] * 4
    assert "killed by signal 9" in rows[3]["message"]
    ok = [i for i in range(8) if i != 3]
    assert results_equal(table.take(ok), reference.take(ok))

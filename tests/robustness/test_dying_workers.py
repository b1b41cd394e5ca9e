"""Workers that die are results, not hangs. A sweep of 20 runs in which one
run's worker is SIGKILLed, one dies by SIGSEGV, one by SIGABRT and one runs
away with memory past ``--max-memory-per-run``: the other 16 rows are those
of an undisturbed sweep, the four are failed rows naming their causes, and the
sweep ends with exit status 0 and a one-line summary, on the process pool,
through the Python API without ``timeout_s``, and on a ``LocalCluster``
(where a Dask worker lost mid-task is also retried, once, by Dask, and a
run that loses its worker every time is a failed row). The faults are a
plugin controller's (tests/plugins/faulty_controller.py)."""

import json
import os
import sys
import textwrap
from pathlib import Path

import pytest

from hpm.analysis.sweep.results import RESULTS, read_table, results_equal

from cli_processes import run_group

PLUGINS = str(Path(__file__).resolve().parents[1] / "plugins")
CAP_MIB = 1500  # a worker holds about 0.5 GiB; the runaway run passes this in a second
SWEEP = """\
name: faults
scenario: paper
parameters:
  rig.friction.coulomb_N: {distribution: uniform, low: 0.0, high: 20.0}
controllers: [faulty_velocity]
trajectories: [1]
duration_s: 0.1
samples: 20
seed: 34
"""
# Sample -> fault. 20 runs on 2 workers go in batches of 3 (runs 0-2, 3-5, ...):
# locally the faults are the first or the last run of a batch (the rest of the
# batch runs on a fresh worker); on Dask, where each batch starts an
# interpreter, the last ones; run 14 loses its Dask worker the first time,
# run 8 every time.
FAULTS = {3: "kill", 8: "segv", 12: "abort", 17: "memory"}
DASK_FAULTS = {2: "kill", 5: "segv", 11: "abort", 17: "memory"}
LOST_ONCE, LOST = 14, 8
CAUSES = {"kill": "killed by signal 9 (SIGKILL)", "segv": "killed by signal 11 (SIGSEGV)",
          "abort": "killed by signal 6 (SIGABRT)",
          "memory": f"above the memory cap of {CAP_MIB} MiB",
          "lose_worker": "the Dask worker running it was lost, 2 times (KilledWorker)"}

pytestmark = pytest.mark.xdist_group(name="both_cores")  # workers of their own


@pytest.fixture(scope="module")
def plugin():
    """The plugin registered here (the registry and the import restored
    afterwards) and named for every process this module starts."""
    import hpm.diagrams.registry as registry

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
        mp.setattr(registry, "_loaded_modules", set(registry._loaded_modules))
        mp.delitem(sys.modules, "faulty_controller", raising=False)
        mp.syspath_prepend(PLUGINS)
        mp.setenv(registry.MODULES_VARIABLE, "faulty_controller")
        mp.setenv("PYTHONPATH", os.pathsep.join([PLUGINS, os.environ.get("PYTHONPATH", "")]))
        yield


@pytest.fixture(scope="module")
def sweep_file(plugin, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("faults") / "faults.yaml"
    path.write_text(SWEEP)
    return path


def _faults(sweep_file, faults) -> str:
    """HPM_FAULTS for ``faults`` (sample -> fault): each run is picked by its
    drawn friction, as the plugin reads it."""
    from hpm.analysis.sweep.spec import load_sweep

    spec = load_sweep(sweep_file)
    return json.dumps({repr(spec.sample_values(sample)["rig.friction.coulomb_N"]): fault
                       for sample, fault in faults.items()})


@pytest.fixture(scope="module")
def undisturbed(sweep_file):
    from hpm.analysis.execution.executors import ProcessExecutor
    from hpm.analysis.sweep.engine import sweep
    from hpm.analysis.sweep.spec import load_sweep

    with ProcessExecutor(2) as executor:
        return sweep(load_sweep(sweep_file), executor, summary=False)


def _check(table, undisturbed, faults=FAULTS):
    rows = table.to_pylist()
    assert [r["run"] for r in rows] == list(range(20))
    failed = {r["sample"]: r["message"] for r in rows if r["status"] != "ok"}
    assert sorted(failed) == sorted(faults), failed
    for sample, fault in faults.items():
        assert CAUSES[fault] in failed[sample], failed[sample]
        assert rows[sample]["status"] == "error" and rows[sample]["iae_mm_s_1"] is None
    ok = [r["run"] for r in rows if r["status"] == "ok"]
    assert len(ok) == 20 - len(faults)
    assert results_equal(table.take(ok), undisturbed.take(ok))
    assert set(undisturbed.column("status").to_pylist()) == {"ok"}


def _cli(sweep_file, out, engine, faults, failed=4):
    env = {**os.environ, "HPM_FAULTS": faults, "HPM_FAULTS_ONCE": str(out.parent)}
    code, stdout, stderr = run_group([sys.executable, "-m", "hpm.analysis.cli.main", "sweep",
                                      str(sweep_file), *engine, "--max-memory-per-run",
                                      str(CAP_MIB), "--out", str(out)], env=env, timeout=300,
                                     stderr=out.parent / "stderr.txt", fresh=[out])
    assert code == 0, stderr
    assert stdout.strip().splitlines() == [
        f"sweep 'faults': 20 runs, {failed} failed (error) -> {out / RESULTS}, "
        f"{out / 'summary.html'}"]
    # stderr is a file: no progress bar, nothing but warnings
    assert "\r" not in stderr and "run/s" not in stderr and "Traceback" not in stderr, stderr
    assert all(line.startswith("hpm sweep: warning: ") for line in stderr.splitlines()), stderr
    return read_table(out / RESULTS)


def test_on_the_process_pool(sweep_file, undisturbed, tmp_path):
    _check(_cli(sweep_file, tmp_path / "out", ["--jobs", "2"], _faults(sweep_file, FAULTS)),
           undisturbed)


def test_through_the_api_without_a_timeout(sweep_file, undisturbed, tmp_path):
    script = textwrap.dedent(f"""\
        from hpm.analysis.execution.executors import ProcessExecutor
        from hpm.analysis.sweep.engine import sweep
        from hpm.analysis.sweep.spec import load_sweep

        with ProcessExecutor(2, max_memory_MiB={CAP_MIB}) as executor:
            sweep(load_sweep({str(sweep_file)!r}), executor, out={str(tmp_path)!r})
        """)
    env = {**os.environ, "HPM_FAULTS": _faults(sweep_file, FAULTS)}
    code, _, stderr = run_group([sys.executable, "-c", script], env=env, timeout=300,
                                fresh=[tmp_path / RESULTS])
    assert code == 0, stderr
    _check(read_table(tmp_path / RESULTS), undisturbed)


def test_on_a_local_cluster_with_lost_workers(sweep_file, undisturbed, tmp_path):
    """Run 14 kills its Dask worker the first time: Dask runs its task again
    on the restarted worker, and its row is the undisturbed one. Run 8 kills
    its worker every time: after Dask's one retry its batch runs again one run
    per task, and run 8, retried once more, is a failed row."""
    faults = {**DASK_FAULTS, LOST: "lose_worker"}
    table = _cli(sweep_file, tmp_path / "out", ["--dask-local", "2"],
                 _faults(sweep_file, {**faults, LOST_ONCE: "lose_worker_once"}), failed=5)
    assert (tmp_path / "worker_lost").exists()  # the worker was lost
    _check(table, undisturbed, faults)


def test_a_scheduler_that_does_not_answer_is_an_error_within_10_s(tmp_path):
    """A closed port is refused at once, within 10 s of the command's start;
    a server that takes the connection but never answers as a Dask scheduler
    does (here one that never reads) within the scheduler's 5 s more."""
    import socket
    import time

    from hpm.analysis.execution.executors import SCHEDULER_TIMEOUT_S

    (tmp_path / "s.yaml").write_text(SWEEP.replace("faulty_velocity", "a"))
    with socket.socket() as closed, socket.socket() as silent:
        closed.bind(("127.0.0.1", 0))
        silent.bind(("127.0.0.1", 0))
        silent.listen()  # connections complete in its backlog; nothing answers them
        ports = {"closed": closed.getsockname()[1], "silent": silent.getsockname()[1]}
        closed.close()  # a port that was free a moment ago: closed now
        took = {}
        for peer, port in ports.items():
            start = time.monotonic()
            # A try not done in time (start-up included) fails, and is tried once more.
            code, _, stderr = run_group([str(Path(sys.executable).with_name("hpm")), "sweep",
                                         str(tmp_path / "s.yaml"), "--scheduler",
                                         f"tcp://127.0.0.1:{port}", "--out",
                                         str(tmp_path / "out")],
                                        timeout=10 if peer == "closed" else 30)
            took[peer] = time.monotonic() - start
            assert code == 2, stderr
            why = ("nothing answers there (Connection refused)" if peer == "closed"
                   else f"no Dask scheduler answered within {SCHEDULER_TIMEOUT_S:g} s "
                        "(TimeoutError)")
            assert stderr.strip().splitlines() == [
                f"hpm sweep: error: --scheduler = 'tcp://127.0.0.1:{port}': {why}"]
            assert list(tmp_path.iterdir()) == [tmp_path / "s.yaml"]
    # the silent one waits the scheduler's time, no more (start-up aside)
    assert took["silent"] - took["closed"] < SCHEDULER_TIMEOUT_S + 5, took


def _sleep(seconds):
    import time

    time.sleep(seconds)
    return seconds


def _die_after(seconds):
    import signal
    import time

    time.sleep(seconds)
    os.kill(os.getpid(), signal.SIGKILL)


def test_a_dead_worker_is_seen_at_once_while_another_works():
    """A worker forked while another's pipe was open kept that pipe open, and
    that one's death was seen only when the other ended: each worker now
    holds no pipe but its own."""
    import time

    from hpm.analysis.execution.executors import ProcessExecutor, WorkerDied

    with ProcessExecutor(2, max_memory_MiB=CAP_MIB) as executor:
        start = time.monotonic()
        long = executor.submit(_sleep, 30.0)
        dying = executor.submit(_die_after, 0.5)
        with pytest.raises(WorkerDied, match=r"killed by signal 9 \(SIGKILL\)"):
            dying.result(timeout=60)
        seen = time.monotonic() - start
        executor.shutdown(cancel_futures=True)  # ends the long one now
    assert seen < 10, f"seen after {seen:.1f} s"
    assert long.cancelled() or long.exception() is not None


def test_a_reproduction_whose_worker_dies_ends_with_one_line(plugin, tmp_path):
    """The paper rig's friction is 0.0: the plugin's runs of the reproduction
    kill their workers. The reproduction ends at once, exit status 3 (a run
    stopped), one line naming the cause; no worker left, no tables."""
    out = tmp_path / "results"
    env = {**os.environ, "HPM_FAULTS": json.dumps({"0.0": "kill"})}
    code, _, stderr = run_group([sys.executable, "-m", "hpm.analysis.cli.main", "reproduce",
                                 "--scenario", "paper", "--jobs", "2", "--duration", "0.2",
                                 "--no-animation", "--out", str(out)], env=env, timeout=120,
                                fresh=[out])
    assert code == 3, stderr
    assert stderr.strip().splitlines() == [
        "hpm reproduce: error: worker process killed by signal 9 (SIGKILL) before returning "
        "its result"], stderr
    assert not (out / "tables.json").exists() and not list(out.rglob(".*.partial"))

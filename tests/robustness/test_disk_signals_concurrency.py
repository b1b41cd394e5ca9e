"""A full disk, a second reproduction into the same folder, SIGTERM to a
reproduction with two workers, and random YAML text: the result is whole or
absent, the message is one line, and no process is left behind."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tracemalloc

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hpm.analysis.cli.main import main
from hpm.analysis.run.folder import RUN_FILES
from hpm.plant.parameters import Scenario
from hpm.plant.errors import ScenarioError
from hpm.plant.scenario import load_scenario

from cli_processes import group_alive, start_cli, stop_group, wait_for

SIM = ["simulate", "--controller", "a", "--trajectory", "1", "--duration", "0.5"]


@pytest.fixture
def small_disk(tmp_path):
    """A 400 KiB tmpfs: room for one run's files (about 200 KiB), not two."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(disk)],
                          capture_output=True, timeout=30)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True, timeout=30)


def test_full_disk_keeps_the_earlier_result_whole(small_disk, capsys):
    out = small_disk / "run"
    assert main(SIM + ["--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert sorted(before) == sorted(RUN_FILES)
    filler = small_disk / "filler"
    free = shutil.disk_usage(small_disk).free
    filler.write_bytes(b"\0" * max(0, free - 40_000))  # room for part of a log, no more
    capsys.readouterr()
    assert main(["simulate", "--controller", "b", "--trajectory", "1", "--duration", "0.5",
                 "--force", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "No space left on device" in err, err
    assert "Traceback" not in err and len(err) <= 300
    # The earlier run, whole and unchanged; no temporary folder beside it.
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler", "run"]


def test_two_reproductions_into_one_folder(tmp_path):
    out = tmp_path / "results"
    args = ["reproduce", "--scenario", "paper", "--duration", "0.5", "--jobs", "1",
            "--no-animation", "--out", str(out)]
    first = start_cli(args)
    try:
        # The first holds the lock once its scenario folder is claimed.
        assert wait_for(lambda: (out / "paper" / "scenario.yaml").exists(), 60)
        second = subprocess.run([sys.executable, "-m", "hpm.analysis.cli.main", *args],
                                capture_output=True, text=True, timeout=120)
        _, first_err = first.communicate(timeout=240)
    finally:
        stop_group(first)
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "another hpm command is writing" in lines[0], second.stderr
    assert str(out) in lines[0] and "Traceback" not in second.stderr
    assert first.returncode == 0, first_err
    tables = json.loads((out / "tables.json").read_text())
    assert len(tables["iae_mm_s"]["paper"]["1"]) == 4
    for run in (out / "paper").iterdir():
        if run.is_dir():
            assert sorted(p.name for p in run.iterdir()) == sorted(RUN_FILES)


def test_resume_trusts_only_a_run_with_all_its_files(tmp_path):
    from hpm.analysis.paper.reproduction import _finished, scenario_digest

    scenario = load_scenario("paper")
    digest = scenario_digest(scenario)
    run = tmp_path / "velocity_1"
    assert main(SIM + ["--out", str(run)]) == 0
    metrics = json.loads((run / "metrics.json").read_text())
    (run / "metrics.json").write_text(json.dumps({**metrics, "scenario_digest": digest}))
    assert _finished(run, digest, 0.5)
    assert not _finished(run, digest, 1.0)  # another duration
    assert not _finished(run, "0" * 16, 0.5)  # another scenario
    for name in RUN_FILES:
        kept = (run / name).read_bytes()
        (run / name).write_bytes(b"")
        assert not _finished(run, digest, 0.5), name
        (run / name).unlink()
        assert not _finished(run, digest, 0.5), name
        (run / name).write_bytes(kept)
    (run / "metrics.json").write_text("{not json")
    assert not _finished(run, digest, 0.5)


@pytest.mark.xdist_group(name="both_cores")  # two workers
def test_sigterm_to_a_two_worker_reproduction_leaves_no_process(tmp_path):
    out = tmp_path / "results"
    proc = start_cli(["reproduce", "--scenario", "paper", "--jobs", "2", "--duration", "20",
                      "--no-animation", "--out", str(out)])
    try:
        assert wait_for(lambda: len(group_alive(proc.pid)) >= 3, 60)  # parent and 2 workers
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)  # to the parent only, as a supervisor does
        _, err = proc.communicate(timeout=30)
        gone = wait_for(lambda: not group_alive(proc.pid), 5)
    finally:
        stop_group(proc)
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == [
        "hpm reproduce: terminated by SIGTERM; no partial result is left"]
    assert gone, f"left behind: {group_alive(proc.pid)}"
    assert not (out / "tables.json").exists() and not list(out.rglob(".*.partial"))


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("binding", ["reports another error", "swallows it"])
def test_a_signal_a_binding_mangles_still_stops_the_command(monkeypatch, capsys, signum, code,
                                                             binding):
    """A C++ binding converting its arguments when the signal's exception is
    raised turns it into a TypeError (pybind11), or loses it."""
    import hpm.analysis.cli.run_commands as cli

    def run(args):
        try:
            os.kill(os.getpid(), signum)
            time.sleep(5)
        except BaseException:
            if binding == "reports another error":
                raise TypeError("set_value(): incompatible function arguments") from None
        return 0

    monkeypatch.setattr(cli, "diagram_command", run)
    assert main(["diagram", "--controller", "a", "--out", "d.svg"]) == code
    err = capsys.readouterr().err.strip().splitlines()
    stopped = "interrupted by SIGINT" if code == 130 else "terminated by SIGTERM"
    assert err == [f"hpm diagram: {stopped}; no partial result is left"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers restored


def test_result_files_follow_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        assert main(SIM + ["--out", str(tmp_path / "run")]) == 0
    finally:
        os.umask(old)
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o750
    for name in RUN_FILES:
        assert (tmp_path / "run" / name).stat().st_mode & 0o777 == 0o640


# YAML made of the pieces that hurt: anchors, aliases, brackets, keys, numbers.
PIECES = st.sampled_from([
    "&a ", "&b ", "*a", "*b", "[", "]", "{", "}", ", ", ": ", "- ", "\n", "  ", "? ",
    "rig", "geometry", "radius_m", "name", "simulation", "duration_s", "7e8", "1:30", "0x1f",
    ".nan", "-.inf", "1e308", "~", "yes", "'", '"', "!!int ", "!!float ", "!!str ", "<<", "#",
    "---", "...", "%YAML 1.2\n", "\t", "\x00", "é", "\ufeff",
])


@settings(max_examples=250, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(pieces=st.lists(PIECES, max_size=80), repeat=st.integers(1, 4))
def test_random_yaml_text_never_a_traceback_nor_a_gibibyte(tmp_path, pieces, repeat):
    path = tmp_path / "random.yaml"
    path.write_text("".join(pieces) * repeat)
    tracemalloc.start()
    try:
        scenario = load_scenario(path)
    except ScenarioError as err:
        assert len(str(err)) <= 400 and str(path) in str(err)
    else:
        assert isinstance(scenario, Scenario)
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert peak < 2**30


def test_an_empty_or_comment_only_file_is_the_defaults(tmp_path):
    for text in ("", "# nothing here\n", "\ufeff", "---\n", "\n\n  \n"):
        path = tmp_path / "rig.yaml"
        path.write_text(text)
        assert load_scenario(path) == Scenario(name="rig")

"""What a person at a terminal sees: a progress bar only on a terminal, and
one line when Ctrl-C stops a command, from the moment the interpreter has
started anew on its allocator to the end."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cli_processes import run_group, stop_group, wait_for

pytestmark = pytest.mark.xdist_group(name="both_cores")  # each starts an hpm of its own

HPM = str(Path(sys.executable).with_name("hpm"))
TINY = "name: tiny\nscenario: paper\ncontrollers: [a]\ntrajectories: [1]\nduration_s: 0.1\nsamples: 2\n"


@pytest.mark.skipif(shutil.which("script") is None, reason="needs script (util-linux)")
def test_a_sweep_on_a_pseudo_terminal_shows_its_progress(tmp_path):
    """``script`` runs the command on a pseudo-terminal nobody sized: the bar
    is drawn 80 columns wide. (With stderr to a file no bar is written:
    tests/robustness/test_dying_workers.py.)"""
    (tmp_path / "tiny.yaml").write_text(TINY)
    command = f"{HPM} sweep {tmp_path / 'tiny.yaml'} --jobs 1 --out {tmp_path / 'out'}"
    code, screen, _ = run_group(["script", "-qec", command, "/dev/null"], timeout=300,
                                fresh=[tmp_path / "out"])
    assert code == 0, screen
    assert "tiny:   0%|" in screen and "2/2 [" in screen and "run/s" in screen, screen
    assert "sweep 'tiny': 2 runs, 0 failed" in screen


def _environ(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return b""


@pytest.mark.parametrize("delay", [0.0, 0.02, 0.1, 0.4, 1.2])
def test_ctrl_c_while_the_command_starts(tmp_path, delay):
    """SIGINT to the group ``delay`` s after the command started anew on its
    allocator (its interpreter starting up with the signal held off, then
    importing Drake): exit status 130, one line, no traceback, nothing left.
    Before that, only Python's own start-up (site's .pth files) runs."""
    out = tmp_path / "run"
    for _ in range(2):  # a second try when the machine stalls the first
        proc = subprocess.Popen([HPM, "simulate", "--controller", "a", "--trajectory", "1",
                                 "--duration", "5", "--out", str(out)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            if not wait_for(lambda: b"HPM_ALLOCATOR_LAUNCHED" in _environ(proc.pid), 60):
                continue
            time.sleep(delay)
            os.killpg(proc.pid, signal.SIGINT)
            _, err = proc.communicate(timeout=60)
            break
        except subprocess.TimeoutExpired:
            continue
        finally:
            stop_group(proc)
    else:
        pytest.fail("hpm simulate did not start anew, or not end after SIGINT, in 2 tries")
    assert proc.returncode == 130, err
    assert err.strip().splitlines() in (
        ["hpm: interrupted by SIGINT; no partial result is left"],
        ["hpm simulate: interrupted by SIGINT; no partial result is left"]), err
    assert not out.exists() and list(tmp_path.iterdir()) == []

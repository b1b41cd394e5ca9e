"""Running the CLI in its own process group, for tests that signal it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["wait_for", "group_alive", "start_cli", "stop_group"]


def wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def group_alive(pgid: int) -> list[int]:
    """Processes of process group ``pgid`` that have not exited."""
    alive = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                alive.append(int(entry.name))
    return alive


# main() once imported: a signal during Python's own start-up is not the CLI's.
LAUNCH = ("import sys; from hpm.analysis.cli.main import main; print('ready', flush=True); "
          "sys.exit(main(sys.argv[1:]))")


def start_cli(argv, **kw) -> subprocess.Popen:
    """The CLI in its own process group, returned once ``main`` is running."""
    proc = subprocess.Popen([sys.executable, "-c", LAUNCH, *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def stop_group(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()

"""Running the CLI in its own process group, for tests that signal it or
wait on it."""

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

__all__ = ["wait_for", "group_alive", "start_cli", "stop_group", "run_group"]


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


def run_group(argv, *, env=None, timeout: float, stderr=None, fresh=(), attempts: int = 2):
    """``(status, stdout, stderr)`` of ``argv`` run in its own process group,
    the whole group killed if it outlives ``timeout`` and the command run once
    more (a machine shared by other work can stall one try); ``fresh``: paths
    removed before each try, ``stderr``: a file stderr goes to (read back)."""
    for _ in range(attempts):
        for path in map(Path, fresh):
            shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(
                missing_ok=True)
        with open(stderr, "w") if stderr else open(os.devnull) as file:
            proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, text=True,
                                    stderr=file if stderr else subprocess.PIPE,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
            try:
                out, err = proc.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
            finally:
                stop_group(proc)
                if group_alive(proc.pid):  # the command's own workers, had it left any
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(proc.pid, signal.SIGKILL)
        return proc.returncode, out, Path(stderr).read_text() if stderr else err
    pytest.fail(f"{' '.join(map(str, argv))[:200]}: not done in {timeout:g} s, {attempts} tries")

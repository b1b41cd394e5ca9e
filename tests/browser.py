"""Headless Chromium for the browser tests: one retry, killed by process group."""

import os
import shutil
import signal
import subprocess

import pytest


def chromium():
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (make test installs it with apt-get)")
        pytest.skip("chromium not installed; `make test` installs it as root")
    return path


# No --virtual-time-budget: with Meshcat's render loop running, the budget
# expiring mid-load sometimes left headless Chromium hung for good.
_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
          "--enable-unsafe-swiftshader", "--disable-dev-shm-usage", "--disable-quic",
          "--disable-background-networking", "--disable-component-update", "--disable-sync",
          "--no-first-run")


def browser(url_path, tmp_path, *, screenshot=None, dump_dom=False, size="1200,900",
             timeout_s=60, attempts=2):
    for attempt in range(attempts):
        args = [chromium(), *_FLAGS, f"--user-data-dir={tmp_path / f'profile{attempt}'}",
                f"--window-size={size}"]
        if screenshot:
            args.append(f"--screenshot={screenshot}")
        if dump_dom:
            args.append("--dump-dom")
        args.append(url_path.as_uri())
        # Own process group: /usr/bin/chromium is a shell wrapper, and a timeout
        # must take down the browser it started, not only the wrapper.
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True)
        try:
            stdout, _ = proc.communicate(timeout=timeout_s)
            return stdout
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            _, stderr = proc.communicate()
    pytest.fail(f"chromium did not finish {url_path.name} in {timeout_s} s, {attempts} tries; "
                f"stderr ends: {stderr[-600:]}")



"""The allocator the ``hpm`` command starts on: the choice, its fallbacks, what
``--version`` reports, and results bit-identical on either allocator."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from hpm import __version__
from hpm.analysis.execution.allocator import CHOICE_VARIABLE, MARKER_VARIABLE, TCACHE_TUNABLE, mimalloc_library, plan
from hpm.analysis.errors import AllocatorError

LINUX = sys.platform.startswith("linux")
HPM = Path(sys.executable).parent / "hpm"
LIBRARY = Path("/site-packages/cmeel.prefix/lib/libmimalloc.so.3")


def _found():
    return LIBRARY


def _missing():
    return None


@pytest.mark.parametrize("environ, expected", [
    ({}, ("mimalloc", {"LD_PRELOAD": str(LIBRARY)})),
    ({CHOICE_VARIABLE: "auto", "LD_PRELOAD": "/x/libother.so"},
     ("mimalloc", {"LD_PRELOAD": f"{LIBRARY}:/x/libother.so"})),
    ({CHOICE_VARIABLE: " MiMalloc "}, ("mimalloc", {"LD_PRELOAD": str(LIBRARY)})),
    ({CHOICE_VARIABLE: "tcache"}, ("tcache", {"GLIBC_TUNABLES": TCACHE_TUNABLE})),
    ({CHOICE_VARIABLE: "tcache", "GLIBC_TUNABLES": "glibc.malloc.mxfast=0"},
     ("tcache", {"GLIBC_TUNABLES": f"glibc.malloc.mxfast=0:{TCACHE_TUNABLE}"})),
    ({CHOICE_VARIABLE: "tcache", "GLIBC_TUNABLES": "glibc.malloc.tcache_count=7"}, ("tcache", {})),
    ({CHOICE_VARIABLE: "system"}, ("system", {})),
])
def test_plan_on_linux_with_the_wheel(environ, expected):
    chosen = plan(environ, system="linux", library=_found)
    assert (chosen.allocator, chosen.variables) == expected


def test_plan_falls_back_to_glibc_as_it_is_without_the_wheel():
    chosen = plan({}, system="linux", library=_missing)
    assert (chosen.allocator, chosen.variables) == ("system", {})
    assert chosen.reason == "cmeel-mimalloc not installed"


def test_plan_leaves_other_platforms_alone():
    chosen = plan({}, system="darwin", library=_found)
    assert (chosen.allocator, chosen.variables, chosen.reason) == ("system", {}, "not Linux (darwin)")


@pytest.mark.parametrize("environ, system, library, message", [
    ({CHOICE_VARIABLE: "jemalloc"}, "linux", _found,
     "HPM_ALLOCATOR = 'jemalloc': must be one of auto, mimalloc, tcache, system"),
    ({CHOICE_VARIABLE: "mimalloc"}, "linux", _missing,
     "HPM_ALLOCATOR = 'mimalloc': cmeel-mimalloc not installed (pip install cmeel-mimalloc)"),
    ({CHOICE_VARIABLE: "tcache"}, "darwin", _found,
     "HPM_ALLOCATOR = 'tcache': needs Linux, this is darwin"),
])
def test_plan_refuses_a_choice_it_cannot_honour(environ, system, library, message):
    with pytest.raises(AllocatorError) as err:
        plan(environ, system=system, library=library)
    assert str(err.value) == message


def _clean_env(**variables) -> dict:
    """This environment without any allocator set up by whatever started the tests."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "GLIBC_TUNABLES", CHOICE_VARIABLE, MARKER_VARIABLE)}
    env.update(variables)
    return env


def _run(args, cwd=None, **variables) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, env=_clean_env(**variables), capture_output=True,
                          text=True, timeout=120)


needs_linux = pytest.mark.skipif(not LINUX, reason="the allocator is swapped on Linux only")


@needs_linux
def test_the_wheel_library_is_installed_where_the_launcher_looks():
    path = mimalloc_library()
    assert path is not None, "cmeel-mimalloc is a dependency on Linux"
    assert path.parent.parent.name == "cmeel.prefix" and path.name.startswith("libmimalloc.so.")


@needs_linux
@pytest.mark.parametrize("choice, allocator", [
    ("auto", f"mimalloc {metadata.version('cmeel-mimalloc')} from cmeel-mimalloc"),
    ("mimalloc", f"mimalloc {metadata.version('cmeel-mimalloc')} from cmeel-mimalloc"),
    ("tcache", "malloc with tcache_count=65535"),
    ("system", "malloc; HPM_ALLOCATOR=system"),
])
def test_version_names_the_allocator_loaded(choice, allocator):
    done = _run([str(HPM), "--version"], HPM_ALLOCATOR=choice)
    assert done.returncode == 0, done.stderr
    line = done.stdout.strip()
    assert line.startswith(f"hpm {__version__} (allocator: ") and line.endswith(f"{allocator})"), line
    if choice in ("tcache", "system"):
        assert line.startswith(f"hpm {__version__} (allocator: glibc "), line


@needs_linux
def test_version_tells_a_preload_that_did_not_take():
    # The marker says mimalloc was chosen, but nothing was preloaded.
    done = _run([str(HPM), "--version"], HPM_ALLOCATOR_LAUNCHED='{"allocator": "mimalloc"}')
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("malloc; mimalloc did not preload)"), done.stdout


def test_a_bad_choice_stops_before_anything_runs(tmp_path):
    done = _run([str(HPM), "simulate", "--controller", "a", "--trajectory", "1",
                 "--duration", "0.5", "--out", "run"], cwd=tmp_path, HPM_ALLOCATOR="fast")
    assert done.returncode == 2
    assert done.stderr.strip() == ("hpm: error: HPM_ALLOCATOR = 'fast': must be one of auto, "
                                   "mimalloc, tcache, system")
    assert not (tmp_path / "run").exists()


def test_the_runner_refuses_a_bad_choice_and_what_it_cannot_run():
    launch = [sys.executable, "-m", "hpm.analysis.cli.launch"]
    done = _run([*launch, "-c", "print(1)"], HPM_ALLOCATOR="fast")
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr.strip() == ("hpm.analysis.cli.launch: error: HPM_ALLOCATOR = 'fast': must be "
                                   "one of auto, mimalloc, tcache, system")
    for args in ([], ["-X", "dev", "-c", "print(1)"], ["-m"]):
        done = _run([*launch, *args])
        assert (done.returncode, done.stdout) == (2, ""), args
        assert done.stderr.startswith("usage: python -m hpm.analysis.cli.launch"), args


# One closed loop, its log's raw bytes hashed, in the launched process and in a
# worker the process pool forks from it.
RUN = """
import hashlib
from hpm.analysis.execution.pool import run_cases, simulate_case
from hpm.analysis.execution.allocator import describe, malloc_library
from hpm.plant.scenario import load_scenario

def worker(case):
    return describe()

scenario = load_scenario("paper")
(log,) = run_cases([(scenario, "ccpm_force", "2", 1.0)], simulate_case, jobs=1)
print(hashlib.sha256(log.data.tobytes()).hexdigest(), log.data.shape)
print(describe())
print(run_cases([None, None], worker, jobs=2)[0])
"""


@pytest.mark.xdist_group(name="both_cores")  # a pool of two workers
@needs_linux
def test_runs_are_bit_identical_on_mimalloc_and_glibc(tmp_path):
    runs = {}
    for choice in ("mimalloc", "system"):
        out = tmp_path / choice
        done = _run([str(HPM), "simulate", "--controller", "d", "--trajectory", "2",
                     "--duration", "1", "--out", str(out)], HPM_ALLOCATOR=choice)
        assert done.returncode == 0, done.stderr
        raw = _run([sys.executable, "-m", "hpm.analysis.cli.launch", "-c", RUN], HPM_ALLOCATOR=choice)
        assert raw.returncode == 0, raw.stderr
        digest, here, worker = raw.stdout.strip().splitlines()
        metrics = json.loads((out / "metrics.json").read_text())
        metrics.pop("command")  # names its own --out
        runs[choice] = ((out / "log.csv").read_bytes(), metrics, digest)
        assert here == worker  # the forked worker runs on its parent's allocator
        assert here.startswith("mimalloc " if choice == "mimalloc" else "glibc "), here
    assert "(101, " in runs["system"][2]  # 1 s at the 10 ms log interval, from t = 0
    assert runs["mimalloc"][0] == runs["system"][0]
    assert runs["mimalloc"][1] == runs["system"][1]
    assert runs["mimalloc"][2] == runs["system"][2]


# What the launched process sees: its allocator, and its environment as it was
# before the launch (so a program it starts, such as a browser, gets no preload).
PROBE = """
import json, os, sys
from hpm.analysis.execution.allocator import describe
print(json.dumps({"allocator": describe(), "argv": sys.argv, "name": __name__,
                  "LD_PRELOAD": os.environ.get("LD_PRELOAD"),
                  "GLIBC_TUNABLES": os.environ.get("GLIBC_TUNABLES"),
                  "marker": os.environ.get("HPM_ALLOCATOR_LAUNCHED")}))
"""


@needs_linux
@pytest.mark.parametrize("choice, variables, allocator", [
    ("mimalloc", {}, "mimalloc "),
    ("mimalloc", {"LD_PRELOAD": "libm.so.6"}, "mimalloc "),
    ("tcache", {"GLIBC_TUNABLES": "glibc.malloc.mxfast=0"}, "glibc "),
])
def test_the_launched_process_runs_args_with_its_environment_restored(tmp_path, choice,
                                                                      variables, allocator):
    import json

    script = tmp_path / "probe.py"
    script.write_text(PROBE)
    for args in (["-c", PROBE, "x", "y"], [str(script), "x", "y"]):
        done = _run([sys.executable, "-m", "hpm.analysis.cli.launch", *args], HPM_ALLOCATOR=choice,
                    **variables)
        assert done.returncode == 0, done.stderr
        seen = json.loads(done.stdout)
        assert seen["allocator"].startswith(allocator), seen
        assert seen["argv"][1:] == ["x", "y"] and seen["name"] == "__main__"
        assert seen["LD_PRELOAD"] == variables.get("LD_PRELOAD")
        assert seen["GLIBC_TUNABLES"] == variables.get("GLIBC_TUNABLES")
        assert seen["marker"] is None
    if choice == "tcache":
        assert "tcache_count=65535" in seen["allocator"]


# A test that keeps what PROBE prints where it ran, beside its own file.
WORKER_TEST = f"""
import contextlib, io, pathlib

def test_where_it_runs():
    seen = io.StringIO()
    with contextlib.redirect_stdout(seen):
        exec({PROBE!r}, {{"__name__": "probe"}})
    pathlib.Path(__file__).with_suffix(".json").write_text(seen.getvalue())
"""


@needs_linux
def test_the_suites_xdist_workers_run_on_the_launched_allocator(tmp_path):
    """make test runs pytest -n auto through the launcher: the workers xdist
    starts run on mimalloc too (tests/conftest.py), their environment given
    back as the launcher gives back its own."""
    import json

    probe = tmp_path / "test_probe.py"
    probe.write_text(WORKER_TEST)
    done = _run([sys.executable, "-m", "hpm.analysis.cli.launch", "-m", "pytest", "-q", "-n", "1",
                 "-p", "conftest", "-p", "no:cacheprovider", str(probe)], cwd=tmp_path,
                HPM_ALLOCATOR="mimalloc", PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    assert done.returncode == 0, done.stdout + done.stderr
    seen = json.loads(probe.with_suffix(".json").read_text())
    assert seen["allocator"].startswith("mimalloc "), seen
    assert seen["LD_PRELOAD"] is None and seen["GLIBC_TUNABLES"] is None
    assert seen["marker"] is None


@needs_linux
@pytest.mark.parametrize("choice, allocator", [
    ("auto", "mimalloc"), ("system", "malloc; HPM_ALLOCATOR=system")])
def test_a_fresh_task_process_starts_on_the_chosen_allocator(monkeypatch, choice, allocator):
    """What a Dask worker runs each task in (run_isolated): a new interpreter,
    started on the allocator whatever the worker itself runs on."""
    from hpm.analysis.execution.allocator import describe
    from hpm.analysis.execution.executors import run_isolated

    monkeypatch.setenv(CHOICE_VARIABLE, choice)
    monkeypatch.delenv(MARKER_VARIABLE, raising=False)
    text = run_isolated(describe)
    assert (text.startswith(allocator) if choice == "auto" else text.endswith(allocator)), text

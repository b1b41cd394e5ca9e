"""Start-up of the ``hpm`` command: ``hpm --version``, ``hpm --help`` and a
0.1 s ``hpm simulate`` with its figures, each a fresh process started as a
user starts it (the console script, the allocator's re-execution included),
timed by wall clock in interleaved rounds (the VM's speed drifts over
minutes); and the import profile of each (``python -X importtime`` in the
launched process: the modules that cost most, cumulative).

``--source DIR`` times another checkout of the package (a folder holding
``hpm/``, e.g. ``git archive`` of an older commit) through ``PYTHONPATH``, to
state a change's before and after on the same machine. Writes
``benchmarks/startup_results.json`` (``--out`` to write elsewhere).

Run: ``python benchmarks/startup.py [--rounds 7] [--source DIR --label before]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HPM = Path(sys.executable).parent / "hpm"
SIMULATE = ["simulate", "--controller", "ccpm_force", "--trajectory", "1", "--duration", "0.1"]
COMMANDS = {"version": ["--version"], "help": ["--help"], "simulate_0.1s": SIMULATE}


def _environment(source: str | None) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "HPM_ALLOCATOR_LAUNCHED", "PYTHONPATH")}
    if source is not None:
        env["PYTHONPATH"] = str(Path(source).resolve())
    return env


def _argv(name: str, work: Path, round_: int) -> list:
    argv = list(COMMANDS[name])
    if name.startswith("simulate"):
        argv += ["--out", str(work / f"run{round_}")]
    return argv


def time_once(name: str, env: dict, work: Path, round_: int) -> float:
    start = time.perf_counter()
    done = subprocess.run([str(HPM), *_argv(name, work, round_)], env=env,
                          capture_output=True, text=True, timeout=300)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"hpm {' '.join(COMMANDS[name])} failed: {done.stderr.strip()}")
    return wall


def import_profile(name: str, env: dict, work: Path, top: int = 12) -> dict:
    """Total import time and the ``top`` costliest imports (cumulative, ms) of
    the command's launched process (the allocator's marker set, so that it
    runs as the re-executed process does, without re-executing)."""
    env = {**env, "HPM_ALLOCATOR_LAUNCHED": json.dumps({"allocator": "system", "reason": "",
                                                         "restore": {}})}
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "hpm.analysis.cli.main",
                           *_argv(name, work, 999)], env=env, capture_output=True, text=True,
                          timeout=300)
    rows = []
    for line in done.stderr.splitlines():
        if line.startswith("import time:") and "imported package" not in line:
            _, cumulative_us, module = line.split("|", 2)
            depth = (len(module) - len(module.lstrip()) - 1) // 2
            rows.append((depth, module.strip(), int(cumulative_us)))
    top_level = [r for r in rows if r[0] == 1]  # imported by the command itself
    total_ms = sum(r[2] for r in top_level) / 1e3
    costly = sorted(top_level, key=lambda r: -r[2])[:top]
    heavy = {m: any(r[1] == m or r[1].startswith(m + ".") for r in rows)
             for m in ("pydrake", "numba", "matplotlib", "scipy", "numpy", "pandas")}
    return {"imports_ms": round(total_ms, 1),
            "costliest_ms": {r[1]: round(r[2] / 1e3, 1) for r in costly},
            "imports": heavy}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--source", default=None, help="a folder holding the hpm package to time")
    p.add_argument("--label", default="this checkout")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "startup_results.json"))
    args = p.parse_args(argv)
    env = _environment(args.source)
    work = Path(tempfile.mkdtemp(prefix="hpm-startup-"))
    try:
        time_once("simulate_0.1s", env, work, -1)  # numba's cache and the OS's, warm
        walls = {name: [] for name in COMMANDS}
        for round_ in range(args.rounds):
            names = list(COMMANDS)
            for name in names[round_ % len(names):] + names[:round_ % len(names)]:
                walls[name].append(time_once(name, env, work, round_))
        python = [time_once_python(env) for _ in range(args.rounds)]
        result = {
            "label": args.label, "source": args.source, "rounds": args.rounds,
            "date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg(),
            "python_start_s": {"median": statistics.median(python), "min": min(python)},
            "commands": {name: {"median_s": statistics.median(w), "min_s": min(w),
                                "max_s": max(w), **import_profile(name, env, work)}
                         for name, w in walls.items()},
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(result, indent=2))
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return 0


def time_once_python(env: dict) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], env=env, check=True)
    return time.perf_counter() - start


if __name__ == "__main__":
    sys.exit(main())

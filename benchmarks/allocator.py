"""The heap allocator's share of a run: mimalloc, glibc with a larger tcache,
and plain glibc malloc, each in its own process started the way ``hpm`` starts.

Times the plant moving open loop along trajectory 1 (``bench.py``'s moving
floor) and one closed loop (``ccpm_force`` on trajectory 1) in interleaved
rounds: every round runs each allocator once, in a rotating order, and the
ratios are taken within the round; the median over the rounds is reported
(the VM's speed drifts by tens of percent over minutes). With ``valgrind`` on
PATH it also counts instructions inside ``AdvanceTo`` with and without
mimalloc and with the larger tcache. Every process's results must be
bit-identical. Writes benchmarks/allocator.json. Run with ``make bench-allocator``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from hpm.analysis.output.files import atomic_write_text  # noqa: E402
from hpm.analysis.execution.allocator import CHOICE_VARIABLE, MARKER_VARIABLE, environment  # noqa: E402

ALLOCATORS = ("mimalloc", "tcache", "system")
CLOSED_LOOP = "ccpm_force"


def child_environment(choice: str) -> dict:
    """This environment with ``HPM_ALLOCATOR=choice`` and nothing preloaded."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "GLIBC_TUNABLES", CHOICE_VARIABLE, MARKER_VARIABLE)}
    env[CHOICE_VARIABLE] = choice
    return env


def _child(duration: float, inner: int) -> None:
    """One process's figures, as JSON on stdout: best of ``inner`` each."""
    import bench
    from hpm.analysis.execution.allocator import describe
    from hpm.analysis.run.simulation import simulate
    from hpm.plant.scenario import load_scenario

    scenario = load_scenario("paper")
    moving, error = bench.moving_plant_seconds(scenario, duration, inner, 1)
    runs = [simulate(CLOSED_LOOP, 1, scenario, duration) for _ in range(inner)]
    print(json.dumps({
        "allocator": describe(), "moving_s": moving, "moving_error_m": error.hex(),
        "closed_loop_s": min(r.timings["advance_s"] for r in runs),
        "closed_loop_sha256": hashlib.sha256(runs[0].data.tobytes()).hexdigest()}))


def timed(choice: str, duration: float, inner: int) -> dict:
    """Start a process on ``choice`` (through the launcher) and return its figures."""
    done = subprocess.run(
        [sys.executable, "-m", "hpm.analysis.cli.launch", str(Path(__file__)), "--child",
         "--duration", str(duration), "--inner", str(inner)],
        env=child_environment(choice), capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"the {choice} run failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--inner", type=int, default=2, help="runs per process, best kept")
    parser.add_argument("--count-duration", type=float, default=2.0,
                        help="simulated seconds per callgrind count (0: none)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "allocator.json"))
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.duration, args.inner)
        return 0

    rounds = []
    for r in range(args.rounds):
        order = ALLOCATORS[r % 3:] + ALLOCATORS[:r % 3]
        rounds.append({choice: timed(choice, args.duration, args.inner) for choice in order})
        print(f"round {r + 1}/{args.rounds}: " + ", ".join(
            f"{c} {rounds[-1][c]['moving_s']:.3f}/{rounds[-1][c]['closed_loop_s']:.3f} s"
            for c in ALLOCATORS), flush=True)
    every = [run for each in rounds for run in each.values()]
    for key in ("moving_error_m", "closed_loop_sha256"):
        if len({run[key] for run in every}) != 1:
            raise RuntimeError(f"results differ between allocators: {key}")
    described = {c: rounds[0][c]["allocator"] for c in ALLOCATORS}
    figures = {}
    for what in ("moving_s", "closed_loop_s"):
        best = {c: min(each[c][what] for each in rounds) for c in ALLOCATORS}
        figures[what] = {
            "best_s": best,
            "each_s": {c: [each[c][what] for each in rounds] for c in ALLOCATORS},
            "median_ratio_to_system": {c: float(np.median([each[c][what] / each["system"][what]
                                                           for each in rounds]))
                                       for c in ALLOCATORS if c != "system"},
            "best_ratio_to_system": {c: best[c] / best["system"] for c in ALLOCATORS
                                     if c != "system"},
        }
    counts = {}
    if args.count_duration > 0 and shutil.which("valgrind"):
        import instructions

        jobs = [(what, choice) for what in ("moving", CLOSED_LOOP) for choice in ALLOCATORS]
        with ThreadPoolExecutor(max_workers=2) as pool:
            found = pool.map(lambda job: instructions.count(
                job[0], args.count_duration, env=environment(child_environment(job[1]))[0]), jobs)
            for (what, choice), n in zip(jobs, found):
                counts.setdefault(what, {})[choice] = n
        for what in counts:
            counts[what]["ratio_to_system"] = {c: counts[what][c] / counts[what]["system"]
                                               for c in ALLOCATORS if c != "system"}
    results = {"duration_s": args.duration, "rounds": args.rounds, "inner": args.inner,
               "closed_loop": f"{CLOSED_LOOP}/1", "allocators": described,
               "bit_identical": True, "figures": figures,
               "instructions": {"duration_s": args.count_duration, **counts} if counts else None,
               "date": time.strftime("%Y-%m-%d")}
    atomic_write_text(args.out, json.dumps(results, indent=2))
    print(f"{args.duration:g} s simulated, {args.rounds} interleaved rounds, best of "
          f"{args.inner} per process; ratio to glibc malloc: median of the rounds (best/best)")
    for what, label in (("moving_s", "plant moving, trajectory 1"),
                        ("closed_loop_s", f"{CLOSED_LOOP} on trajectory 1")):
        f = figures[what]
        print(f"  {label}:")
        for c in ALLOCATORS:
            ratio = ("" if c == "system" else f"  {f['median_ratio_to_system'][c]:.3f}x "
                     f"({f['best_ratio_to_system'][c]:.3f}x)")
            print(f"    {described[c]:58s} {f['best_s'][c]:7.3f} s{ratio}")
    for what, n in counts.items():
        print(f"  instructions inside AdvanceTo, {what}, {args.count_duration:g} s: glibc "
              f"{n['system'] / 1e9:.3f} G; " + ", ".join(
                  f"{c} {n[c] / 1e9:.3f} G ({n['ratio_to_system'][c]:.3f}x)"
                  for c in ALLOCATORS if c != "system"))
    print("results bit-identical on every allocator")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

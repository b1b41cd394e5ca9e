"""Instructions executed per run, counted by valgrind's callgrind.

Wall time on a shared VM drifts by tens of percent between runs; the count
of instructions executed inside ``Simulator.AdvanceTo`` does not. This
script counts them for the floors of ``bench.py`` (at rest, drifting, and
moving along each trajectory) and for each closed loop on each trajectory
(``--trajectories``, default 1 and 2), and writes
benchmarks/instructions.json. Needs
``valgrind`` (Debian package; ``make bench-instructions``). Counts run on
the allocator ``hpm`` starts on (``HPM_ALLOCATOR`` chooses). Each count runs
the simulation about 50 times slower than native, two at a time.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hpm.analysis.output.files import atomic_write_text  # noqa: E402
from hpm.analysis.execution.allocator import environment  # noqa: E402
from hpm.diagrams.variants import CONTROLLERS  # noqa: E402
from hpm.plant.scenario import load_scenario  # noqa: E402

# Counts only inside AdvanceTo: building, the guard's checks between
# chunks and the log's post-processing are left out.
TOGGLE = "--toggle-collect=drake::systems::Simulator<double>::AdvanceTo(double const&)"

RUN = """
import sys
sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r})
from hpm.plant.scenario import load_scenario
from hpm.systems.motions import resolve_path
scenario = load_scenario({scenario!r})
what, duration = {what!r}, {duration!r}
trajectory = resolve_path({trajectory!r}, scenario)
if what == "rest":
    import bench; bench.bare_plant_seconds(scenario, duration, 1)
elif what == "drifting":
    import bench; bench.bare_plant_seconds(scenario, duration, 1, drift=True)
elif what == "moving":
    import bench; bench.moving_plant_seconds(scenario, duration, 1, trajectory)
else:
    from hpm.analysis.run.simulation import simulate; simulate(what, trajectory, scenario, duration)
"""


def count(what: str, duration: float, env: dict | None = None, trajectory=1,
          scenario: str = "paper") -> int:
    """Instructions callgrind counts inside AdvanceTo for one run of ``what``
    (a floor or a controller; ``trajectory`` for the moving floor and the
    closed loops), in ``env`` (default: this one, on the allocator ``hpm`` would start on;
    valgrind follows no exec, so its client gets that environment directly)."""
    env = environment()[0] if env is None else env
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "run.py"
        script.write_text(RUN.format(root=str(ROOT), bench=str(ROOT / "benchmarks"), what=what,
                                     duration=duration, trajectory=trajectory,
                                     scenario=scenario))
        done = subprocess.run(
            ["valgrind", "--tool=callgrind", "--collect-atstart=no", TOGGLE,
             f"--callgrind-out-file={tmp}/out", sys.executable, str(script)],
            capture_output=True, text=True, check=False, env=env)
        found = re.search(r"Collected\s*:\s*(\d+)", done.stderr)
        if done.returncode != 0 or found is None:
            raise RuntimeError(f"callgrind run of {what!r} failed:\n{done.stderr[-2000:]}")
        return int(found.group(1))


def _hexapod(args) -> int:
    """Any other rig: the bare plant moving along each motion and each closed
    loop on it; the counts per plant step beside the paper rig's."""
    steps = args.duration / load_scenario(args.scenario).simulation.time_step_s
    runs = [(name, t) for t in args.trajectories for name in ("moving", *CONTROLLERS)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        found = list(pool.map(lambda run: count(run[0], args.duration, trajectory=run[1],
                                                scenario=args.scenario), runs))
    counts = {f"{name}/{t}": n for (name, t), n in zip(runs, found)}
    results = {"scenario": args.scenario, "duration_s": args.duration, "plant_steps": steps,
               "trajectories": args.trajectories, "instructions": counts,
               "per_plant_step": {k: n / steps for k, n in counts.items()},
               "ratio_to_moving": {f"{c}/{t}": counts[f"{c}/{t}"] / counts[f"moving/{t}"]
                                   for t in args.trajectories for c in CONTROLLERS}}
    atomic_write_text(args.out, json.dumps(results, indent=2))
    print(f"{args.scenario}: instructions inside AdvanceTo, {args.duration:g} s simulated "
          f"({steps:.0f} plant steps):")
    for key, n in counts.items():
        ratio = results["ratio_to_moving"].get(key)
        print(f"  {key:22s} {n / 1e9:7.3f} G  {n / steps / 1e3:8.1f} k per step"
              + (f"  {ratio:.3f}x moving" if ratio else ""))
    print(f"wrote {args.out}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--trajectories", nargs="+", default=None,
                        help="1 and 2 on the paper's rig (default); motions on another")
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None:
        print("valgrind is not installed (apt-get install valgrind)", file=sys.stderr)
        return 2
    if args.scenario != "paper":
        args.trajectories = args.trajectories or ["heave"]
        args.out = args.out or str(ROOT / "benchmarks" / f"instructions_{args.scenario}.json")
        return _hexapod(args)
    args.trajectories = [int(t) for t in (args.trajectories or [1, 2])]
    args.out = args.out or str(ROOT / "benchmarks" / "instructions.json")
    runs = [("rest", 1), ("drifting", 1)] + [(name, t) for t in args.trajectories
                                             for name in ("moving", *CONTROLLERS)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        found = list(pool.map(lambda run: count(run[0], args.duration, trajectory=run[1]), runs))
    counts = {f"{name}/{t}" if name not in ("rest", "drifting") else name: n
              for (name, t), n in zip(runs, found)}
    steps = args.duration / load_scenario("paper").simulation.time_step_s
    results = {"duration_s": args.duration, "trajectories": args.trajectories,
               "plant_steps": steps, "per_plant_step": {k: n / steps for k, n in counts.items()}}
    for t in args.trajectories:
        loops = {c: counts[f"{c}/{t}"] for c in CONTROLLERS}
        moving = counts[f"moving/{t}"]
        # Trajectory 1 under the keys of the counts before trajectory 2 was added.
        key = "" if t == 1 else f"trajectory_{t}_"
        results[f"{key}instructions"] = (
            {"rest": counts["rest"], "drifting": counts["drifting"], "moving": moving, **loops}
            if t == 1 else {"moving": moving, **loops})
        results[f"{key}ratio_to_moving"] = {c: n / moving for c, n in loops.items()}
        results[f"{key}ratio_to_rest"] = {c: n / counts["rest"] for c, n in loops.items()}
        results[f"{key}ratio_to_drifting"] = {c: n / counts["drifting"] for c, n in loops.items()}
    atomic_write_text(args.out, json.dumps(results, indent=2))
    print(f"instructions inside AdvanceTo, {args.duration:g} s simulated:")
    for name in ("rest", "drifting"):
        print(f"  {name:19s} {counts[name] / 1e9:7.3f} G")
    for t in args.trajectories:
        moving = counts[f"moving/{t}"]
        print(f"  {f'moving/{t}':19s} {moving / 1e9:7.3f} G")
        for c in CONTROLLERS:
            n = counts[f"{c}/{t}"]
            print(f"  {f'{c}/{t}':19s} {n / 1e9:7.3f} G  {n / moving:.3f}x moving, "
                  f"{n / counts['drifting']:.3f}x drifting, {n / counts['rest']:.3f}x rest")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

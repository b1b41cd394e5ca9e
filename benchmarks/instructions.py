"""Instructions executed per run, counted by valgrind's callgrind.

Wall time on a shared VM drifts by tens of percent between runs; the count
of instructions executed inside ``Simulator.AdvanceTo`` does not. This
script counts them for the two floors of ``bench.py`` and for each closed
loop on trajectory 1, and writes benchmarks/instructions.json. Needs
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

from hpm.analysis.io import atomic_write_text  # noqa: E402
from hpm.analysis.launch import environment  # noqa: E402
from hpm.diagrams.variants import CONTROLLERS  # noqa: E402

# Counts only inside AdvanceTo: building, the guard's checks between
# chunks and the log's post-processing are left out.
TOGGLE = "--toggle-collect=drake::systems::Simulator<double>::AdvanceTo(double const&)"

RUN = """
import sys
sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r})
from hpm.plant.scenario import load_scenario
scenario = load_scenario("paper")
what, duration = {what!r}, {duration!r}
if what == "rest":
    import bench; bench.bare_plant_seconds(scenario, duration, 1)
elif what == "drifting":
    import bench; bench.bare_plant_seconds(scenario, duration, 1, drift=True)
elif what == "moving":
    import bench; bench.moving_plant_seconds(scenario, duration, 1, 1)
else:
    from hpm.analysis.simulate import simulate; simulate(what, 1, scenario, duration)
"""


def count(what: str, duration: float, env: dict | None = None) -> int:
    """Instructions callgrind counts inside AdvanceTo for one run of ``what``,
    in ``env`` (default: this one, on the allocator ``hpm`` would start on;
    valgrind follows no exec, so its client gets that environment directly)."""
    env = environment()[0] if env is None else env
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "run.py"
        script.write_text(RUN.format(root=str(ROOT), bench=str(ROOT / "benchmarks"), what=what,
                                     duration=duration))
        done = subprocess.run(
            ["valgrind", "--tool=callgrind", "--collect-atstart=no", TOGGLE,
             f"--callgrind-out-file={tmp}/out", sys.executable, str(script)],
            capture_output=True, text=True, check=False, env=env)
        found = re.search(r"Collected\s*:\s*(\d+)", done.stderr)
        if done.returncode != 0 or found is None:
            raise RuntimeError(f"callgrind run of {what!r} failed:\n{done.stderr[-2000:]}")
        return int(found.group(1))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "instructions.json"))
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None:
        print("valgrind is not installed (apt-get install valgrind)", file=sys.stderr)
        return 2
    names = ["rest", "drifting", "moving", *CONTROLLERS]
    with ThreadPoolExecutor(max_workers=2) as pool:
        counts = dict(zip(names, pool.map(lambda w: count(w, args.duration), names)))
    moving = counts["moving"]
    results = {"duration_s": args.duration, "trajectory": 1, "instructions": counts,
               "ratio_to_moving": {c: counts[c] / moving for c in CONTROLLERS},
               "ratio_to_rest": {c: counts[c] / counts["rest"] for c in CONTROLLERS},
               "ratio_to_drifting": {c: counts[c] / counts["drifting"] for c in CONTROLLERS}}
    atomic_write_text(args.out, json.dumps(results, indent=2))
    print(f"instructions inside AdvanceTo, {args.duration:g} s simulated, trajectory 1:")
    for name in names:
        extra = (f"  {counts[name] / moving:.3f}x moving, "
                 f"{counts[name] / counts['drifting']:.3f}x drifting, "
                 f"{counts[name] / counts['rest']:.3f}x rest" if name in CONTROLLERS else "")
        print(f"  {name:16s} {counts[name] / 1e9:7.3f} G{extra}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

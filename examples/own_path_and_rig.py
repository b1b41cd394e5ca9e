"""Your own path and rig: a waypoint trajectory, a rig with seal friction and
a slower valve, both controllers with computed force, the results in a folder.

Run: ``python examples/own_path_and_rig.py OUT_DIR`` (about 10 s).
"""

import sys
from pathlib import Path

from hpm.analysis.run import run_metrics, simulate, write_run
from hpm.plant import load_scenario, with_changes
from hpm.systems import WaypointTrajectory


def main(out: Path) -> dict:
    # A lift with a tilt and back, from rest to rest: z [m], alpha, beta [rad].
    path = WaypointTrajectory([0.0, 1.5, 3.0], [[0.60, 0.00, 0.00], [0.66, 0.06, -0.04],
                                               [0.62, 0.00, 0.00]], name="lift_and_tilt")
    paper = load_scenario("paper")
    # Checked as a scenario file is: a value out of range stops here, naming it.
    mine = with_changes(paper, {"name": "my_rig", "rig.friction.coulomb_N": 10.0,
                                "rig.friction.viscous_N_s_per_m": 40.0,
                                "rig.valve.bandwidth_hz": 40.0})
    results = {}
    for controller in ("velocity_force", "ccpm_force"):
        log = simulate(controller, path, mine, 3.0)
        write_run(log, out / controller)
        results[controller] = run_metrics(log)
        print(f"{controller:15s} IAE {[round(v, 3) for v in results[controller]['iae_mm_s']]} "
              f"mm s, contour IAE {results[controller]['contour_iae_mm_s']:.3f} mm s")
    return results


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "my_rig_runs"))

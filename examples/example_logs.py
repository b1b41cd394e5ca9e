"""Write the example logs, targets/example_logs.yaml and targets/logs/*.csv,
from the synthetic rig targets/logs/synthetic_rig.yaml describes.

    python -m hpm.analysis.cli.launch examples/example_logs.py [--out DIR]

Then fit them (docs/fitting.md; on the MultibodyPlant an evaluation takes about
2.7 s on 2 cores, and `benchmarks/fit_logs.py` fits the same logs on the reduced plant,
budget 600 and 100 members, in 5.8 min):

    hpm fit --targets example_logs --candidates candidates_logs --fit-on a --out fit_logs
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from hpm.analysis.execution.executors import ProcessExecutor
from hpm.analysis.fit.candidates import load_candidates
from hpm.analysis.fit.reading import TARGETS_DIR
from hpm.analysis.fit.synthetic import write_synthetic_logs
from hpm.plant.files import Tagged

RECIPE = TARGETS_DIR / "logs" / "synthetic_rig.yaml"


def recipe(path: Path = RECIPE) -> dict:
    """The synthetic rig: its candidates file, values, runs and noise."""
    doc = yaml.safe_load(path.read_text())
    doc["runs"] = [(str(c), int(t)) for c, t in doc["runs"]]
    return doc


def write(out: Path, executor, r: dict | None = None, *, ensemble: int = 300,
          candidates=None) -> Path:
    """The logs and their targets file into ``out`` (``example_logs.yaml``)."""
    r = r or recipe()
    candidates = candidates or load_candidates(TARGETS_DIR / r["candidates"])
    return write_synthetic_logs(
        candidates, r["truth"], r["runs"], r["duration_s"], r["noise_mm"], out,
        executor=executor, seed=r["seed"], name="example_logs", ensemble=ensemble,
        truth_set={"simulation.plant": Tagged(r["plant"], {})}, targets_file="example_logs.yaml",
        description="Logs of a synthetic rig (targets/logs/synthetic_rig.yaml): the paper's "
                    "with eight constants moved, velocity control (a) and computed force (b) "
                    "on trajectories 1 and 2 for 10 s, stroke noise 0.05 mm in the loop.")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=TARGETS_DIR)
    args = parser.parse_args(argv)
    pool = ProcessExecutor(2)
    try:
        print(write(args.out, pool))
    finally:
        pool.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

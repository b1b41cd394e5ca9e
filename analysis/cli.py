"""The ``hpm`` command line: a thin layer over :mod:`analysis`."""

from __future__ import annotations

import argparse
import sys

from plant.scenario import ScenarioError
from plant.kinematics import KinematicsError
from systems.trajectories import TrajectoryError

__all__ = ["main", "build_parser"]


class UsageError(ValueError):
    """A command-line argument that cannot be used."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hpm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("workspace", help="desired strokes, margins and holding forces of the "
                                          "paper's trajectories")
    p.add_argument("--scenario", default=None, help="scenario YAML (default scenarios/paper.yaml)")
    p.add_argument("--out", default="results", help="output folder")
    p.set_defaults(run=_cmd_workspace)

    p = sub.add_parser("reproduce", help="the paper reproduction")
    p.add_argument("--scenario", default=None, action="append",
                   help="scenario YAML; may be repeated")
    p.add_argument("--out", default="results", help="output folder")
    p.set_defaults(run=_cmd_reproduce)
    return parser


def _cmd_workspace(args) -> int:
    from analysis.workspace import write_workspace_report

    path = write_workspace_report(args.scenario, args.out)
    print(f"wrote {path}")
    return 0


def _cmd_reproduce(args) -> int:
    from analysis.workspace import write_workspace_report

    for scenario in args.scenario or [None]:
        print(f"wrote {write_workspace_report(scenario, args.out)}")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (ScenarioError, KinematicsError, TrajectoryError, UsageError) as err:
        print(f"hpm {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""`workbench serve`: the browser workbench (viser) on http://127.0.0.1:8080.

``--scene`` takes any PROBLEM: a scene TOML, a MoveIt scene YAML, or ``PATH#FAMILY/INDEX`` of a MotionBenchMaker
file; the page opens others (a text field, a family/index picker, uploads)."""

from __future__ import annotations

import argparse

from workbench.commands import _robot_files
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", metavar="PROBLEM", default=None,
                        help="scene to open: a file (name in scenes/ or a path), or PATH#FAMILY/INDEX for a "
                             "MotionBenchMaker problem (default: scenes/paper_insertion.toml, else u_trap.toml)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1; anything else is reachable from the network)")
    parser.add_argument("--port", type=int, default=8080,
                        help="port (default 8080; when it is busy the next free one is used and printed)")
    parser.add_argument("--speed", type=float, default=None, metavar="STEPS_PER_S",
                        help="planner steps per second while planning (default 8: slow enough to follow by eye; "
                             "the page's speed slider changes it)")
    parser.add_argument("--redraw-hz", type=float, default=None, metavar="HZ",
                        help="page updates per second while a plan runs (default 1: a page rendered without a GPU "
                             "stays responsive; 10-30 is smooth on a machine with one)")
    parser.add_argument("--export-dir", default="exports", metavar="DIR",
                        help="where Export, Save scene and uploads write files (default ./exports)")
    _robot_files.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from workbench.gui import serve

    if args.redraw_hz is not None and not 0.1 <= args.redraw_hz <= 60.0:
        print(f"workbench serve: error: --redraw-hz: must be between 0.1 and 60 (got {args.redraw_hz:g})",
              file=sys.stderr)
        return 2
    serve(scene=args.scene, host=args.host, port=args.port, export_dir=args.export_dir, speed=args.speed,
          redraw_hz=args.redraw_hz, robot_files=_robot_files.from_args(args))
    return 0

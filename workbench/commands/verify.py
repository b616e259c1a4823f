"""`workbench verify FILE.json`: re-check an exported trajectory densely and independently: the motion a ROS
joint_trajectory_controller executes from its points (quintic per interval) and the straight segments.

Exit status: 0 verified, 3 rejected (a collision or a limit violation on either curve), 2 not a readable
trajectory file or a bad option."""

from __future__ import annotations

import argparse
import math

from workbench.errors import EXIT_FAILED, EXIT_OK, WorkbenchError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a trajectory JSON written by `workbench plan --out` or the workbench's Export")
    parser.add_argument("--resolution", type=float, default=None, metavar="METRES",
                        help="largest displacement of any robot point between two checks (default: the "
                             "verifier's, 0.01 m)")


def run(args: argparse.Namespace) -> int:
    from workbench.trajectory.verify import DEFAULT_RESOLUTION_M, verify_file

    if args.resolution is None:
        args.resolution = DEFAULT_RESOLUTION_M
    if not (math.isfinite(args.resolution) and 0 < args.resolution <= 1.0):
        raise WorkbenchError(f"--resolution: must be a positive number of metres, at most 1 (got {args.resolution!r})")

    result = verify_file(args.file, resolution_m=args.resolution)
    print(f"{args.file}: {result.summary()}")
    return EXIT_OK if result.ok else EXIT_FAILED

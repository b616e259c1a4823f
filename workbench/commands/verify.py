"""`workbench verify FILE.json`: re-check an exported trajectory densely and independently."""

from __future__ import annotations

import argparse

from workbench.trajectory.verify import DEFAULT_RESOLUTION_M, verify_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a trajectory JSON written by `workbench plan --out` or the workbench's Export")
    parser.add_argument("--resolution", type=float, default=DEFAULT_RESOLUTION_M, metavar="METRES",
                        help="largest displacement of any robot point between two checks (default 0.01 m)")


def run(args: argparse.Namespace) -> int:
    result = verify_file(args.file, resolution_m=args.resolution)
    print(f"{args.file}: {result.summary()}")
    return 0 if result.ok else 1

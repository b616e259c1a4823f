"""``--urdf``, ``--srdf`` and ``--package-dir``: the robot of MoveIt problems whose arm is not a known one, the
same options on check, plan, bench and serve."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("robot of MoveIt problems (an arm that is not a known one)")
    group.add_argument("--urdf", metavar="FILE", default=None,
                       help="the arm's URDF; the request's group_name is read from --srdf")
    group.add_argument("--srdf", metavar="FILE", default=None,
                       help="the arm's SRDF: its planning groups and disabled collision pairs")
    group.add_argument("--package-dir", metavar="DIR", action="append", default=[], dest="package_dirs",
                       help="a folder where package://NAME/... mesh paths resolve (repeatable; the URDF's folder "
                            "and its parent are searched too)")


def from_args(args: argparse.Namespace):
    from workbench.scene.model import RobotFiles

    files = RobotFiles(urdf=getattr(args, "urdf", None), srdf=getattr(args, "srdf", None),
                       package_dirs=tuple(getattr(args, "package_dirs", None) or ()))
    return files if files else None

"""`workbench verify` (not implemented yet)."""

from __future__ import annotations

import argparse

from workbench.errors import WorkbenchError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rest", nargs="*")


def run(args: argparse.Namespace) -> int:
    raise WorkbenchError("verify is not implemented yet")

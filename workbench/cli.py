"""The ``workbench`` command: serve, check, plan, verify, bench, unpack, cloud.

Exit status, the same meaning for every command (``workbench.errors.EXIT_CODES``): 0 ok, 1 invalid problem
(start or goal in collision, outside joint limits, unreachable by IK), 2 bad input (malformed file, unknown
robot, bad parameter or option; argparse's usage errors too), 3 a valid problem without a verified result
(planning failed, trajectory rejected), 130 interrupted (141: stdout closed early, as a shell reports SIGPIPE). Every error is one line on stderr, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from workbench.errors import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, WorkbenchError

# subcommand -> module in workbench.commands with ``add_arguments(parser)`` and ``run(args) -> int``
COMMANDS = {
    "serve": "Start the browser workbench (viser) on http://localhost:8080.",
    "check": "Load a problem and summarise robot, obstacles, start and goal validity.",
    "plan": "Plan a problem with one method and print (or write) the result.",
    "verify": "Densely re-check an exported trajectory JSON; non-zero exit on any collision or violation.",
    "bench": "Benchmark methods over many problems (CSV, JSON, Markdown, plots).",
    "unpack": "Unpack a MotionBenchMaker problem archive (problems.tar.bz2) into one folder per family.",
    "cloud": "Write a problem's cloud form: its obstacles' surfaces sampled into one point cloud (cloud.npy, scene.toml).",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="workbench", description=__doc__.splitlines()[0],
                                     epilog="exit status: 0 ok, 1 invalid problem (start or goal), 2 bad input, "
                                            "3 planning failed or trajectory rejected, 130 interrupted")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        module = importlib.import_module(f"workbench.commands.{name}")
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._module.run(args) or 0)
    except WorkbenchError as exc:
        print(f"workbench {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"workbench {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # stdout closed early (| head): no traceback, the status a shell gives SIGPIPE
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())

"""The ``workbench`` command: serve, check, plan, verify, bench.

Every user error (a ``WorkbenchError``) is printed as one line on stderr with exit status 2, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from workbench.errors import WorkbenchError

# subcommand -> module in workbench.commands with ``add_arguments(parser)`` and ``run(args) -> int``
COMMANDS = {
    "serve": "Start the browser workbench (viser) on http://localhost:8080.",
    "check": "Load a problem and summarise robot, obstacles, start and goal validity.",
    "plan": "Plan a problem with one method and print (or write) the result.",
    "verify": "Densely re-check an exported trajectory JSON; non-zero exit on any collision or violation.",
    "bench": "Benchmark methods over many problems (CSV, JSON, Markdown, plots).",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="workbench", description=__doc__.splitlines()[0])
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
        return 130


if __name__ == "__main__":
    sys.exit(main())

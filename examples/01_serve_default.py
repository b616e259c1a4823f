"""Serve the browser workbench on the default scene, as `workbench serve` does.

    .venv/bin/python examples/01_serve_default.py [--port 8080] [--scene u_trap.toml]

Open the printed URL, press Plan, drag the start/goal gizmos, move the parameter sliders while it plans.
Ctrl-C stops the server.
"""

from __future__ import annotations

import argparse

from workbench.gui import serve


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default=None, help="PROBLEM (default: paper_insertion.toml, else u_trap.toml)")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument("--export-dir", default="exports")
    args = parser.parse_args()
    try:
        serve(scene=args.scene, host="127.0.0.1", port=args.port, export_dir=args.export_dir)
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()

"""The browser workbench (viser): ``serve`` for the command line, ``Workbench`` for scripts and tests.

``Workbench(scene=..., host=..., port=..., export_dir=...)`` serves the page; ``start()`` returns once the scene is
loaded and the page is usable. The planner runs in a background thread that owns the World; the page only shows
what it publishes. See ``workbench/gui/_app.py`` for the threading rules.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from workbench.gui._app import Workbench, default_scene, scene_files

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")

__all__ = ["Workbench", "serve", "default_scene", "scene_files", "LOOPBACK_HOSTS"]


def serve(*, scene: str | None, host: str, port: int, export_dir: str | Path = "exports",
          speed: float | None = None, redraw_hz: float | None = None, robot_files: Any = None) -> None:
    """Serve the workbench until interrupted (Ctrl-C). Prints which port is used and the URL once usable."""
    if host not in LOOPBACK_HOSTS:
        print(f"workbench serve: warning: listening on {host}: anyone who can reach this address can drive the "
              f"planner and write files under {export_dir} (there is no authentication)", file=sys.stderr)
    wb = Workbench(scene=scene, host=host, port=port, export_dir=export_dir, robot_files=robot_files,
                   **({"speed": float(speed)} if speed is not None else {}),
                   **({"max_render_hz": float(redraw_hz)} if redraw_hz is not None else {}))
    wb.start()
    try:
        if wb.port != port:
            print(f"workbench serve: port {port} is busy, using port {wb.port} instead")
        assert wb.planner is not None
        print(f"workbench serve: scene {wb.planner.spec}, exports go to {Path(export_dir).resolve()}")
        print(f"workbench serve: ready at {wb.url}", flush=True)
        while True:
            time.sleep(3600)
    finally:
        wb.stop()

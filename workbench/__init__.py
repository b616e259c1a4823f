"""Planning workbench: a local, constraint-based manipulator path planner with a live browser GUI.

The planner follows "A local-based method for manipulators path planning, using sub-goals resulting
from a local graph" (Faverjon's constraints method + facet-switch displacement + zig-zag detection +
local A* graph). For Python: ``workbench.load_problem(PROBLEM)`` and ``workbench.plan(PROBLEM, method=..., **params)``
(``workbench.api``); ``README.md`` for the command line. Importing ``workbench`` loads nothing else: the front
door's functions are imported on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
__all__ = ["load_problem", "plan", "__version__"]

if TYPE_CHECKING:
    from workbench.api import load_problem, plan


def __getattr__(name: str) -> Any:
    if name in ("load_problem", "plan"):
        from workbench import api

        return getattr(api, name)
    raise AttributeError(f"module 'workbench' has no attribute {name!r}")

"""Planning workbench: a local, constraint-based manipulator path planner with a live browser GUI.

The planner follows "A local-based method for manipulators path planning, using sub-goals resulting
from a local graph" (Faverjon's constraints method + facet-switch displacement + zig-zag detection +
local A* graph). See ``workbench.planner`` for the stepper and ``README.md`` for the command line.
"""

__version__ = "0.1.0"

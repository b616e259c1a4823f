"""The drivers of the local step, and ``make_stepper``: a method name -> its stepper.

A driver is what a method's parts run in: ``stepper``, the paper's loop (``Stepper``: the local step, the
zig-zag detector, the unblocking's sub-goals), or ``tree``, escape's bidirectional tree whose edges are runs of
the same local step (``EscapeStepper``). A method names its driver through its unblocking (``methods.py``).
"""

from __future__ import annotations

import numpy as np

from workbench.planner._surface import PlanStepper
from workbench.planner.methods import spec


def make_stepper(world, q_start: np.ndarray, q_goal: np.ndarray, *, params, method: str = "full") -> PlanStepper:
    """A stepper for ``method``: ``step()`` -> Snapshot, ``run()``, ``path``, ``snapshot``, ``set_params``..."""
    if spec(method).unblocking == "tree":
        from workbench.planner.escape import EscapeStepper

        return EscapeStepper(world, q_start, q_goal, params=params, method=method)
    from workbench.planner.stepper import Stepper

    return Stepper(world, q_start, q_goal, params=params, method=method)

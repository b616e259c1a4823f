"""``escape`` (beyond the paper): the constraints method as the steering function of a bidirectional tree.

See docs/escape.md and ``stepper.py``."""

from workbench.planner.escape.config import EscapeParams
from workbench.planner.escape.stepper import EscapeStepper

__all__ = ["EscapeParams", "EscapeStepper"]

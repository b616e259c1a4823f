"""A start or goal configuration as the planner thread holds it: its joints and whether it is valid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GHOSTS = ("start", "goal")


@dataclass
class Ghost:
    q: np.ndarray  # rad
    valid: bool = True
    message: str = ""  # why not valid, or its clearance

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
SCENES = ROOT / "scenes"


READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]  # rad, the Panda's ready posture


def colliding_start_toml(goal: list[float] | None = None) -> str:
    """A scene whose start is in collision: a crate around the Panda's shoulder (z = 0.333 m does not move
    with q)."""
    return f"""
format = 1
name = "shoulder-in-a-box"

[[obstacles]]
name = "crate"
shape = "box"
size = [0.3, 0.3, 0.2]
position = [0.0, 0.0, 0.333]

[start]
joints = {READY}

[goal]
joints = {goal if goal is not None else READY}
"""


@pytest.fixture(scope="session")
def panda():
    from workbench.robot import load_robot

    return load_robot("panda")


def pytest_report_header(config):
    return f"workbench root: {ROOT} (python {sys.version.split()[0]})"

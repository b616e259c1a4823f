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


def random_boxes(rng, n: int = 6) -> tuple:
    """``n`` boxes of 5-30 cm at random poses in front of the Panda (obstacles ``b0`` ... for kernel tests)."""
    import pinocchio as pin

    from workbench.scene.model import Obstacle, Pose, Shape

    return tuple(
        Obstacle(f"b{i}", Shape("box", size=tuple(rng.uniform(0.05, 0.3, 3))),
                 Pose(tuple(rng.uniform([0.2, -0.5, 0.0], [0.7, 0.5, 0.8])),
                      tuple(pin.Quaternion(pin.exp3(rng.normal(size=3))).coeffs())))
        for i in range(n))


@pytest.fixture(scope="session")
def panda():
    from workbench.model.robot import load_robot

    return load_robot("panda")


def pytest_report_header(config):
    return f"workbench root: {ROOT} (python {sys.version.split()[0]})"

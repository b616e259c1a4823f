"""The page opens MoveIt problems of an arm that is not a known one with serve's --urdf / --srdf: the first
problem, and one typed into the page later (a family folder and an index). Server side only, no browser."""

from __future__ import annotations

import time
from pathlib import Path

from browser_support import free_port

from workbench.gui._commands import LoadScene
from workbench.scene.model import RobotFiles

ARM = Path(__file__).resolve().parents[1] / "assets" / "robots" / "demo_arm"
FAMILY = ARM / "moveit" / "wall_demo_arm"


def test_the_page_loads_own_arm_problems_with_the_serve_options(tmp_path: Path) -> None:
    from workbench.gui import Workbench

    files = RobotFiles(urdf=str(ARM / "demo_arm.urdf"), srdf=str(ARM / "demo_arm.srdf"))
    wb = Workbench(scene=str(FAMILY / "scene0001.yaml"), host="127.0.0.1", port=free_port(), export_dir=tmp_path,
                   story=False, robot_files=files)
    wb.start()
    try:
        assert wb.planner.problem.world.robot.joint_names == ("yaw", "shoulder", "elbow", "wrist")
        wb.planner.post(LoadScene(spec=f"{FAMILY}#1"))
        deadline = time.monotonic() + 60.0
        while wb.planner.spec != f"{FAMILY}#1" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert wb.planner.spec == f"{FAMILY}#1", wb.messages[-3:]
        assert wb.planner.problem.scene.name == "wall_demo_arm#1"
        assert wb.planner.problem.world.robot.ee_frame == "tool"
    finally:
        wb.stop()

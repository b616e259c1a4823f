"""The optional VAMP peer: a clear error when it is asked for and not installed, and its obstacle orientation
convention (fixed-axis x, y, z, as MotionBenchMaker writes it for VAMP)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from workbench.bench import vamp_peer
from workbench.cli import main
from workbench.scene.mbm import quat_from_rpy

U_TRAP = str(Path(__file__).resolve().parents[1] / "scenes" / "u_trap.toml")


def test_asking_for_vamp_without_it_is_one_line_and_exit_2(monkeypatch, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(vamp_peer, "available", lambda: False)
    out = tmp_path / "bench"
    assert main(["bench", U_TRAP, "--methods", "escape,vamp", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "VAMP is not installed" in err and "docs/benchmarks.md" in err and len(err.splitlines()) == 1
    assert not out.exists()  # nothing run, nothing written


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-1.2, 0.7, -2.9), (3.0, 0.1, 0.4)])
def test_cuboid_angles_are_the_fixed_axis_xyz_of_the_pose(rpy) -> None:
    quat = quat_from_rpy(rpy)
    back = quat_from_rpy(vamp_peer._euler_xyz(quat))
    assert min(np.linalg.norm(np.subtract(back, quat)), np.linalg.norm(np.add(back, quat))) < 1e-9

"""The exported file travels: verify works on a copy whose original paths are gone, and the reading snippet of
docs/trajectory-format.md (pinocchio + coal only) runs as written."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, SCENES
from workbench.cli import main
from workbench.trajectory.verify import verify_document, verify_file

DOC = ROOT / "docs" / "trajectory-format.md"


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("portable") / "u_trap.json"
    assert main(["plan", str(SCENES / "u_trap.toml"), "--out", str(out)]) == 0
    return out


def _relocated(doc: dict, tmp_path: Path) -> dict:
    """The document as on a machine where none of the writer's paths exist."""
    doc = json.loads(json.dumps(doc))
    gone = tmp_path / "gone-venv"
    doc["robot"]["urdf"] = str(gone / "panda.urdf")
    doc["robot"]["package_dirs"] = [str(gone / "robots"), str(gone)]
    for o in doc["obstacles"]:
        if "mesh" in o:
            o["mesh"] = str(gone / "mesh.stl")
    return doc


def test_the_robot_is_named_and_embedded(exported: Path) -> None:
    r = json.loads(exported.read_text())["robot"]
    assert r["example_robot_data"] == {
        "name": "panda", "example_robot_data_version": metadata.version("example-robot-data"),
        "example_robot_data_loaders_version": metadata.version("example-robot-data-loaders")}
    assert "<robot" in r["urdf_text"] and 'type="continuous"' not in r["urdf_text"]
    assert r["srdf_text"] and "disable_collisions" in r["srdf_text"]
    from workbench.model.robot import load_robot

    robot = load_robot("panda")
    assert [g["name"] for g in r["collision"]] == [g.name for g in robot.collision_model.geometryObjects]
    hull = next(g for g in r["collision"] if g["name"] == "panda_link5_0")
    planned = next(g for g in robot.collision_model.geometryObjects if g.name == "panda_link5_0")
    assert hull["shape"] == "convex" and hull["parent_joint"] == "panda_joint5"
    assert np.array_equal(np.array(hull["vertices"]), np.asarray(planned.geometry.points()))  # the very hull planned


def test_verify_works_on_a_copy_with_the_original_paths_gone(exported: Path, tmp_path: Path) -> None:
    doc = _relocated(json.loads(exported.read_text()), tmp_path)
    assert not Path(doc["robot"]["urdf"]).exists()
    copy = tmp_path / "elsewhere" / "u_trap.json"
    copy.parent.mkdir()
    copy.write_text(json.dumps(doc))
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "verify", str(copy)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.startswith(f"{copy}: OK:") and "executed quintic" in proc.stdout
    # Same verdict and figures as on the original: nothing of this machine was used.
    here, there = verify_file(exported), verify_file(copy)
    assert there.checks_per_curve == here.checks_per_curve
    assert there.executed_clearance_m == pytest.approx(here.executed_clearance_m, abs=1e-9)


def test_without_the_embedded_robot_the_gone_paths_are_a_clear_error(exported: Path, tmp_path: Path) -> None:
    doc = _relocated(json.loads(exported.read_text()), tmp_path)
    del doc["robot"]["collision"]  # what a version-1 file looked like
    bad = tmp_path / "v1.json"
    bad.write_text(json.dumps(doc))
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "verify", str(bad)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2 and proc.stdout == "" and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert f"{bad}: robot.urdf: cannot read" in proc.stderr and "gone-venv" in proc.stderr


def _snippet() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.DOTALL)
    assert len(blocks) == 1, "docs/trajectory-format.md should hold exactly one python block"
    return blocks[0]


def test_the_documented_reader_runs_on_an_export(exported: Path, tmp_path: Path) -> None:
    code = _snippet()
    assert "workbench" not in code  # pinocchio, coal, numpy, json only
    copy = tmp_path / "copy.json"
    copy.write_text(json.dumps(_relocated(json.loads(exported.read_text()), tmp_path)))
    ns: dict = {"path": str(copy)}
    exec(compile(code, str(DOC), "exec"), ns)  # noqa: S102  (the documented snippet, as written)
    doc = json.loads(copy.read_text())
    assert ns["model"].nq == 7 and len(ns["points"]) == len(doc["joint_trajectory"]["points"])
    assert ns["colliding"] == []
    # The reader sees what the verifier sees: an obstacle on a point is a collision there.
    mid = len(doc["joint_trajectory"]["points"]) // 2
    import pinocchio as pin

    data = ns["model"].createData()
    q = np.array(doc["joint_trajectory"]["points"][mid]["positions"])
    pin.framesForwardKinematics(ns["model"], data, q)
    hand = data.oMf[ns["model"].getFrameId(doc["robot"]["ee_frame"])].translation.tolist()
    doc["obstacles"].append({"name": "intruder", "shape": "sphere", "radius": 0.05, "position": hand,
                             "quat_xyzw": [0, 0, 0, 1]})
    copy.write_text(json.dumps(doc))
    ns = {"path": str(copy)}
    exec(compile(code, str(DOC), "exec"), ns)  # noqa: S102
    assert mid in ns["colliding"]
    assert not verify_document(doc).ok

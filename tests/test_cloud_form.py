"""The cloud form of a scene (workbench.scene.cloud_form): samples on the obstacles' surfaces, area-weighted and
reproducible; the `workbench cloud` command and its refusals; the bench's --forms option and its rows."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import ROOT, SCENES
from workbench.cli import main
from workbench.errors import EXIT_BAD_INPUT, EXIT_OK, WorkbenchError
from workbench.scene.cloud_form import (DEFAULT_CLOUD_DENSITY_PER_M2, CloudForm, cloud_scene, sample_surfaces,
                                        surface_area_m2, with_cloud)
from workbench.scene.model import Obstacle, Pose, Shape

BOX1 = str(ROOT / "tests" / "data" / "mbm" / "box.json") + "#box/1"
U_TRAP = str(SCENES / "u_trap.toml")
CONE = str(ROOT / "assets" / "cone.obj")
TILTED = Pose((0.4, -0.2, 0.3), tuple(np.array([0.2, -0.4, 0.3, 0.8]) / np.linalg.norm([0.2, -0.4, 0.3, 0.8])))


def _local(points: np.ndarray, pose: Pose) -> np.ndarray:
    from workbench.geometry.shapes import se3

    m = se3(pose)
    return (points - np.asarray(m.translation)) @ np.asarray(m.rotation)


def _box_distance(p: np.ndarray, size) -> np.ndarray:
    q = np.abs(p) - 0.5 * np.asarray(size)
    return np.abs(np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0))


def _cylinder_distance(p: np.ndarray, radius: float, length: float) -> np.ndarray:
    d = np.column_stack([np.hypot(p[:, 0], p[:, 1]) - radius, np.abs(p[:, 2]) - 0.5 * length])
    return np.abs(np.minimum(d.max(axis=1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=1))


def _mesh_distance(p: np.ndarray, scale) -> np.ndarray:
    import trimesh

    mesh = trimesh.load(CONE, force="mesh")
    mesh.apply_transform(np.diag([*scale, 1.0]))
    return trimesh.proximity.closest_point(mesh, p)[1]


SHAPES = [
    (Obstacle("box", Shape("box", size=(0.3, 0.1, 0.05)), TILTED), lambda p: _box_distance(p, (0.3, 0.1, 0.05)), 1e-9),
    (Obstacle("can", Shape("cylinder", radius=0.04, length=0.2), TILTED), lambda p: _cylinder_distance(p, 0.04, 0.2),
     1e-9),
    (Obstacle("ball", Shape("sphere", radius=0.07), TILTED), lambda p: np.abs(np.linalg.norm(p, axis=1) - 0.07), 1e-9),
    (Obstacle("cone", Shape("mesh", mesh=CONE, scale=(1.0, 2.0, 0.5)), TILTED),
     lambda p: _mesh_distance(p, (1.0, 2.0, 0.5)), 1e-6),
]


# ---------------------------------------------------------------------------------------------- the sampler
def test_every_sample_lies_on_its_obstacles_surface_and_counts_follow_the_area() -> None:
    obstacles = [o for o, _, _ in SHAPES]
    density = 20_000.0
    points = sample_surfaces(obstacles, density_per_m2=density, seed=3)
    counts = [max(1, round(density * surface_area_m2(o.shape))) for o in obstacles]
    assert points.shape == (sum(counts), 3) and points.dtype == np.float64
    start = 0
    for (o, distance, tolerance), n in zip(SHAPES, counts):
        local = _local(points[start:start + n], o.pose)
        assert distance(local).max() < tolerance, o.name
        start += n
    assert surface_area_m2(SHAPES[0][0].shape) == pytest.approx(2 * (0.03 + 0.005 + 0.015))
    assert surface_area_m2(SHAPES[1][0].shape) == pytest.approx(2 * math.pi * 0.04 * 0.2 + 2 * math.pi * 0.04 ** 2)


def test_two_boxes_get_counts_in_proportion_to_their_areas() -> None:
    small = Obstacle("small", Shape("box", size=(0.1, 0.1, 0.1)), Pose((0.5, 0.0, 0.0)))
    large = Obstacle("large", Shape("box", size=(0.2, 0.2, 0.2)), Pose((0.0, 0.5, 0.0)))
    points = sample_surfaces([small, large], density_per_m2=100_000.0)
    assert len(points) == 6_000 + 24_000  # 0.06 m^2 and 0.24 m^2
    near_small = np.linalg.norm(points - [0.5, 0.0, 0.0], axis=1) < 0.1
    assert near_small[:6_000].all() and not near_small[6_000:].any()


def test_samples_are_uniform_over_the_faces() -> None:
    """Within one obstacle too, each face (a cylinder's side and caps) gets its share of the area."""
    size = np.array([0.1, 0.2, 0.4])
    pts = sample_surfaces([Obstacle("b", Shape("box", size=tuple(size)))], density_per_m2=200_000.0, seed=1)
    on_z = np.isclose(np.abs(pts[:, 2]), 0.2).mean()
    assert on_z == pytest.approx(0.1 * 0.2 / (0.02 + 0.08 + 0.04), abs=0.01)
    assert np.isclose(pts[:, 2], 0.2).mean() == pytest.approx(np.isclose(pts[:, 2], -0.2).mean(), abs=0.01)
    cyl = sample_surfaces([Obstacle("c", Shape("cylinder", radius=0.05, length=0.3))], density_per_m2=200_000.0)
    on_caps = np.isclose(np.abs(cyl[:, 2]), 0.15).mean()
    assert on_caps == pytest.approx(0.05 / (0.3 + 0.05), abs=0.01)
    cap = cyl[np.isclose(cyl[:, 2], 0.15)]
    assert (np.hypot(cap[:, 0], cap[:, 1]) < 0.05 / math.sqrt(2)).mean() == pytest.approx(0.5, abs=0.03)
    ball = sample_surfaces([Obstacle("s", Shape("sphere", radius=1.0))], density_per_m2=5_000.0)
    assert np.abs(ball.mean(axis=0)).max() < 0.03 and (ball[:, 2] ** 2).mean() == pytest.approx(1 / 3, abs=0.02)


def test_the_seed_makes_the_cloud_reproducible() -> None:
    obstacles = [o for o, _, _ in SHAPES]
    a = sample_surfaces(obstacles, density_per_m2=5_000.0, seed=7)
    assert np.array_equal(a, sample_surfaces(obstacles, density_per_m2=5_000.0, seed=7))
    assert not np.array_equal(a, sample_surfaces(obstacles, density_per_m2=5_000.0, seed=8))


def test_tiny_obstacles_get_one_point_and_clouds_keep_theirs(tmp_path: Path) -> None:
    tiny = Obstacle("tiny", Shape("sphere", radius=1e-4))
    local = np.random.default_rng(0).uniform(-0.1, 0.1, (50, 3))
    np.save(tmp_path / "scan.npy", local)
    scan = Obstacle("scan", Shape("pointcloud", cloud=str(tmp_path / "scan.npy"), resolution=0.01), TILTED)
    points = sample_surfaces([tiny, scan], density_per_m2=1_000.0)
    assert len(points) == 1 + 50
    assert np.allclose(_local(points[1:], TILTED), local, atol=1e-12)


@pytest.mark.parametrize("density", [0.0, -5.0, math.nan, math.inf])
def test_a_bad_density_is_refused(density: float) -> None:
    with pytest.raises(WorkbenchError, match="density_per_m2 must be a positive number"):
        sample_surfaces([SHAPES[0][0]], density_per_m2=density)


def test_the_default_density_keeps_a_voxel_face_sampled() -> None:
    from workbench.scene.model import DEFAULT_CLOUD_RESOLUTION_M

    per_voxel_face = DEFAULT_CLOUD_DENSITY_PER_M2 * DEFAULT_CLOUD_RESOLUTION_M ** 2
    assert per_voxel_face >= 4 and math.exp(-per_voxel_face) < 0.02  # the comment's reasoning


# ---------------------------------------------------------------------------------------------- a scene
def test_cloud_scene_writes_the_points_and_loads_back(tmp_path: Path) -> None:
    from workbench.geometry.cloud_files import read_cloud
    from workbench.problem import load_scene
    from workbench.scene.toml_format import dump_scene_toml

    scene = load_scene(BOX1)
    cloud = cloud_scene(scene, density_per_m2=10_000.0, resolution_m=0.02, cloud_path=tmp_path / "box.npy", seed=2)
    (o,) = cloud.obstacles
    assert o.shape.kind == "pointcloud" and o.shape.resolution == 0.02 and o.pose == Pose()
    assert o.shape.cloud == str((tmp_path / "box.npy").resolve())
    assert np.array_equal(read_cloud(o.shape.cloud), sample_surfaces(scene.obstacles, density_per_m2=10_000.0, seed=2))
    assert (cloud.robot, cloud.start, cloud.goal, cloud.payload, dict(cloud.params)) == (
        scene.robot, scene.start, scene.goal, scene.payload, dict(scene.params))
    assert "cloud form" in cloud.description.lower() and "10000 points per m^2" in cloud.description
    (tmp_path / "box.toml").write_text(dump_scene_toml(cloud, base_dir=tmp_path), encoding="utf-8")
    again = load_scene(tmp_path / "box.toml")
    assert [o.shape.kind for o in again.obstacles] == ["pointcloud"]
    assert again.obstacles[0].shape == o.shape and again.start == scene.start and again.goal == scene.goal
    assert not list(tmp_path.glob(".*"))  # the atomic write left no temporary file


# ---------------------------------------------------------------------------------------------- the command
def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("workbench cloud: error: ")
    return lines[0]


@pytest.mark.parametrize("problem", [BOX1, U_TRAP])
def test_the_command_writes_a_loadable_cloud_scene(problem: str, tmp_path: Path, capsys) -> None:
    from workbench.geometry.cloud_files import read_cloud
    from workbench.problem import load_problem, load_scene

    out = tmp_path / "cloud"
    assert main(["cloud", problem, "--out", str(out), "--density", "20000", "--seed", "4"]) == EXIT_OK
    assert sorted(p.name for p in out.iterdir()) == ["cloud.npy", "scene.toml"]
    text = capsys.readouterr().out
    points = read_cloud(out / "cloud.npy")
    original = load_scene(problem)
    assert np.array_equal(points, sample_surfaces(original.obstacles, density_per_m2=20_000.0, seed=4))
    assert f"{len(points):,} points" in text and "20000 per m^2" in text and "voxel edge 0.01 m" in text
    area = sum(surface_area_m2(o.shape) for o in original.obstacles)
    assert f"{area:.3f} m^2" in text
    scene = load_scene(out / "scene.toml")
    assert [o.shape.kind for o in scene.obstacles] == ["pointcloud"] and scene.obstacles[0].shape.resolution == 0.01
    assert scene.start == original.start and scene.goal == original.goal and dict(scene.params) == dict(original.params)
    problem_ = load_problem(out / "scene.toml")  # the collision model of the cloud: start and goal checked
    assert problem_.start.q is not None
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left
    assert main(["check", str(out / "scene.toml")]) in (0, 1)
    assert "pointcloud" in capsys.readouterr().out


def test_the_command_refuses_a_non_empty_folder_and_bad_options(tmp_path: Path, capsys) -> None:
    out = tmp_path / "taken"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert main(["cloud", U_TRAP, "--out", str(out)]) == EXIT_BAD_INPUT
    assert "exists and is not empty" in _one_error_line(capsys.readouterr().err)
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    for option, value, words in (("--density", "0", "--density must be a positive number"),
                                 ("--density", "-3", "--density must be a positive number"),
                                 ("--density", "nan", "--density must be a positive number"),
                                 ("--resolution", "0.0001", "--resolution must be a voxel edge"),
                                 ("--resolution", "5", "--resolution must be a voxel edge")):
        assert main(["cloud", U_TRAP, "--out", str(tmp_path / "new"), option, value]) == EXIT_BAD_INPUT
        assert words in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "new").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["cloud", U_TRAP, "--out", str(empty), "--density", "1000"]) == EXIT_OK  # an empty folder is taken
    assert (empty / "scene.toml").is_file()
    capsys.readouterr()
    assert main(["cloud", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "x")]) == EXIT_BAD_INPUT
    assert "does not exist" in _one_error_line(capsys.readouterr().err)


def test_the_command_refuses_a_robot_a_scene_file_cannot_name(tmp_path: Path, capsys) -> None:
    arm = ROOT / "assets" / "robots" / "demo_arm"
    rc = main(["cloud", f"{arm / 'moveit' / 'wall_demo_arm'}#1", "--urdf", str(arm / "demo_arm.urdf"),
               "--srdf", str(arm / "demo_arm.srdf"), "--out", str(tmp_path / "arm")])
    assert rc == EXIT_BAD_INPUT
    assert "cannot be written as a scene file" in _one_error_line(capsys.readouterr().err)
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------------------------------------- the bench
def test_bench_rejects_bad_forms_and_cloud_options(tmp_path: Path, capsys) -> None:
    for argv, words in ((["--forms", "primitive,voxels"], "unknown form 'voxels'"),
                        (["--forms", ","], "no form given"),
                        (["--forms", "cloud", "--cloud-density", "0"], "--cloud-density must be a positive"),
                        (["--forms", "cloud", "--cloud-resolution", "2"], "--cloud-resolution must be a voxel edge")):
        assert main(["bench", U_TRAP, "--methods", "constraints", "--out", str(tmp_path / "b"), "--no-progress",
                     *argv]) == EXIT_BAD_INPUT
        assert words in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_bench_tasks_and_rows_record_their_form(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import workbench.planner.run as run_mod
    from workbench.bench import report as R
    from workbench.bench.forms import write_clouds
    from workbench.bench.runner import expand_problems, make_tasks, run_task

    refs = expand_problems([U_TRAP, BOX1])
    clouds = write_clouds(refs, tmp_path / "clouds", density_per_m2=10_000.0, resolution_m=0.01)
    assert sorted(p.name for p in (tmp_path / "clouds").iterdir()) == ["box-1.npy", "scenes-u_trap.npy"]
    tasks = make_tasks(refs, ["constraints", "full"], time_limit_s=1.0, forms=("primitive", "cloud"), clouds=clouds)
    assert [(t.index, t.form, t.method) for t in tasks[:4]] == [
        ("u_trap", "primitive", "constraints"), ("u_trap", "primitive", "full"),
        ("u_trap", "cloud", "constraints"), ("u_trap", "cloud", "full")]
    assert tasks[0].seed == tasks[2].seed and tasks[2].cloud == clouds[refs[0].spec]
    with pytest.raises(WorkbenchError, match="no cloud form written"):
        make_tasks(refs, ["full"], time_limit_s=1.0, forms=("cloud",))

    seen = []

    def fake_plan(problem, *, method, params):  # the planner's side is not under test here
        kind = problem.scene.obstacles[0].shape.kind
        seen.append(kind)
        return SimpleNamespace(success=True, reason="goal reached",
                               stats={"plan_time_s": 0.5 if kind == "box" else 1.0, "path_length_rad": 2.0})

    monkeypatch.setattr(run_mod, "plan", fake_plan)
    rows = [run_task(t) for t in tasks[:4]]
    assert [r["form"] for r in rows] == ["primitive", "primitive", "cloud", "cloud"]
    assert all(r["valid"] is True and r["success"] for r in rows), [r["reason"] for r in rows]
    assert seen == ["box", "box", "pointcloud", "pointcloud"]
    assert rows[2]["extra"]["cloud_points"] == clouds[refs[0].spec].points > 0

    summary = R.summarize(rows)
    assert summary["forms"] == ["primitive", "cloud"]
    assert summary["series"] == ["full", "full@cloud", "constraints", "constraints@cloud"]
    s = summary["per_family"]["scenes"]["constraints@cloud"]
    assert (s["method"], s["form"], s["solved"]) == ("constraints", "cloud", 1)
    c = summary["form_comparison"]["per_family"]["scenes"]["full@cloud"]
    assert (c["valid_both"], c["solved_both"], c["time_ratio_median"]) == (1, 1, pytest.approx(2.0))
    text = R.summary_markdown(summary)
    assert "| family | method | form | valid / problems |" in text and "| scenes | full | cloud | 1 / 1 |" in text
    assert "median time ratio" in text
    csv = R.results_csv(rows).splitlines()
    assert csv[0].endswith(",form") and csv[3].endswith(",cloud")
    assert json.loads(R.results_jsonl(rows).splitlines()[2])["form"] == "cloud"
    assert R.summary_markdown(R.summarize(rows[:2])).count("| form |") == 0  # a primitive run's table as before
    files = R.write_report(tmp_path / "report", rows)
    assert {"success_rate.png", "time_distribution.png", "summary.json"} <= set(files)


def test_a_problem_without_a_cloud_gets_rows_that_say_why(tmp_path: Path) -> None:
    from workbench.bench.runner import Task, run_task

    cloud = CloudForm("", error="no obstacles: nothing to sample into a cloud")
    row = run_task(Task(0, U_TRAP, "scenes", "u_trap", "full", 1.0, form="cloud", cloud=cloud))
    assert row["form"] == "cloud" and row["valid"] is None
    assert row["reason"] == "error loading the problem: WorkbenchError: no cloud form: no obstacles: nothing to " \
                            "sample into a cloud"
    from workbench.problem import load_scene

    scene = with_cloud(load_scene(U_TRAP), CloudForm(str(tmp_path / "c.npy"), 0.02, 1000.0, 10))
    assert scene.obstacles[0].shape.resolution == 0.02 and "1000 points per m^2 (10 points)" in scene.description


def test_a_problem_with_nothing_to_sample_gets_a_reason_not_a_file(tmp_path: Path) -> None:
    from workbench.bench.forms import write_clouds
    from workbench.bench.runner import expand_problems

    bare = tmp_path / "bare.toml"
    bare.write_text("format = 1\n[start]\njoints = [0, -0.785, 0, -2.356, 0, 1.571, 0.785]\n"
                    "[goal]\njoints = [0.3, -0.785, 0, -2.356, 0, 1.571, 0.785]\n", encoding="utf-8")
    refs = expand_problems([str(bare), U_TRAP])
    clouds = write_clouds(refs, tmp_path / "clouds", density_per_m2=1_000.0, resolution_m=0.01)
    assert "no obstacles" in clouds[refs[0].spec].error and clouds[refs[0].spec].path == ""
    assert clouds[refs[1].spec].error is None
    assert [p.name for p in (tmp_path / "clouds").iterdir()] == ["scenes-u_trap.npy"]


@pytest.mark.slow
def test_bench_runs_every_method_in_both_forms(tmp_path: Path, capsys) -> None:
    """End to end: the cloud rows plan on the cloud (the planner's support of point-cloud obstacles)."""
    out = tmp_path / "bench"
    rc = main(["bench", U_TRAP, "--methods", "constraints,full", "--forms", "primitive,cloud", "--time-limit", "30",
               "--out", str(out), "--no-progress", "--no-plots"])
    assert rc == 0
    from workbench.bench.report import read_results_csv

    rows = read_results_csv(out / "results.csv")
    assert [(r["method"], r["form"]) for r in rows] == [("constraints", "primitive"), ("full", "primitive"),
                                                       ("constraints", "cloud"), ("full", "cloud")]
    assert (out / "clouds" / "scenes-u_trap.npy").is_file()
    for r in rows:
        assert r["valid"] is True
        assert not r["reason"].startswith("error"), r["reason"]
    by = {(r["method"], r["form"]): r for r in rows}
    assert by[("full", "cloud")]["success"] is True  # the full method escapes the trap on the cloud too
    summary = json.loads((out / "summary.json").read_text())
    assert summary["meta"]["forms"] == ["primitive", "cloud"] and "full@cloud" in summary["per_family"]["scenes"]
    assert "| scenes | full | cloud |" in capsys.readouterr().out

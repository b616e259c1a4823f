"""A point-cloud obstacle on the page, server side (no browser): its points drawn in its pose (a random subset
beyond the display cap, and the page says how many of how many), its collision model (the voxels) behind a
checkbox, its gizmo moving it, Save scene writing a scene that opens again, the overlays of a few steps near it.

The scene is u_trap's cloud form (tests/test_cloud_form.py tests the sampling) at a density that puts it over the
display cap, its points written in a "sensor" frame (a pose that is not the identity), plus a small box.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from browser_support import free_port

from workbench.gui._cloud_display import MAX_DISPLAY_POINTS, cloud_display, height_colors, point_size_m, voxel_surface
from workbench.gui._commands import SetObstaclePose, Step
from workbench.paths import SCENES_DIR
from workbench.scene.model import Obstacle, Pose, Shape

SENSOR_POSITION = np.array([0.45, -0.6, 0.8])
SENSOR_YAW = math.radians(30.0)
DENSITY = 300_000.0  # u_trap's 0.915 m^2 of surface: about 274,500 points, over the cap of 200,000
RESOLUTION = 0.01


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _wxyz(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


@pytest.fixture(scope="module")
def cloud_files(tmp_path_factory):
    """(scene.toml, the points in the sensor frame, the same points in the world)."""
    from workbench.scene.cloud_form import cloud_scene
    from workbench.scene.toml_format import dump_scene_toml, load_scene_toml

    d = tmp_path_factory.mktemp("cloud_scene")
    scene = cloud_scene(load_scene_toml(SCENES_DIR / "u_trap.toml"), density_per_m2=DENSITY,
                        resolution_m=RESOLUTION, cloud_path=d / "world.npy")
    world = np.load(d / "world.npy")
    local = (world - SENSOR_POSITION) @ _rz(SENSOR_YAW)  # R^T (p - t), row by row
    np.save(d / "sensor.npy", local)
    w, x, y, z = _wxyz(SENSOR_YAW)
    cloud = Obstacle("cloud", Shape("pointcloud", cloud=str(d / "sensor.npy"), resolution=RESOLUTION),
                     Pose(tuple(SENSOR_POSITION), (x, y, z, w)))
    marker = Obstacle("marker", Shape("box", size=(0.05, 0.05, 0.05)), Pose((-0.6, 0.6, 0.05)))
    path = d / "scene.toml"
    path.write_text(dump_scene_toml(replace(scene, obstacles=(cloud, marker)), base_dir=d))
    return path, local, world


@pytest.fixture(scope="module")
def wb(cloud_files, tmp_path_factory):
    from workbench.gui import Workbench

    w = Workbench(scene=str(cloud_files[0]), host="127.0.0.1", port=free_port(),
                  export_dir=tmp_path_factory.mktemp("exports"), story=False)
    w.start()
    yield w
    w.stop()


def _rows(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float32)
    return a.view(np.dtype((np.void, a.dtype.itemsize * 3))).reshape(-1)


def _errors(wb) -> list[str]:
    return [text for level, text in wb.messages if level == "error"]


# ---------------------------------------------------------------------------------------------- pure parts
def test_voxel_surface_is_the_outward_faces_nobody_covers():
    one_v, one_f = voxel_surface(np.array([[0, 0, 0]]), 0.5)
    assert one_v.shape == (8, 3) and one_f.shape == (12, 3)
    assert set(map(tuple, one_v.tolist())) == {(x, y, z) for x in (0, .5) for y in (0, .5) for z in (0, .5)}
    two_v, two_f = voxel_surface(np.array([[0, 0, 0], [1, 0, 0]]), 1.0)
    assert two_v.shape == (12, 3) and two_f.shape == (20, 3)  # the shared face is not drawn
    block = np.array([[i, j, k] for i in range(3) for j in range(3) for k in range(-1, 2)])
    v, f = voxel_surface(block, 0.01)
    assert len(f) == 6 * 9 * 2  # only the block's outside
    tri = v[f].astype(float)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert math.isclose(0.5 * np.linalg.norm(normal, axis=1).sum(), 6 * 0.03 ** 2, rel_tol=1e-5)  # its area
    outward = tri.mean(axis=1) - np.array([0.015, 0.015, 0.005])  # from the block's centre
    assert (np.einsum("ij,ij->i", normal, outward) > 0).all()  # every triangle faces out
    assert voxel_surface(np.zeros((0, 3), int), 0.01)[1].shape == (0, 3)


def test_point_size_and_colours():
    spacing = 0.01 * math.sqrt(8_747 / 36_600)  # u_trap's cloud form: 5 mm between points
    assert point_size_m(n_shown=36_600, n_voxels=8_747, resolution_m=0.01) == pytest.approx(0.6 * spacing)
    assert point_size_m(n_shown=10, n_voxels=10_000, resolution_m=0.01) == 0.01  # at most a voxel edge
    c = height_colors(np.array([0.0, 0.5, 1.0]))
    from workbench.gui import _palette as C

    assert tuple(c[0]) == C.CLOUD_LOW and tuple(c[-1]) == C.CLOUD_HIGH
    for rgb in (C.CLOUD_LOW, C.CLOUD_HIGH, C.VOXEL):
        assert C.contrast_on_white(rgb) >= 2.5


def test_cloud_display_caps_the_points_with_a_subset(cloud_files):
    _, local, _ = cloud_files
    shape = Shape("pointcloud", cloud=str(cloud_files[0].parent / "sensor.npy"), resolution=RESOLUTION)
    d = cloud_display(name="cloud", shape=shape)
    assert d.n_points == len(local) > MAX_DISPLAY_POINTS
    assert d.n_shown == MAX_DISPLAY_POINTS
    assert np.isin(_rows(d.points), _rows(local)).all()  # drawn points are the file's, in its frame
    assert len(np.unique(_rows(d.points))) == d.n_shown
    assert np.allclose(d.lo, local.min(axis=0)) and np.allclose(d.hi, local.max(axis=0))
    small = cloud_display(name="cloud", shape=shape, max_points=len(local) + 1, max_voxels=100)
    assert small.n_shown == len(local) and small.n_voxels_drawn == 100 < small.n_voxels
    assert f"100 of {small.n_voxels:,} drawn" in small.summary()
    assert cloud_display(name="cloud", shape=shape) is d  # kept while the file is unchanged


# ---------------------------------------------------------------------------------------------- the page
def test_the_cloud_is_drawn_in_its_pose_with_the_count(wb, cloud_files):
    _, local, world = cloud_files
    assert not _errors(wb), wb.messages
    obstacles = wb.view.obstacles
    assert [o.name for o in obstacles] == ["cloud", "marker"]
    cloud = obstacles[0].cloud
    assert cloud is not None and obstacles[1].cloud is None
    assert cloud.frame.name == "/obstacles/o0" and cloud.points.name == "/obstacles/o0/points"
    assert np.allclose(cloud.frame.position, SENSOR_POSITION)
    assert np.allclose(cloud.frame.wxyz, _wxyz(SENSOR_YAW)) or np.allclose(cloud.frame.wxyz, -_wxyz(SENSOR_YAW))
    points = np.asarray(cloud.points.points)
    assert points.shape == (MAX_DISPLAY_POINTS, 3) and len(local) > MAX_DISPLAY_POINTS
    assert np.isin(_rows(points), _rows(local)).all()
    # the frame's pose puts the drawn points where the obstacles were
    placed = points @ _rz(SENSOR_YAW).T + SENSOR_POSITION
    assert np.allclose(placed.min(axis=0), world.min(axis=0), atol=0.01)
    assert np.allclose(placed.max(axis=0), world.max(axis=0), atol=0.01)
    assert np.asarray(cloud.points.colors).shape == (MAX_DISPLAY_POINTS, 3)
    assert 1e-3 <= cloud.points.point_size <= RESOLUTION
    p = wb.panels
    assert p.show_cloud_points.visible and p.show_cloud_voxels.visible and p.cloud_status.visible
    assert f"{MAX_DISPLAY_POINTS:,} of {len(local):,} points shown" in p.cloud_status.content
    assert "point-cloud obstacle" in p.legend.content
    assert cloud.layers == {"points": True, "voxels": False} and cloud.voxels is None  # made when first shown
    assert p.obstacle_gizmo.options == ("none", "cloud", "marker")
    # the camera frames the cloud (its bounding box in the world, clipped as every obstacle is)
    lo, hi = wb.planner.bounds
    assert (lo <= np.clip(world.min(axis=0), -1.5, 1.5) + 1e-6).all()
    assert (hi >= np.clip(world.max(axis=0), -1.5, 1.5) - 1e-6).all()


def test_the_voxels_checkbox_shows_the_collision_model(wb, cloud_files):
    from workbench.geometry.cloud import load_voxel_cloud

    p, cloud = wb.panels, wb.view.obstacles[0].cloud
    model = load_voxel_cloud(str(cloud_files[0].parent / "sensor.npy"), RESOLUTION)
    assert f"{len(model.voxels):,} voxels of 10 mm" in p.cloud_status.content
    try:
        p.show_cloud_voxels.value = True  # what the checkbox does (its callback only changes the display)
        assert wb.wait_for(lambda: cloud.voxels is not None and cloud.voxels.visible, timeout=10)
        assert cloud.voxels.name == "/obstacles/o0/voxels"  # under the cloud's frame: in its pose
        vertices, faces = voxel_surface(model.voxels, model.resolution)
        assert np.array_equal(np.asarray(cloud.voxels.vertices), vertices)
        assert np.array_equal(np.asarray(cloud.voxels.faces), faces)
        assert cloud.layers == {"points": True, "voxels": True} and cloud.voxels.opacity < 1.0
        p.show_cloud_points.value = False  # the collision model instead of the points
        assert wb.wait_for(lambda: not cloud.points.visible, timeout=10)
        assert cloud.layers == {"points": False, "voxels": True} and cloud.voxels.opacity > 0.5
        p.show_cloud_voxels.value = False
        assert wb.wait_for(lambda: not cloud.voxels.visible, timeout=10)
    finally:
        p.show_cloud_points.value = True
        p.show_cloud_voxels.value = False
    assert wb.wait_for(lambda: cloud.layers == {"points": True, "voxels": False}, timeout=10)


def test_a_few_steps_beside_the_cloud(wb):
    wb.set_speed(200)
    for _ in range(5):
        wb.post(Step())
    wb.sync()
    assert wb.iteration >= 1 and not _errors(wb), wb.messages
    snap = wb.snapshot
    assert any(b.startswith("cloud#") for _, b in snap.pair_names)  # pairs with the cloud's tiles...
    assert wb.overlays.pairs.count + wb.overlays.pairs_binding.count == snap.n_active > 0  # ...drawn
    assert "cloud#" in wb.panels.inspector.content  # and named in the inspector
    wb.reset()
    wb.sync()


def test_the_gizmo_moves_the_cloud_and_the_box_moves_alone(wb):
    cloud_view, marker_view = wb.view.obstacles
    world = wb.planner.problem.world
    # the cloud's gizmo is at its points' centre, not at the sensor's origin
    centre = SENSOR_POSITION + _rz(SENSOR_YAW) @ cloud_view.cloud.display.centre
    assert np.allclose(cloud_view.gizmo.position, centre)
    tiles = [i for i in world.obstacle_info if i.name == "cloud"]
    assert len(tiles) > 1  # several world obstacles: the index of the box in obstacle_info is not 1
    before = np.array([i.translation for i in tiles])
    wb.panels.obstacle_gizmo.value = "cloud"
    assert wb.wait_for(lambda: cloud_view.gizmo.visible, timeout=10)
    # a drag of the gizmo: 10 cm along x and 90 degrees about z, as the gizmo's callback posts it
    gizmo_wxyz = _wxyz(SENSOR_YAW + math.pi / 2)
    position, wxyz = cloud_view.pose_from_gizmo(position=centre + [0.1, 0.0, 0.0], wxyz=gizmo_wxyz)
    wb.post(SetObstaclePose(index=0, position=position, wxyz=wxyz))
    wb.sync()
    assert not _errors(wb), wb.messages
    moved = world.obstacles[0].pose
    assert np.allclose(cloud_view.mesh.position, moved.position) and np.allclose(cloud_view.mesh.wxyz, wxyz)
    # the points' centre went where the gizmo went; so did every tile of the planner's model
    R = _rz(SENSOR_YAW + math.pi / 2)
    assert np.allclose(np.asarray(moved.position) + R @ cloud_view.cloud.display.centre, centre + [0.1, 0, 0])
    after = np.array([i.translation for i in world.obstacle_info if i.name == "cloud"])
    offsets = np.array([i.offset for i in tiles])
    assert np.allclose(after, np.asarray(moved.position) + offsets @ R.T)
    assert not np.allclose(after, before)
    assert wb.planner.problem.scene.obstacles[0].pose == moved
    # the box, the scene's second obstacle, moves alone
    cloud_pose = world.obstacles[0].pose
    wb.post(SetObstaclePose(index=1, position=(-0.6, 0.7, 0.05), wxyz=(1.0, 0.0, 0.0, 0.0)))
    wb.sync()
    assert np.allclose(world.obstacles[1].pose.position, (-0.6, 0.7, 0.05))
    assert np.allclose(marker_view.mesh.position, (-0.6, 0.7, 0.05))
    assert world.obstacles[0].pose == cloud_pose
    assert np.allclose([i.translation for i in world.obstacle_info if i.name == "cloud"], after)
    wb.panels.obstacle_gizmo.value = "none"


def test_save_scene_copies_the_cloud_and_opens_again(wb, cloud_files):
    from workbench.scene.toml_format import load_scene_toml

    wb.save_scene()
    wb.sync()
    path = wb.planner.last_saved_scene
    assert path is not None and path.is_file(), wb.messages
    assert "copied beside it" in wb.messages[-1][1]
    saved = load_scene_toml(path)
    cloud = saved.obstacles[0]
    assert cloud.shape.kind == "pointcloud" and Path(cloud.shape.cloud).parent == path.parent
    assert np.array_equal(np.load(cloud.shape.cloud), cloud_files[1])
    assert cloud.pose == wb.planner.problem.world.obstacles[0].pose  # the moved pose
    assert saved.obstacles[1].pose.position == pytest.approx((-0.6, 0.7, 0.05))
    n_before = len(wb.messages)
    wb.load_scene(str(path))
    wb.sync()
    assert not [t for level, t in wb.messages[n_before:] if level == "error"], wb.messages[n_before:]
    assert wb.planner.spec == str(path)
    view = wb.view.obstacles[0]
    assert view.cloud is not None and np.allclose(view.mesh.position, cloud.pose.position)


def test_a_scene_without_a_cloud_hides_the_cloud_controls(wb):
    wb.load_scene("u_trap.toml")
    wb.sync()
    deadline = time.monotonic() + 30
    while wb.planner.spec != "u_trap.toml" and time.monotonic() < deadline:
        time.sleep(0.05)
    p = wb.panels
    assert not wb.view.clouds and all(o.cloud is None for o in wb.view.obstacles)
    assert not (p.show_cloud_points.visible or p.show_cloud_voxels.visible or p.cloud_status.visible)
    assert not _errors(wb), wb.messages

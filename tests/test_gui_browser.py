"""The browser workbench driven through headless Debian chromium (Playwright), with server-side checks.

One Workbench (in-process, free port) and one page are shared by the module; tests run in file order and each
puts the planner in the state it needs. Chromium missing is a failure, not a skip.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from browser_support import SCENE, browser, wait_settled, workbench  # noqa: F401  (pytest fixtures)
from playwright.sync_api import expect

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parent.parent / "artifacts"
TIMEOUT_MS = 30_000


def _open(browser, url: str, *, settle: bool = True):
    page = browser.new_page(viewport={"width": 1280, "height": 800}, accept_downloads=True)
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(url)
    page.wait_for_selector("canvas")
    page.get_by_text("Mode:").first.wait_for()
    if settle:
        wait_settled(page, min_fps=8.0)
    return page


@pytest.fixture(scope="module")
def page(browser, workbench):
    page = _open(browser, workbench.url)
    yield page
    page.close()


# ---------------------------------------------------------------------------------------------- helpers
def slider_row(page, label: str):
    """The row (label + slider + number box) of the GUI slider whose label text is exactly ``label``."""
    lab = page.locator(f"xpath=//label[normalize-space(.)='{label}']")
    assert lab.count() == 1, f"no single slider labelled {label!r}"
    return lab.locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")


def click_button(page, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click()


def wait_mode(page, mode: str) -> None:
    page.get_by_text(f"Mode: {mode}").first.wait_for()


def ensure_reached(page, workbench) -> None:
    snap = workbench.snapshot
    if snap is not None and snap.mode == "reached":
        return
    workbench.set_speed(200)
    click_button(page, "Reset")
    workbench.sync()
    click_button(page, "Plan")
    snap = workbench.wait_done(timeout=30)
    assert snap.mode == "reached", snap.reason
    wait_mode(page, "reached")


def _project(camera, point) -> tuple[float, float]:
    """Pixel of a world point in a client's view (viser cameras follow OpenCV: +z forward, +y down)."""
    import viser.transforms as tf

    R = tf.SO3(np.asarray(camera.wxyz)).as_matrix()
    p = R.T @ (np.asarray(point, dtype=float) - np.asarray(camera.position))
    f = 0.5 * camera.image_height / np.tan(0.5 * camera.fov)
    return camera.image_width / 2 + f * p[0] / p[2], camera.image_height / 2 + f * p[1] / p[2]


# ---------------------------------------------------------------------------------------------- tests
def test_page_loads_and_renders_the_robot(page, workbench):
    assert page.locator("canvas").count() >= 1
    assert page.get_by_role("button", name="Plan", exact=True).is_visible()
    view = workbench.view
    n_visual = len(workbench.planner.problem.world.robot.visual_model.geometryObjects)
    assert view.robot is not None and len(view.robot.handles) == n_visual
    assert view.robot.updates >= 1  # placed from pinocchio's visual geometry placements
    assert set(view.ghosts) == {"start", "goal"}
    assert len(view.obstacles) == len(workbench.planner.problem.world.obstacles) > 0
    scenes = workbench.panels.scene.options
    assert SCENE in scenes


def test_parameter_sliders_exist(page):
    for label in ("xi", "d_i", "d_s", "zeta"):
        row = slider_row(page, label)
        assert row.locator("[role=slider]").count() == 1, label
        assert row.locator("input.mantine-NumberInput-input").count() == 1, label


def test_plan_runs_to_reached_with_overlays(page, workbench):
    workbench.set_speed(60)
    click_button(page, "Reset")
    workbench.sync()
    assert workbench.snapshot is None
    click_button(page, "Plan")
    wait_mode(page, "reached")
    snap = workbench.snapshot
    assert snap is not None and snap.mode == "reached"
    assert workbench.planner.stepper.snapshot.mode == "reached"
    ov = workbench.overlays
    assert ov.renders >= 5
    assert ov.trace.count >= snap.iteration - 1  # one segment per iteration
    assert ov.trace.visible
    assert ov.pairs.handle is not None and len(ov.pair_labels) > 0
    # Pairs were drawn at some point of this run (u_trap passes within d_i of the walls).
    assert any(n > 0 for _, _, n in workbench.planner.history)
    if any(e.kind == "graph" for e in workbench.planner.stepper.events):
        assert len(ov.graph_cells) > 0 and len(ov.graph_labels) > 0
    # Panels: plot has one point per iteration, the event log ends with "reached".
    x = np.asarray(workbench.panels.plot.data[0])
    assert len(x) == snap.iteration
    page.get_by_text("goal reached").first.wait_for()
    assert not workbench.panels.export.disabled


def test_slider_change_reaches_running_planner(page, workbench):
    workbench.set_speed(5)  # u_trap takes ~55 iterations: ~11 s to change the slider while it runs
    click_button(page, "Reset")
    workbench.sync()
    click_button(page, "Plan")
    assert workbench.wait_for(lambda: workbench.iteration >= 3, timeout=15)
    stepper = workbench.stepper
    before = stepper.params.d_i_m
    # Type into the slider's number box: one input event. (Arrow keys on a focused slider thumb also orbit
    # viser's camera, which only ignores keys typed into form elements.)
    slider_row(page, "d_i").locator("input.mantine-NumberInput-input").fill(f"{before + 0.005:g}")
    assert workbench.wait_for(lambda: abs(stepper.params.d_i_m - (before + 0.005)) < 1e-9, timeout=10), \
        stepper.params.d_i_m
    assert not stepper.done or stepper.iteration > workbench.planner.param_log[-1][1], \
        f"the change must reach the planner while it runs ({stepper.snapshot.mode} {stepper.iteration} {workbench.planner.param_log})"
    assert workbench.stepper is stepper
    # The planner thread records the latency just after the step that applied the change: wait for it.
    assert workbench.wait_for(lambda: bool(workbench.planner.param_latency_steps), timeout=5)
    assert workbench.planner.param_latency_steps[-1] <= 2
    # Put it back for the following tests (through the API: the page answers slowly while planning).
    workbench.pause()
    workbench.set_params(d_i=before)
    workbench.sync()
    expect(slider_row(page, "d_i").locator("[role=slider]")).to_have_attribute("aria-valuenow", f"{before:g}")


def test_security_distance_not_below_influence_distance_is_refused(page, workbench):
    params = workbench.planner.params
    thumb = slider_row(page, "d_s").locator("[role=slider]")
    slider_row(page, "d_s").locator("input.mantine-NumberInput-input").fill(f"{params.d_i_m:g}")  # d_s == d_i
    page.get_by_text("Refused:").first.wait_for()
    workbench.sync()
    assert workbench.planner.params.d_s_m == params.d_s_m
    assert workbench.panels.params["d_s_m"].value == pytest.approx(params.d_s_m)
    expect(thumb).to_have_attribute("aria-valuenow", f"{params.d_s_m:g}")  # the page's slider is reverted


def test_export_writes_a_verified_trajectory(page, workbench):
    from workbench.trajectory.verify import verify_file

    ensure_reached(page, workbench)
    with page.expect_download(timeout=TIMEOUT_MS) as info:
        click_button(page, "Export")
    download = info.value
    assert download.suggested_filename.endswith(".json")
    assert workbench.wait_for(lambda: workbench.planner.last_export is not None, timeout=30)
    path = workbench.planner.last_export
    assert path.parent == workbench.export_dir and path.name == download.suggested_filename
    result = verify_file(path)
    assert result.ok, result.summary()


def test_save_scene_then_upload_it(page, workbench, tmp_path):
    click_button(page, "Save scene")
    assert workbench.wait_for(lambda: workbench.planner.last_saved_scene is not None, timeout=15)
    saved = workbench.planner.last_saved_scene
    assert saved.parent == workbench.export_dir and saved.suffix == ".toml"
    # Upload it back under a hostile name: stored sanitised, only under the export directory.
    hostile = tmp_path / "..my scene;rm -rf.toml"
    hostile.write_text(saved.read_text(encoding="utf-8"), encoding="utf-8")
    page.locator("input[type=file]").first.set_input_files(str(hostile))
    assert workbench.wait_for(lambda: workbench.planner.last_upload is not None, timeout=30)
    stored = workbench.planner.last_upload
    assert stored.parent == workbench.export_dir / "uploads"
    assert stored.name == "my_scene_rm_-rf.toml"
    workbench.sync()
    assert workbench.panels.scene.value == f"upload: {stored.name}"
    assert len(workbench.view.obstacles) == len(workbench.planner.problem.world.obstacles)
    workbench.load_scene(SCENE)
    workbench.sync()
    assert workbench.panels.scene.value == SCENE


def test_second_tab_shares_the_state(browser, page, workbench):
    ensure_reached(page, workbench)
    other = _open(browser, workbench.url, settle=False)
    try:
        wait_mode(other, "reached")
    finally:
        other.close()


def test_dragging_the_start_gizmo_solves_ik(page, workbench):
    workbench.reset()
    workbench.sync()
    client = next(iter(workbench.server.get_clients().values()))
    assert workbench.wait_for(lambda: client.camera.image_width > 0, timeout=10)
    client.camera.position = (1.2, -1.05, 0.85)  # a known view (the default one)
    client.camera.look_at = (0.55, 0.05, 0.3)
    assert workbench.wait_for(lambda: np.allclose(client.camera.position, (1.2, -1.05, 0.85), atol=1e-3), timeout=10)
    gizmo = workbench.view.ghosts["start"].gizmo
    import viser.transforms as tf

    origin = np.asarray(gizmo.position)
    x_axis = tf.SO3(np.asarray(gizmo.wxyz)).as_matrix()[:, 0]
    q_before = workbench.planner.ghosts["start"].q.copy()
    x, y = _project(client.camera, origin + 0.8 * 0.14 * x_axis)  # on the gizmo's x arrow
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 4):
        page.mouse.move(x + 10 * k, y)
    page.mouse.up()
    assert workbench.wait_for(lambda: np.abs(workbench.planner.ghosts["start"].q - q_before).max() > 1e-3,
                              timeout=10), "a gizmo drag must reach the planner thread (IK)"
    assert np.linalg.norm(np.asarray(gizmo.position) - origin) > 1e-3
    # Put the scene back as it was for the screenshot.
    workbench.load_scene(SCENE)
    workbench.sync()


def test_screenshot(page, workbench):
    """Paused right after a local-graph search (d_i = 0.2 m makes u_trap dead-lock once), seen from close by."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    workbench.reset()
    workbench.set_speed(40)
    workbench.set_params(d_i=0.2)
    workbench.sync()
    click_button(page, "Plan")
    assert workbench.wait_for(lambda: workbench.planner.last_graph is not None
                              or (workbench.snapshot is not None and workbench.snapshot.done), timeout=30)
    workbench.pause()
    workbench.sync()
    assert workbench.planner.last_graph is not None, "expected a dead-lock and a graph search with d_i = 0.2 m"
    assert len(workbench.overlays.graph_cells) == len(workbench.planner.last_graph.cells)
    client = next(iter(workbench.server.get_clients().values()))
    client.camera.position = (1.05, -0.75, 0.75)
    client.camera.look_at = (0.5, 0.0, 0.35)
    close = page.locator(".mantine-Notification-root button")
    for k in range(close.count()):
        close.nth(0).click()
    time.sleep(1.5)  # let the last frame arrive and render
    out = ARTIFACTS / "workbench.png"
    page.screenshot(path=str(out))
    assert out.stat().st_size > 20_000
    workbench.set_params(d_i=0.1)
    workbench.reset()
    workbench.sync()

"""The browser workbench driven through headless Debian chromium (Playwright), with server-side checks.

One Workbench (in-process, free port) and one page are shared by the module; tests run in file order and each
puts the planner in the state it needs. Chromium missing is a failure, not a skip.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from browser_support import (FRAME_RATE_JS, SCENE, browser, close_notifications, row_of, set_checkbox,  # noqa: F401
                             wait_settled, workbench)
from playwright.sync_api import expect

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"  # gitignored; CI keeps it
# Generous waits: on a slow 2-vCPU VM (software WebGL) a second tab took over 30 s to show its canvas and the
# page's round trips several seconds. The waits bound how long a test may take, never what it asserts.
TIMEOUT_MS = 90_000
expect.set_options(timeout=20_000)  # playwright's default is 5 s


def _open(browser, url: str, *, settle: bool = True):
    page = browser.new_page(viewport={"width": 1280, "height": 800}, accept_downloads=True)
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(url)
    page.wait_for_selector("canvas")
    page.get_by_text("Mode:").first.wait_for()
    if settle:
        wait_settled(page, min_fps=8.0, required=False)  # a shared, busy CPU: slower, not wrong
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


def settle_camera(page) -> None:
    """A camera set from the server is the server's state at once; the page applies it on its next frames."""
    time.sleep(0.5)
    for _ in range(2):
        page.evaluate(FRAME_RATE_JS, 300)


def _project(camera, point, page=None) -> tuple[float, float]:
    """Pixel of a world point in a client's view (viser cameras follow OpenCV: +z forward, +y down). The camera
    reports its image in the renderer's pixels, which may differ from the page's CSS pixels (seen: 1120 x 700
    for a 1280 x 800 canvas): with ``page``, the point is scaled onto the canvas as the page lays it out."""
    import viser.transforms as tf

    R = tf.SO3(np.asarray(camera.wxyz)).as_matrix()
    p = R.T @ (np.asarray(point, dtype=float) - np.asarray(camera.position))
    f = 0.5 * camera.image_height / np.tan(0.5 * camera.fov)
    x, y = camera.image_width / 2 + f * p[0] / p[2], camera.image_height / 2 + f * p[1] / p[2]
    if page is not None:
        box = page.locator("canvas").first.bounding_box()
        if box and camera.image_width > 0 and camera.image_height > 0:
            x = box["x"] + x * box["width"] / camera.image_width
            y = box["y"] + y * box["height"] / camera.image_height
    return x, y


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
    assert ov.renders >= 2  # while it ran (the page gets about one update a second), and the end
    assert ov.trace.count >= snap.iteration - 1  # one segment per iteration
    assert ov.trace.visible
    assert ov.pairs.handle is not None
    # Pairs were drawn at some point of this run (u_trap passes within d_i of the walls).
    assert any(n > 0 for _, _, n in workbench.planner.history)
    assert len(ov.visible_labels()) <= 3
    # Panels: plot has one point per iteration (and iteration 0), the event log ends with "reached".
    x = np.asarray(workbench.panels.plot.data[0])
    assert len(x) == snap.iteration + 1
    page.get_by_text("goal reached").first.wait_for()
    assert not workbench.panels.export.disabled
    # The shortcut stage's path (what Export writes) is drawn beside the raw trace, and said so.
    assert workbench.wait_for(lambda: ov.shortcut.count > 0, timeout=10)
    assert ov.shortcut.visible and ov.shortcut.count < ov.trace.count  # shorter: fewer, straighter steps
    page.get_by_text("shortcut stage:").first.wait_for()


def test_the_exported_file_holds_the_shortened_path(page, workbench):
    from workbench.planner.joint_path import path_length
    from workbench.planner.shortcut import shorten
    from workbench.trajectory.verify import verify_file

    ensure_reached(page, workbench)
    stepper = workbench.planner.stepper
    short = shorten(stepper.world, np.array(stepper.path), stepper.params, q_start=stepper.q_start,
                    q_goal=stepper.q_goal)
    assert short.length_rad < short.raw_length_rad
    before = workbench.planner.last_export
    workbench.export()
    assert workbench.wait_for(lambda: workbench.planner.last_export not in (None, before), timeout=30)
    import json

    doc = json.loads(Path(workbench.planner.last_export).read_text())
    positions = np.array([pt["positions"] for pt in doc["joint_trajectory"]["points"]])
    assert path_length(positions) == pytest.approx(short.length_rad, rel=1e-3)
    assert verify_file(workbench.planner.last_export).ok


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
    settle_camera(page)  # the scene load fitted the camera elsewhere
    gizmo = workbench.view.ghosts["start"].gizmo
    import viser.transforms as tf

    origin = np.asarray(gizmo.position)
    x_axis = tf.SO3(np.asarray(gizmo.wxyz)).as_matrix()[:, 0]
    q_before = workbench.planner.ghosts["start"].q.copy()
    x, y = _project(client.camera, origin + 0.8 * 0.14 * x_axis, page)  # on the gizmo's x arrow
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



# ---------------------------------------------------------------------------------------------- why
def choose(page, label: str, option: str) -> None:
    row_of(page, label).locator("input[role=combobox]").click(force=True)
    opt = page.get_by_role("option", name=option, exact=True)
    opt.wait_for(state="visible")
    opt.click(force=True)
    if opt.is_visible():
        page.keyboard.press("Escape")


def shot(page, name: str, *, show: str, viewport: tuple[int, int] = (1280, 800)) -> Path:
    """A screenshot under test-artifacts/, the panel scrolled so that ``show`` (a selector) is at the top."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    close_notifications(page)
    if viewport != (1280, 800):
        page.set_viewport_size({"width": viewport[0], "height": viewport[1]})
    page.locator(show).first.evaluate("el => el.scrollIntoView({block: 'start'})")
    page.mouse.move(5, 5)  # no tooltip
    time.sleep(1.5)  # let the last frame arrive and render
    out = ARTIFACTS / name
    page.screenshot(path=str(out))
    if viewport != (1280, 800):
        page.set_viewport_size({"width": 1280, "height": 800})
    assert out.stat().st_size > 20_000
    return out


def run_to_graph_search(page, workbench):
    """u_trap with d_i = 0.2 m dead-locks once (iteration ~73): Plan with "pause on graph search" checked."""
    workbench.reset()
    workbench.set_speed(200)
    workbench.set_params(d_i=0.2)
    workbench.sync()
    set_checkbox(page, "pause on graph search", True)
    assert workbench.wait_for(lambda: workbench.planner.auto_pause["graph"], timeout=10)
    click_button(page, "Plan")
    assert workbench.wait_for(lambda: workbench.planner.paused_by or (workbench.snapshot is not None
                                                                     and workbench.snapshot.done), timeout=60)
    workbench.sync()
    set_checkbox(page, "pause on graph search", False)


def test_default_speed_is_slow_enough_to_follow(workbench):
    from workbench.gui._panels import SPEED_DEFAULT

    assert workbench.panels.speed.value == SPEED_DEFAULT or workbench.planner.speed != SPEED_DEFAULT
    assert SPEED_DEFAULT <= 10  # u_trap's ~70 iterations last 7 s or more


def test_auto_pause_on_graph_search_and_screenshot(page, workbench):
    run_to_graph_search(page, workbench)
    planner = workbench.planner
    snap = workbench.snapshot
    assert "graph search" in planner.paused_by and not snap.done and not planner.running
    assert snap.graph is not None and len(snap.graph.level1) == 26
    assert planner.run.graph_iterations() == [snap.iteration]
    page.get_by_text("Auto-pause:").first.wait_for()
    ov = workbench.overlays
    assert ov.graph.graph is snap.graph and len(ov.graph_cells) >= 27  # the 26 cells and the centre
    chosen = [k for k, c in enumerate(snap.graph.cells) if c.chosen]
    assert chosen and ov.graph_cells[chosen[0]].color == (220, 0, 140)  # its own colour, outside the F scale
    labels = ov.visible_labels()
    from workbench.gui._labels import CameraView, boxes_now, overlapping

    client = next(iter(workbench.server.get_clients().values()))
    now = boxes_now(ov.placed, CameraView.of(client.camera))  # as the page's camera shows them
    assert len(labels) >= 1 and not overlapping(now), overlapping(now)
    page.get_by_role("button", name="graph", exact=True).click()  # "look at": frame the graph
    client = next(iter(workbench.server.get_clients().values()))
    centre = np.asarray(snap.graph.centre)
    assert workbench.wait_for(lambda: np.linalg.norm(np.asarray(client.camera.look_at) - centre) < 0.1, timeout=10)
    shot(page, "graph_search.png", show="xpath=//*[contains(text(),'Auto-pause')]/ancestor::p[1]")


def test_inspector_restores_an_iteration_with_a_graph(page, workbench):
    planner = workbench.planner
    if not planner.run.graph_iterations():
        run_to_graph_search(page, workbench)
    g = planner.run.graph_iterations()[0]
    workbench.set_speed(200)
    click_button(page, "Plan")  # run to the end: the inspector must show iteration g, not the last one
    last = workbench.wait_done(timeout=60)
    assert last.iteration > g
    # The page shows the end first: filled before, the slider would still hold g (its value when the run paused
    # there) and the same value is no change.
    page.get_by_text(f"Iteration: {last.iteration} (full, done)").first.wait_for()
    slider_row(page, "iteration").locator("input.mantine-NumberInput-input").fill(str(g))
    assert workbench.wait_for(lambda: planner.inspect == g, timeout=30)
    workbench.sync()
    snap = planner.run.at(g)
    assert snap.iteration == g and snap.graph is not None
    ov = workbench.overlays
    assert ov.graph.graph is snap.graph
    # Pairs and robot are those of iteration g.
    drawn = ov.pairs.count + ov.pairs_binding.count if ov.pairs.handle.visible or ov.pairs_binding.handle.visible \
        else 0
    assert drawn == snap.n_active
    assert snap.n_active != last.n_active or not np.allclose(snap.q, last.q)
    expected = planner._placements(np.asarray(snap.q)).position
    robot = np.array([h.position for h in workbench.view.robot.handles])
    assert np.allclose(robot[: len(expected)], expected, atol=1e-6)
    # The plot's cursor is at g.
    it, _, _, cursor = (np.asarray(a) for a in workbench.panels.plot.data)
    assert it[int(np.argmax(cursor))] == g
    # The page: mode of that iteration, 26 cell rows sorted by F with the chosen one marked.
    page.get_by_text(f"Inspecting: iteration {g}").first.wait_for()
    rows = page.locator("table.wb-cells tr[data-cell]")
    expect(rows).to_have_count(26)
    F = [float(t) if t not in ("inf", "nan", "\u2013") else np.inf for t in  # "\u2013": no configuration
         rows.locator("td:nth-child(4)").all_inner_texts()]
    assert F == sorted(F)
    chosen = [k for k, c in enumerate(snap.graph.cells) if c.chosen]
    if chosen and snap.graph.cells[chosen[0]].level == 1:
        expect(page.locator("table.wb-cells tr[data-chosen='1']")).to_have_count(1)
    expect(page.locator("table.wb-pairs tr[data-pair]")).to_have_count(min(snap.n_active, 12))
    page.get_by_text("Detector").first.wait_for()
    # Clicking a cell in the 3D view selects its row: frame the graph, click the farthest free cell's box.
    page.get_by_role("button", name="graph", exact=True).click()
    client = next(iter(workbench.server.get_clients().values()))
    centre = np.asarray(snap.graph.centre)
    assert workbench.wait_for(lambda: np.linalg.norm(np.asarray(client.camera.look_at) - centre) < 0.05, timeout=10)
    settle_camera(page)
    # The chosen cell first, then other first-level cells: the arm may hide a box from this viewpoint.
    level1 = [k for k, c in enumerate(snap.graph.cells) if c.level == 1 and c.status != "centre"]
    targets = (chosen[:1] + [k for k in level1 if k not in chosen[:1]])[:8]
    for target in targets:
        x, y = _project(client.camera, snap.graph.cells[target].position, page)
        page.mouse.click(x, y)
        if workbench.wait_for(lambda: planner.selected_cell is not None, timeout=5):
            break
    assert planner.selected_cell is not None, "a click on a graph cell must reach the planner thread"
    selected = planner.selected_cell
    if snap.graph.cells[selected].level == 1 and snap.graph.cells[selected].status != "centre":
        workbench.sync()
        assert f"data-cell='{selected}' data-selected='1'" in workbench.panels.inspector.content
        expect(page.locator(f"table.wb-cells tr[data-cell='{selected}'][data-selected='1']")).to_have_count(
            1, timeout=20_000)
    shot(page, "inspector.png", show=".wb-inspect-head", viewport=(1400, 1150))
    # Step from an inspected iteration moves the inspector one iteration on.
    click_button(page, "Step")
    assert workbench.wait_for(lambda: planner.inspect == g + 1 or (planner.inspect is None and g + 1 >= last.iteration),
                              timeout=10)


def test_plot_series_are_finite_and_drawn(page, workbench):
    data = [np.asarray(a) for a in workbench.panels.plot.data]
    assert len(data[0]) >= 2 and all(np.isfinite(a).all() for a in data), "uPlot's auto range breaks on NaN"
    plot = page.locator(".uplot").first
    plot.scroll_into_view_if_needed()
    png = plot.screenshot()
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    red = (np.abs(img[..., 0] - 200) < 40) & (img[..., 1] < 80) & (img[..., 2] < 80)
    assert red.sum() > 150, f"the min-distance series is not drawn ({red.sum()} red pixels)"


def test_gizmo_controls_hide_gizmos_only(page, workbench):
    view = workbench.view
    assert workbench.visible_gizmos() == ["start gizmo", "goal gizmo"]  # not one per obstacle
    name = view.obstacles[0].name
    choose(page, "move obstacle", name)
    assert workbench.wait_for(lambda: workbench.visible_gizmos() == ["start gizmo", "goal gizmo",
                                                                     f"obstacle {name}"], timeout=10)
    set_checkbox(page, "start/goal gizmos", False)
    choose(page, "move obstacle", "none")
    assert workbench.wait_for(lambda: workbench.visible_gizmos() == [], timeout=10)
    for o in view.obstacles:  # the obstacles themselves stay
        assert o.mesh.visible and not o.mesh.name.startswith(o.gizmo.name + "/")
    assert all(h.visible for g in view.ghosts.values() for h in g.robot.handles)
    set_checkbox(page, "start/goal gizmos", True)
    assert workbench.wait_for(lambda: len(workbench.visible_gizmos()) == 2, timeout=10)


def test_stale_messages_are_cleared(page, workbench):
    ensure_reached(page, workbench)
    message = workbench.panels.message
    assert "reached" in message.content
    click_button(page, "Reset")
    assert workbench.wait_for(lambda: message.content == "", timeout=10)
    expect(page.get_by_text("goal reached after")).to_have_count(0)
    # An invalid goal's error goes once the goal is valid again.
    q = workbench.planner.ghosts["goal"].q.copy()
    robot = workbench.planner.problem.world.robot
    workbench.post(__import__("workbench.gui._commands", fromlist=["x"]).SetGhostJoint(
        which="goal", index=0, value=float(robot.q_upper[0]) + 0.5))
    workbench.sync()
    click_button(page, "Plan")
    page.get_by_text("cannot plan").first.wait_for()
    from workbench.gui._commands import SetGhostJoint

    workbench.post(SetGhostJoint(which="goal", index=0, value=float(q[0])))
    workbench.sync()
    assert message.content == ""
    expect(page.get_by_text("cannot plan")).to_have_count(0)


def test_slider_labels_are_not_cut_off(page, workbench):
    for folder in ("Start joints", "Goal joints"):
        page.get_by_text(folder, exact=True).first.click()
    page.get_by_text("joint7", exact=True).first.wait_for()
    cut = page.evaluate("""() => [...document.querySelectorAll('label')]
        .filter(l => l.offsetParent !== null && l.scrollWidth > l.clientWidth + 1).map(l => l.textContent)""")
    assert cut == [], f"labels cut off: {cut}"
    for folder in ("Start joints", "Goal joints"):
        page.get_by_text(folder, exact=True).first.click()


def test_legend_colours_read_on_white(page):
    from workbench.gui import _palette as C

    for name in ("PAIR_NEAR", "PAIR_FAR", "VECTOR", "VECTOR_CHOSEN", "TRACE_LIVE", "SUBGOAL", "F_LOW", "F_HIGH",
                 "COLLISION", "UNREACHABLE", "TABU", "ESCAPE_TREE"):
        assert C.contrast_on_white(getattr(C, name)) >= 2.5, name
    assert C.SUBGOAL not in [tuple(int(v) for v in c) for c in C.f_rgb(np.linspace(0, 1, 50))]
    page.get_by_text("chosen cell, its A* path and the sub-goal").first.wait_for(state="attached")


def test_open_a_motionbenchmaker_problem_from_the_page(page, workbench):
    fits = workbench.camera_fits
    workbench.set_params(d_i=0.2)  # the scene's own values come back, and the log says so
    workbench.sync()
    box = row_of(page, "problem").locator("input")
    box.fill("tests/data/mbm/box.json#box/1")
    click_button(page, "Open problem")
    assert workbench.wait_for(lambda: workbench.planner.spec == "tests/data/mbm/box.json#box/1", timeout=60)
    workbench.sync()
    assert len(workbench.view.obstacles) == len(workbench.planner.problem.world.obstacles) > 0
    assert workbench.camera_fits > fits  # the camera fits the new scene
    page.get_by_text("parameters reset to the scene").first.wait_for()
    assert workbench.panels.mbm_family.value == "tests/data/mbm/box.json#box"
    # The family / index picker.
    row_of(page, "MBM index").locator("input").fill("2")
    assert workbench.wait_for(lambda: workbench.panels.problem.value.endswith("#box/2"), timeout=10)
    click_button(page, "Open MBM problem")
    assert workbench.wait_for(lambda: workbench.planner.spec.endswith("box.json#box/2"), timeout=60)
    # A MoveIt YAML from the scene dropdown.
    choose(page, "scene", "tests/data/mbm/moveit/box_scene0001.yaml")
    assert workbench.wait_for(lambda: workbench.planner.spec.endswith("box_scene0001.yaml"), timeout=60)
    # Upload takes a MotionBenchMaker file: stored under the export directory, its first problem opened, and its
    # family offered by the picker.
    data = Path(__file__).resolve().parent / "data" / "mbm" / "table_pick.json"
    page.locator("input[type=file]").first.set_input_files(str(data))
    assert workbench.wait_for(lambda: "#table_pick/" in workbench.planner.spec
                              and workbench.planner.spec.startswith(str(workbench.export_dir)), timeout=60)
    workbench.sync()
    assert any(f.startswith(str(workbench.export_dir)) for f in workbench.panels.mbm_family.options)
    workbench.load_scene(SCENE)
    workbench.sync()


def test_two_runs_kept_listed_and_compared(page, workbench):
    workbench.set_speed(300)
    workbench.post(__import__("workbench.gui._commands", fromlist=["x"]).ClearRuns())
    for method in ("constraints", "full"):
        workbench.set_method(method)
        workbench.sync()
        click_button(page, "Plan")
        workbench.wait_done(timeout=60)
        workbench.sync()
    runs = workbench.runs
    assert [r.method for r in runs] == ["constraints", "full"]
    assert runs[0].mode == "failed" and runs[1].mode == "reached"
    rows = page.locator("table.wb-runs th[data-run]")  # one column per run
    expect(rows).to_have_count(2)
    assert workbench.overlays.runs.visible_numbers() == [r.number for r in runs]
    set_checkbox(page, f"{runs[0].number} constraints", False)  # a run's trace can be hidden
    assert workbench.wait_for(lambda: workbench.overlays.runs.visible_numbers() == [runs[1].number], timeout=10)
    set_checkbox(page, f"{runs[0].number} constraints", True)
    assert workbench.wait_for(lambda: len(workbench.overlays.runs.visible_numbers()) == 2, timeout=10)
    page.get_by_role("button", name="scene", exact=True).click()  # look at the whole scene
    shot(page, "two_runs.png", show="xpath=//button[normalize-space(.)='Compare methods']", viewport=(1280, 900))
    from workbench.planner.params import METHODS

    click_button(page, "Compare methods")
    assert workbench.wait_for(lambda: len(workbench.runs) >= 2 + len(METHODS) and workbench.planner.compare is None,
                              timeout=180)
    compared = [r for r in workbench.runs if r.compared]
    assert [r.method for r in compared] == list(METHODS)
    expect(rows).to_have_count(min(len(workbench.runs), 8))
    workbench.set_method("full")
    workbench.sync()


def test_long_runs_keep_light_history():
    """Thousands of iterations: plain snapshots are thinned, every event / graph snapshot is kept, and any
    iteration maps to the nearest kept one before it."""
    import dataclasses

    from workbench.gui._history import RunHistory
    from workbench.planner.drivers import make_stepper
    from workbench.planner.snapshot import Event
    from workbench.problem import load_problem

    pr = load_problem(SCENE)
    s = make_stepper(pr.world, pr.start.q, pr.goal.q, params=pr.params, method="constraints")
    base = [s.snapshot] + [s.step() for _ in range(20)]
    hist = RunHistory(max_kept=200)
    marked = set()
    for i in range(5000):
        snap = dataclasses.replace(base[1 + i % 20], iteration=i, events=())
        if i % 997 == 0:
            snap = dataclasses.replace(snap, events=(Event(i, "qp_relaxed", "marked"),))
            marked.add(i)
        hist.add(snap)
    assert len(hist) <= 400
    kept = {hist.at(i).iteration for i in range(5000)}
    assert marked <= kept and hist.at(4999).iteration == 4999
    assert all(hist.at(i).iteration <= i for i in range(0, 5000, 37))
    it, d, n, c = hist.plot(cursor=1234, d_cap_m=0.1)
    assert len(it) <= 600 and all(np.isfinite(a).all() for a in (it, d, n, c)) and c.sum() == 1


def test_paper_preset_from_the_page(page, workbench):
    """The preset dropdown gives the paper's literal reading and "default" undoes it."""
    choose(page, "preset", "paper")
    assert workbench.wait_for(lambda: workbench.planner.params.facet_reading == "active", timeout=15)
    p = workbench.planner.params
    assert p.facet_null_space_goal == 0.0 and p.max_deadlocks == 0 and p.progress_window == 0
    choose(page, "preset", "default")
    assert workbench.wait_for(lambda: workbench.planner.params.facet_reading == "binding", timeout=15)
    assert workbench.planner.params.max_deadlocks == 60

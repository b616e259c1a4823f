"""The page tells the paper's story by itself and stays live while it plans (headless Debian chromium, software
WebGL, 1400x900).

- Story mode: Plan with the defaults on paper_insertion pauses at the first dead-lock, the local graph, each
  sub-goal reached and the goal; each moment has a narration line and a Continue button, the camera frames it and
  goes back; labels never overlap. A screenshot of each moment goes to test-artifacts/.
- Live: on box.json#box/1 the page keeps at least half its idle frame rate while it plans, and a click and a
  slider change show within 0.5 s (figures printed: run with -s).
- Next event and Finish; Finish on box/1 full ends within 2x the command line's plan time.
- The runs table after Compare methods (screenshot), and the stale texts of the page.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np
import pytest
from browser_support import (FRAME_RATE_JS, browser, close_notifications, free_port,  # noqa: F401
                             page_latency_s, wait_settled)
from playwright.sync_api import expect

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"
VIEWPORT = {"width": 1400, "height": 900}
TIMEOUT_MS = 90_000
BOX1 = "tests/data/mbm/box.json#box/1"
LATENCY_S = 0.5  # a click or a slider change shows within this
MIN_FPS_RATIO = 0.5  # frame rate while planning / idle
expect.set_options(timeout=30_000)


@pytest.fixture(scope="module")
def wb(tmp_path_factory):
    from workbench.gui import Workbench

    w = Workbench(scene="paper_insertion.toml", host="127.0.0.1", port=free_port(),
                  export_dir=tmp_path_factory.mktemp("exports"))
    w.start()
    yield w
    w.stop()


@pytest.fixture(scope="module")
def page(browser, wb):
    page = browser.new_page(viewport=VIEWPORT, accept_downloads=True)
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(wb.url)
    page.wait_for_selector("canvas")
    page.get_by_text("Mode:").first.wait_for()
    wait_settled(page, min_fps=8.0, required=False)
    yield page
    page.close()


def click(page, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click()


def client_camera(wb):
    return next(iter(wb.server.get_clients().values())).camera


def screenshot(page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    close_notifications(page)  # the browser's "software WebGL" notice
    page.mouse.move(5, 5)
    time.sleep(1.0)  # the last update renders
    for _ in range(2):
        page.evaluate(FRAME_RATE_JS, 300)
    out = ARTIFACTS / name
    page.screenshot(path=str(out))
    assert out.stat().st_size > 20_000
    return out


def fps(page, ms: int = 2000) -> float:
    return float(page.evaluate(FRAME_RATE_JS, ms))


def load(page, wb, spec: str) -> None:
    wb.load_scene(spec)
    wb.sync(timeout=120)
    assert wb.planner.spec == spec
    wait_settled(page, min_fps=8.0, required=False)


# ---------------------------------------------------------------------------------------------- 1. story mode
def test_story_pauses_at_each_moment_of_the_method(page, wb):
    from workbench.gui._labels import CameraView, boxes_now, overlapping
    from workbench.gui._story import DEADLOCK, GOAL, GRAPH, SUBGOAL_REACHED

    planner = wb.planner
    assert planner.story.enabled and wb.panels.story_enabled.value  # on by default for a shipped scene
    expect(page.get_by_text("Story mode").first).to_be_visible()
    before = np.array(client_camera(wb).look_at)
    click(page, "Plan")
    seen = []
    previous = None
    for _ in range(12):
        assert wb.wait_for(lambda: planner.moment is not None and planner.moment is not previous, timeout=120), \
            f"no story moment after {seen}"
        wb.sync()
        m = previous = planner.moment
        seen.append(m.kind)
        assert not planner.running
        # The narration and Continue are on the page; the camera frames the moment.
        page.get_by_text(m.narration[:40]).first.wait_for()
        expect(page.get_by_role("button", name="Continue", exact=True)).to_be_enabled()
        cam = client_camera(wb)
        assert wb.wait_for(lambda: np.linalg.norm(np.asarray(cam.look_at) - np.asarray(m.focus_centre)) < 0.05,
                           timeout=10)
        if m.kind == DEADLOCK:
            verdict = planner.run.latest.detector.verdict
            assert verdict and verdict in m.narration and "section 3.1" in m.narration
        if m.kind == GRAPH:
            graph = planner.run.latest.graph
            chosen = next(c for c in graph.cells if c.chosen)
            texts = [p.text for p in wb.overlays.placed]
            assert any(t.startswith("sub-goal: F") and f"g {chosen.g:.3f}" in t and f"h {chosen.h:.3f}" in t
                       for t in texts), texts
            assert sum(t.startswith("F ") for t in texts) >= 3, texts  # F of the cells, legible in 3D
            assert "F = g + h" in m.narration and f"{chosen.F:.3f}" in m.narration
            # The page holds the chosen cell's box and the A* path.
            assert wb.overlays.graph.path.count >= 1 and wb.overlays.graph.path.handle.visible
        # Labels never overlap on the page: their boxes, projected with the camera the page reports now (after
        # the story moved it), are apart. Laid out for a stale camera they would not be.
        def apart() -> bool:
            view = CameraView.of(client_camera(wb))
            now = boxes_now(wb.overlays.placed, view) if view is not None else []
            return len(now) == len(wb.overlays.placed) >= 1 and not overlapping(now)

        assert wb.wait_for(apart, timeout=5), overlapping(boxes_now(wb.overlays.placed,
                                                                    CameraView.of(client_camera(wb))))
        screenshot(page, f"story_{len(seen)}_{m.kind.replace(' ', '_')}.png")
        click(page, "Continue")
        if m.kind == GOAL:
            break
    assert seen[0] == DEADLOCK and seen[1] == GRAPH and SUBGOAL_REACHED in seen and seen[-1] == GOAL, seen
    assert planner.stepper.snapshot.mode == "reached"
    # The camera goes back to where it was before the story moved it.
    cam = client_camera(wb)
    assert wb.wait_for(lambda: np.linalg.norm(np.asarray(cam.look_at) - before) < 0.05, timeout=10)
    assert wb.wait_for(lambda: planner.moment is None, timeout=10)
    expect(page.get_by_role("button", name="Continue", exact=True)).to_be_disabled()


def test_story_checkbox_turns_it_off(page, wb):
    planner = wb.planner
    click(page, "Reset")
    wb.sync()
    page.get_by_text("story mode", exact=True).first.click()
    assert wb.wait_for(lambda: planner.story.enabled is False, timeout=10)
    wb.set_speed(300)
    click(page, "Plan")
    snap = wb.wait_done(timeout=60)
    assert snap.mode == "reached" and planner.moment is None and planner.story.told == []
    page.get_by_text("story mode", exact=True).first.click()
    assert wb.wait_for(lambda: planner.story.enabled is True, timeout=10)
    wb.set_speed(8)


# ---------------------------------------------------------------------------------------------- 2. live while planning
def test_page_stays_live_while_planning(page, wb, capsys):
    from workbench.gui._planner_thread import shipped_scene

    assert shipped_scene("paper_insertion.toml") and shipped_scene("scenes/u_trap.toml")
    assert not shipped_scene(BOX1)  # story mode is on by default for the shipped scenes only
    load(page, wb, BOX1)
    planner = wb.planner
    wb.set_story(False)  # the user turned it on in the test before
    wb.set_speed(8)  # the default
    click(page, "Reset")
    wb.sync()
    time.sleep(1.0)
    idle = statistics.median(fps(page) for _ in range(3))
    click(page, "Plan")
    time.sleep(1.0)
    running = statistics.median(fps(page) for _ in range(4))
    assert planner.running and planner.iteration > 10
    # A slider change: posted from the page, the page says at which iteration the planner applied it.
    latencies = []
    box = page.locator("xpath=//label[normalize-space(.)='xi']/ancestor::div[contains(@class,"
                       "'mantine-Flex-root')][1]").locator("input.mantine-NumberInput-input")
    for value in ("0.021", "0.022", "0.023"):
        latencies.append(page_latency_s(page, f"xi {float(value):g} m/it",
                                        lambda: (box.fill(value), box.press("Enter"))))
        assert wb.wait_for(lambda: planner.stepper.params.xi_m == float(value), timeout=10)
    assert planner.param_log, "the planner applies a parameter posted during the run"
    posted, applied = planner.param_log[-1]
    assert applied >= posted
    page.get_by_text("Applied by the planner at iteration").first.wait_for()
    # A click: Pause shows as paused.
    pause_s = page_latency_s(page, "full, paused)", lambda: click(page, "Pause"))
    with capsys.disabled():  # the figures go to the test's output, captured or not
        print(f"\nFRAME RATE idle {idle:.1f}/s, planning {running:.1f}/s ({running / idle:.0%}); "
              f"slider change shown in {', '.join(f'{x:.2f}' for x in latencies)} s; Pause shown in {pause_s:.2f} s")
    assert running >= MIN_FPS_RATIO * idle, f"planning {running:.1f} frames/s against {idle:.1f} idle"
    assert statistics.median(latencies) <= LATENCY_S, latencies
    assert pause_s <= LATENCY_S
    # An update that only changes poses moves existing nodes: the graph's boxes are a pool.
    graphs = set()
    for _ in range(6):  # Next event until two different graphs have been drawn
        n = len(wb.messages)
        click(page, "Next event")
        assert wb.wait_for(lambda: any(t.startswith("next event:") or "(next event:" in t
                                       for _, t in wb.messages[n:]), timeout=60)
        wb.sync()
        if wb.overlays.graph.graph is not None:
            graphs.add(id(wb.overlays.graph.graph))
        if len(graphs) >= 2 or planner.stepper.done:
            break
    assert len(graphs) >= 2, "box/1 has several dead-locks"
    assert wb.overlays.graph.boxes_created <= 28  # the pool: 26 cells, the centre, a chosen cell of a wider level


# ---------------------------------------------------------------------------------------------- 3. next event, finish
def test_next_event_and_finish(page, wb, capsys):
    from workbench.planner.run import plan
    from workbench.problem import load_problem

    planner = wb.planner
    click(page, "Reset")
    assert wb.wait_for(lambda: planner.stepper is None, timeout=30)
    n = len(wb.messages)
    click(page, "Next event")
    assert wb.wait_for(lambda: any(t.startswith("next event:") for _, t in wb.messages[n:]), timeout=60)
    wb.sync()
    snap = planner.run.latest
    assert {e.kind for e in snap.events} & {"deadlock", "graph", "subgoal_reached", "reached", "failed"}
    stopped = snap.iteration
    page.get_by_text(f"Iteration: {stopped} (full, paused)").first.wait_for()  # the page drew where it stopped
    assert wb.overlays.renders > 0 and wb.view.robot is not None
    expected = planner._placements(np.asarray(snap.q)).position
    robot = np.array([h.position for h in wb.view.robot.handles])
    assert np.allclose(robot[: len(expected)], expected, atol=1e-6)
    # The command line's plan time, measured in this run (the scene's own parameters: the test before changed xi).
    click(page, "Reload scene")
    assert wb.wait_for(lambda: planner.params.xi_m == planner.scene_params.xi_m and planner.stepper is None,
                       timeout=60)
    wb.sync()
    problem = load_problem(BOX1)
    cli = plan(problem, method="full", verify=False).stats["plan_time_s"]
    click(page, "Reset")
    assert wb.wait_for(lambda: planner.stepper is None, timeout=30)
    # Timed on the page's clock, from the click to the page showing the end (as the slider and Pause latencies).
    shown_s = page_latency_s(page, "Mode: reached", lambda: click(page, "Finish"))
    wb.sync()
    stepping = planner.finish_times_s[-1]
    with capsys.disabled():
        print(f"\nFINISH box/1 full: {planner.iteration} iterations; stepping {stepping:.2f} s, shown on the page "
              f"after {shown_s:.2f} s; the command line's plan time {cli:.2f} s")
    assert planner.stepper.snapshot.mode == "reached" and planner.iteration > 1000
    assert shown_s <= 2.0 * cli, (shown_s, cli)
    # Every iteration stays for scrubbing.
    assert len(planner.run) == planner.iteration + 1
    mid = stopped + 7
    wb.inspect(mid)
    wb.sync()
    assert planner.run.at(mid).iteration == mid
    page.get_by_text(f"Inspecting: iteration {mid}").first.wait_for()


# ---------------------------------------------------------------------------------------------- 4. runs table
def test_runs_table_after_compare_methods(page, wb):
    planner = wb.planner
    load(page, wb, "u_trap.toml")
    wb.set_story(False)
    wb.post(__import__("workbench.gui._commands", fromlist=["x"]).ClearRuns())
    wb.set_speed(500)
    for _ in range(2):  # an identical re-run is told apart
        n = len(wb.runs)
        click(page, "Reset")
        assert wb.wait_for(lambda: planner.stepper is None, timeout=30)
        click(page, "Finish")
        assert wb.wait_for(lambda: len(wb.runs) == n + 1, timeout=60)
    assert wb.runs[-1].versus == f"re-run of #{wb.runs[-2].number}"
    click(page, "Compare methods")
    from workbench.planner.params import METHODS

    assert wb.wait_for(lambda: planner.compare is None and sum(r.compared for r in wb.runs) == len(METHODS),
                       timeout=240)
    assert wb.wait_for(lambda: not any(r.duration_pending for r in wb.runs), timeout=120)
    wb.sync()
    table = page.locator("table.wb-runs").first
    for row in ("result", "iterations", "dead-locks", "sub-goals", "path length, rad", "trajectory, s",
                "planning time, s", "min clearance, mm", "versus"):
        expect(table.locator(f"tr[data-row='{row}']")).to_have_count(1)
    expect(page.locator("table.wb-runs th[data-run]")).to_have_count(min(len(wb.runs), 8))
    reached = [r for r in wb.runs if r.mode == "reached"]
    assert len(reached) >= 2
    best_path = min(r.path_length_rad for r in reached)
    if any(r.path_length_rad != best_path for r in reached):
        star = page.locator("table.wb-runs tr[data-row='path length, rad'] b[data-best='1']")
        expect(star.first).to_contain_text(f"{best_path:.2f}")
    # Each block of the table fits the panel: no run's column is cut off.
    panel = page.locator("table.wb-runs").first.locator("xpath=ancestor::div[1]").bounding_box()
    for k in range(page.locator("table.wb-runs").count()):
        t = page.locator("table.wb-runs").nth(k).bounding_box()
        assert t["x"] + t["width"] <= panel["x"] + panel["width"] + 1.0, (t, panel)
    assert all(np.isfinite(r.duration_s) and r.duration_s > 0 for r in reached)
    # Legible: the figures of a row do not run together (every cell has its own box, none clipped).
    cells = table.locator("tr[data-row='iterations'] td")
    boxes = [cells.nth(k).bounding_box() for k in range(cells.count())]
    for a, b in zip(boxes, boxes[1:]):
        assert b["x"] >= a["x"] + a["width"] - 0.5
    page.locator("xpath=//button[normalize-space(.)='Compare methods']").first.evaluate(
        "el => el.scrollIntoView({block: 'start'})")
    screenshot(page, "runs_table_after_compare.png")
    wb.set_story(True)


# ---------------------------------------------------------------------------------------------- 5. stale text
def test_refused_message_goes_with_the_next_valid_change(page, wb):
    from workbench.gui._commands import SetParams

    wb.post(SetParams(changes={"d_s_m": 0.5}))
    wb.sync()
    page.get_by_text("Refused:").first.wait_for()
    wb.post(SetParams(changes={"xi_m": 0.02}))
    wb.sync()
    expect(page.get_by_text("Refused:")).to_have_count(0)
    assert "Refused" not in wb.panels.param_status.content and "Refused" not in wb.panels.message.content


def test_iteration_slider_resets_with_the_run(page, wb):
    planner = wb.planner
    wb.set_speed(500)
    click(page, "Reset")
    assert wb.wait_for(lambda: planner.stepper is None, timeout=30)
    click(page, "Finish")
    assert wb.wait_for(lambda: planner.stepper is not None and planner.stepper.done and planner.fast is None,
                       timeout=60)
    wb.sync()
    assert wb.panels.replay.max == planner.iteration > 1
    click(page, "Reset")
    assert wb.wait_for(lambda: planner.stepper is None, timeout=30)
    wb.sync()
    assert wb.panels.replay.max == 1 and wb.panels.replay.value == 0
    slider = page.locator("xpath=//label[normalize-space(.)='iteration']/ancestor::div[contains(@class,"
                          "'mantine-Flex-root')][1]").locator("[role=slider]")
    expect(slider).to_have_attribute("aria-valuemax", "1")


def test_reload_restores_an_edited_scene(page, wb):
    from workbench.gui._commands import SetGhostJoint

    planner = wb.planner
    q0 = planner.ghosts["start"].q.copy()
    wb.post(SetGhostJoint(which="start", index=0, value=float(q0[0]) + 0.2))
    wb.sync()
    assert not np.allclose(planner.ghosts["start"].q, q0)
    click(page, "Reload scene")
    assert wb.wait_for(lambda: np.allclose(planner.ghosts["start"].q, q0), timeout=60)
    page.get_by_text("reloaded").first.wait_for()


def test_cells_without_a_configuration_show_no_figures(page, wb):
    from workbench.gui._history import GraphSpan
    from workbench.gui._inspector import NOT_EVALUATED, graph_html

    planner = wb.planner
    click(page, "Reset")
    assert wb.wait_for(lambda: planner.stepper is None, timeout=30)
    wb.set_story(False)
    click(page, "Finish")
    assert wb.wait_for(lambda: planner.stepper is not None and planner.stepper.done and planner.fast is None,
                       timeout=60)
    wb.sync()
    spans = planner.run.spans
    assert spans
    unreachable = [(s, c) for s in spans for c in s.graph.level1 if c.status in ("unreachable", "tabu")]
    graph = spans[0].graph
    if unreachable:
        span, cell = unreachable[0]
        wb.inspect(span.start)
        wb.sync()
        page.get_by_text(f"Inspecting: iteration {span.start}").first.wait_for()
        row = page.locator("table.wb-cells tr[data-cell]", has_text=cell.status).first
        expect(row).to_contain_text("\u2013")
        assert "0.000" not in row.inner_text()
    else:  # this scene's graphs reach every cell: check the rule on a cell that has no configuration
        import dataclasses

        cell = dataclasses.replace(graph.level1[0], status="unreachable", q=None, g=0.0, h=1.0, k=0)
        cells = tuple(cell if c is graph.level1[0] else c for c in graph.cells)
        fake = dataclasses.replace(graph, cells=cells)
        text = graph_html(GraphSpan(fake, 1), 1, None)
        assert NOT_EVALUATED in text
    wb.set_story(True)


def test_escape_end_and_counts_read_right(page, wb):
    planner = wb.planner
    wb.set_method("escape")
    wb.sync()
    click(page, "Finish")
    assert wb.wait_for(lambda: planner.stepper is not None and planner.stepper.method == "escape"
                       and planner.stepper.done and planner.fast is None, timeout=120)
    wb.sync()
    snap = planner.stepper.snapshot
    assert snap.mode in ("reached", "failed")
    page.get_by_text(f"Iteration: {snap.iteration} (escape, done)").first.wait_for()
    assert "inf" not in wb.panels.mode.content, wb.panels.mode.content
    expect(page.get_by_text("closest inf")).to_have_count(0)
    expect(page.get_by_text("closest -inf")).to_have_count(0)
    wb.set_method("full")
    wb.sync()


def test_save_scene_downloads_the_toml(page, wb):
    with page.expect_download(timeout=60_000) as info:
        click(page, "Save scene")
    download = info.value
    assert download.suggested_filename.endswith(".toml")
    text = Path(download.path()).read_text()
    assert "[[obstacles]]" in text or "obstacles" in text
    assert wb.planner.last_saved_scene is not None and wb.planner.last_saved_scene.is_file()

"""The page's pure logic, without a browser: label layout, the story's moments, fast-forward stops, the runs
table's figures."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from workbench.gui._fastforward import FINISH, NEXT_EVENT, FastForward
from workbench.gui._labels import CameraView, Placed, Wish, box_size_px, candidates, layout, overlapping
from workbench.gui._runs import best_numbers, runs_html, versus
from workbench.gui._story import DEADLOCK, GOAL, GRAPH, SUBGOAL_REACHED, Story


def camera(position=(1.0, -1.0, 0.8), look_at=(0.0, 0.0, 0.3)) -> CameraView:
    """A camera looking at ``look_at`` (OpenCV axes: +z forward, +y down), 800x600, 50 deg vertical."""
    import viser.transforms as tf

    p, t = np.asarray(position, float), np.asarray(look_at, float)
    z = (t - p) / np.linalg.norm(t - p)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    wxyz = tf.SO3.from_matrix(np.stack([x, y, z], axis=1)).wxyz
    return CameraView(p, np.asarray(wxyz), math.radians(50.0), 800.0, 600.0)


def test_projection_matches_viser_transforms_and_round_trips():
    import viser.transforms as tf

    cam = camera()
    R = tf.SO3(cam.wxyz).as_matrix()
    assert np.allclose(cam.rotation(), R, atol=1e-12)
    x, y, depth = cam.project(np.array([0.0, 0.0, 0.3]))
    assert abs(x - 400.0) < 1e-6 and abs(y - 300.0) < 1e-6 and depth > 0
    p = np.array([0.1, 0.05, 0.2])
    x0, y0, _ = cam.project(p)
    q = cam.unproject_offset(p, 30.0, -12.0)
    x1, y1, _ = cam.project(q)
    assert abs(x1 - x0 - 30.0) < 1e-6 and abs(y1 - y0 + 12.0) < 1e-6
    assert cam.project(np.array([3.0, -3.0, 2.0])) is None  # behind the camera


def test_layout_never_overlaps_and_keeps_the_important_labels():
    cam = camera()
    rng = np.random.default_rng(3)
    centre = np.array([0.0, 0.0, 0.3])
    wishes = [Wish("sub-goal: F 0.664 = g 0.368 + h 0.296 (k 1)", centre, 0.0),
              Wish("closest 12.0 mm", centre + [0.005, 0, 0], 1.0)]
    wishes += [Wish(f"F {1 + k / 100:.2f}", centre + rng.uniform(-0.06, 0.06, 3), 2.0 + k) for k in range(26)]
    placed = layout(wishes, cam, max_labels=30)
    assert not overlapping(placed)
    texts = [p.text for p in placed]
    assert texts[0].startswith("sub-goal") and "closest 12.0 mm" in texts  # moved beside, not dropped
    assert len(placed) < len(wishes)  # the lesser F labels are dropped where they would overlap
    # A dropped label had no free place: each of its five places overlaps a kept label or leaves the image.
    kept = {p.text for p in placed}
    for w in wishes:
        if w.text not in kept:
            x, y, _ = cam.project(w.anchor)
            bw, bh = box_size_px(w.text, w.scale)
            for _, rect in candidates(x, y, bw, bh):
                outside = rect[0] < 0 or rect[1] < 0 or rect[2] > 800 or rect[3] > 600
                probe = Placed(w.text, w.anchor, w.scale, rect)
                assert outside or overlapping([probe, *placed]), (w.text, rect)
    for p in placed:  # every box inside the image
        assert p.rect[0] >= 0 and p.rect[1] >= 0 and p.rect[2] <= 800 and p.rect[3] <= 600
    w, h = box_size_px("closest 12.0 mm", 1.0)
    assert w > h > 12.0


def test_layout_without_a_camera_separates_anchors():
    placed = layout([Wish("a", np.zeros(3), 0), Wish("b", np.array([0.01, 0, 0]), 1),
                     Wish("c", np.array([0.2, 0, 0]), 2)], None, max_labels=5)
    assert [p.text for p in placed] == ["a", "c"]


@pytest.fixture(scope="module")
def u_trap_run():
    from workbench.planner.drivers import make_stepper
    from workbench.problem import load_problem

    problem = load_problem("scenes/u_trap.toml")
    stepper = make_stepper(problem.world, problem.start.q, problem.goal.q, params=problem.params, method="full")
    snaps = [stepper.snapshot]
    while not stepper.done:
        snaps.append(stepper.step())
    return stepper, snaps


def test_story_tells_each_moment_once_in_order(u_trap_run):
    stepper, snaps = u_trap_run
    story = Story(enabled=True)
    told = [m for s in snaps for m in story.moments(s)]
    kinds = [m.kind for m in told]
    assert kinds == [DEADLOCK, GRAPH, SUBGOAL_REACHED, GOAL], kinds
    dead = told[0]
    d = next(s for s in snaps if s.iteration == dead.iteration).detector
    assert d.verdict in dead.narration and f"{d.window} iterations" in dead.narration
    graph = next(s for s in snaps if s.graph is not None).graph
    chosen = next(c for c in graph.cells if c.chosen)
    assert f"F {chosen.F:.3f} = g {chosen.g:.3f} + h {chosen.h:.3f}" in told[1].narration
    assert "1 dead-lock and 1 sub-goal." in told[-1].narration  # singulars
    assert all(m.focus_radius_m > 0 and np.isfinite(m.focus_centre).all() for m in told)
    off = Story(enabled=False)
    assert [m for s in snaps for m in off.moments(s)] == [] and off.deadlocks == stepper.deadlocks


def test_fast_forward_stops(u_trap_run):
    _, snaps = u_trap_run
    it = iter(snaps[1:])
    ff = FastForward(goal=NEXT_EVENT, from_iteration=0)
    stop = None
    while stop is None and ff.stopped is None:
        stop = ff.work(lambda: next(it, None), slice_s=10.0)
    assert stop is not None and {e.kind for e in stop.events} & {"deadlock", "graph"}
    it = iter(snaps[1:])
    ff = FastForward(goal=FINISH, from_iteration=0)
    stop = ff.work(lambda: next(it, None), slice_s=10.0)
    assert stop is not None and stop.done and ff.steps == len(snaps) - 1
    assert "stopped at iteration" in ff.summary(stop)


def test_runs_best_and_what_changed(u_trap_run):
    from workbench.gui._runs import summarise

    stepper, snaps = u_trap_run
    trace = np.array([s.ee_position for s in snaps])
    a = summarise(stepper, number=1, base=stepper.params, trace=trace, time_s=0.02, duration_s=4.0)
    b = summarise(stepper, number=2, base=stepper.params, trace=trace, time_s=0.01, duration_s=4.0, previous=a)
    assert a.versus == "first run" and b.versus == "re-run of #1"
    assert a.path_length_rad > 0
    best = best_numbers((a, b))
    assert best["planning time, s"] == {2} and best["iterations"] == set()  # a tie of all tells nothing
    c = dataclasses.replace(b, number=3, setup=(b.setup[0], tuple((k, 0.5 if k == "xi_m" else v)
                                                                   for k, v in b.setup[1]), *b.setup[2:]))
    assert versus(c.setup, b) == f"xi_m {stepper.params.xi_m:g}->0.5"
    html = runs_html((a, b, c))
    assert html.count("<table class='wb-runs'") == 1 and "re-run of #1" in html
    assert html.count("data-best='1'") == 2  # planning time only (b and c share it): the rest are ties of all


def test_escape_counts_are_singular_and_plural():
    from workbench.gui._inspector import escape_html
    from workbench.planner.snapshot import EscapeView

    class Snap:  # the one field escape_html reads
        def __init__(self, escape):
            self.escape = escape

    one = escape_html(Snap(EscapeView(subgoals_q=(np.zeros(7),), deadlocks=((0.0, 0.0, 0.0),),
                                      nodes=np.zeros((1, 3)))))
    assert "1 sub-goal " in one and "1 dead-lock " in one and "1 node " in one and "sub-goals" not in one
    two = escape_html(Snap(EscapeView(subgoals_q=(np.zeros(7),) * 2, nodes=np.zeros((2, 3)))))
    assert "2 sub-goals" in two and "0 dead-locks" in two and "2 nodes" in two

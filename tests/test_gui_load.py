"""Load test of the browser workbench: two browser contexts (two viser clients, only one of them rendering the 3D
view) on one in-process Workbench send a few hundred events while plans run, then a final Plan on u_trap must
still reach the goal.

The events are chosen, not just many: every kind the page offers occurs several times (each parameter slider,
valid and refused values such as d_s >= d_i; Plan/Pause/Step/Reset; the inspector's iteration slider while a plan
runs; auto-pause and display checkboxes; "look at"; method and scene dropdowns; Compare methods), in a seeded
random order, through the page (Playwright actions and batches of DOM events); the same kinds plus start/goal and
obstacle gizmo moves, graph-cell selections and inspections through the Workbench API (dragging a gizmo in
SwiftShader is too slow for a load test). The hidden-canvas client costs the CPU almost nothing: a second
rendering page on two cores only slowed every action down without exercising anything more of the server.
Checked: the server stays up (pages answer, the planner thread is alive, no internal error), every plan that ended
is in one of ``snapshot.MODES``, no snapshot ever has a NaN in q, resident memory growth stays under 300 MB.
Figures are printed (run with ``-s``); docs/reliability.md quotes them.
"""

from __future__ import annotations

import collections
import math
import random
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from browser_support import row_of, SCENE, browser, wait_settled, workbench  # noqa: F401  (pytest fixtures)

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TIMEOUT_MS = 30_000
OPEN_TIMEOUT_MS = 4 * TIMEOUT_MS  # a page's first load and first answers
N_CLIENTS = 2  # the first renders, the second has a hidden canvas
MIN_EVENTS = 360
MIN_PAGE_EVENTS = 120
TARGET_PAGE_EVENTS = 170  # sent, so that the 120 that must arrive as commands do: some events send nothing by design
BATCH_SIZE = 10  # DOM events per page round-trip (the hidden-canvas client)
RENDER_BATCH_SIZE = 4  # the rendering client's batches: small, a software-rendered page on a busy CPU may take
RENDER_CLIENT_EVERY = 8  # seconds per event; it sends one every eighth round
API_PER_PAGE_EVENT = 1.5  # API events sent after each page event
MAX_SCENE_SWITCHES = 5  # each one rebuilds the obstacles on every client
MAX_COMPARES = 2  # each one runs every method on the problem
EVENT_PHASE_LIMIT_S = 180.0  # a backstop: the phase ends on its event counts (a slow VM sent 107 page events in 60 s)
MAX_RSS_GROWTH_MB = 300.0
METHODS = ("full", "constraints", "apf")
SLIDERS = {"xi": ("xi_m", 0.001, 0.10, 0.001), "d_i": ("d_i_m", 0.02, 0.40, 0.005),
           "d_s": ("d_s_m", 0.0, 0.10, 0.001), "zeta": ("zeta", 0.1, 10.0, 0.1),
           "step": ("step_rad", 0.005, 0.20, 0.005), "cell": ("graph_cell_m", 0.01, 0.20, 0.005)}


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS in /proc/self/status")


# ---------------------------------------------------------------------------------------------- instrumentation
class Monitor:
    """Counts plans and checks every snapshot the stepper produces (on the planner thread)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.steps = 0
        self.nan_snapshots: list[str] = []
        self.bad_modes: list[str] = []
        self.plans_started = 0
        self.plans_refused = 0
        self.plans_ended = 0
        self.ended_modes: collections.Counter[str] = collections.Counter()
        self.modes_seen: collections.Counter[str] = collections.Counter()
        self.received: collections.Counter[str] = collections.Counter()  # commands posted by page callbacks
        self.internal_errors: list[str] = []
        self.refused_params = 0

    def wrap(self, monkeypatch, wb) -> None:
        from workbench.planner import snapshot as S
        from workbench.planner.stepper import Stepper

        real_step = Stepper.step
        mon = self

        def step(self_):
            snap = real_step(self_)
            with mon.lock:
                mon.steps += 1
                mon.modes_seen[snap.mode] += 1
                if not np.all(np.isfinite(np.asarray(snap.q))) or not np.all(np.isfinite(self_.q)):
                    mon.nan_snapshots.append(f"{self_.method} iteration {snap.iteration}: {snap.q}")
                if snap.mode not in S.MODES:
                    mon.bad_modes.append(snap.mode)
                if snap.done and not getattr(self_, "_load_test_ended", False):
                    self_._load_test_ended = True
                    mon.plans_ended += 1
                    mon.ended_modes[snap.mode] += 1
            return snap

        monkeypatch.setattr(Stepper, "step", step)

        planner = wb.planner
        real_new = planner._new_stepper

        def new_stepper():
            ok = real_new()
            with mon.lock:
                if ok:
                    mon.plans_started += 1
                else:
                    mon.plans_refused += 1
            return ok

        planner._new_stepper = new_stepper  # instance attribute: the planner thread calls self._new_stepper()

        real_post = wb.post
        main = threading.main_thread()

        def post(cmd):
            if threading.current_thread() is not main:  # a page callback (viser's threads)
                with mon.lock:
                    mon.received[type(cmd).__name__] += 1
            real_post(cmd)

        wb.post = post

        real_message = wb.message

        def message(text, *, level="info"):
            if text.startswith("internal error"):
                with mon.lock:
                    mon.internal_errors.append(text)
            real_message(text, level=level)

        wb.message = message

        real_changed = wb.params_changed

        def params_changed(params, *, refused=None):
            if refused:
                with mon.lock:
                    mon.refused_params += 1
            real_changed(params, refused=refused)

        wb.params_changed = params_changed


# ---------------------------------------------------------------------------------------------- fixtures
# ---------------------------------------------------------------------------------------------- the client
RUN_JS = """async ([acts, gap]) => {
  const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
  const row = (t) => [...document.querySelectorAll('label')].find(l => l.textContent.trim() === t)
                       .closest('.mantine-Flex-root');
  let n = 0;
  for (const [kind, name, value] of acts) {
    if (kind === 'fill') {  // what typing does: the input's value changes, React's onChange sees an input event
      const el = row(name).querySelector('input.mantine-NumberInput-input');
      el.focus(); setter.call(el, value); el.dispatchEvent(new Event('input', {bubbles: true})); n++;
    } else if (kind === 'check') {  // a click on a checkbox
      row(name).querySelector('input[type=checkbox]').click(); n++;
    } else {  // a click event on the button
      [...document.querySelectorAll('button')].find(b => b.textContent.trim() === name).click(); n++;
    }
    await new Promise(r => setTimeout(r, gap));  // viser's client coalesces updates closer than ~20 ms
  }
  return n; }"""
BATCH_JS = "async ([acts, gap]) => await (" + RUN_JS + ")([acts, gap])"
# The rendering client sends its batches in the background (its page may need seconds per event on a busy
# CPU): the call returns at once, the page counts what it sent, the test waits for it at the end.
BACKGROUND_JS = ("([acts, gap]) => { window.__wbPending = (window.__wbPending || 0) + 1; (" + RUN_JS
                 + ")([acts, gap]).then(n => { window.__wbSent = (window.__wbSent || 0) + n; })"
                 ".catch(e => { window.__wbError = String(e); })"
                 ".finally(() => { window.__wbPending -= 1; }); return acts.length; }")
BACKGROUND_STATE_JS = "() => [window.__wbPending || 0, window.__wbSent || 0, window.__wbError || '']"
BATCH_GAP_MS = 40
HIDE_CANVAS_JS = """document.addEventListener('DOMContentLoaded', () => {
  const s = document.createElement('style'); s.textContent = 'canvas { display: none !important; }';
  document.head.appendChild(s); });"""


class Client:
    """One browser context (its own cookies and websocket: a separate viser client) with one page.

    ``render=False`` hides the page's canvas: on SwiftShader (CPU) three rendering pages and the planner do not
    fit on two cores, and a starved page answers an action in seconds. The GUI panel works the same."""

    def __init__(self, browser, url: str, *, render: bool):
        self.render = render
        self.background_sent = 0
        self.context = browser.new_context(viewport={"width": 800, "height": 600} if not render
                                           else {"width": 640, "height": 480})
        if not render:  # hidden from the first frame: the page never pays for compiling shaders and meshes
            self.context.add_init_script(HIDE_CANVAS_JS)
        self.page = self.context.new_page()
        self.page.set_default_timeout(TIMEOUT_MS)
        # Opening a page is not what this test measures: on a slow VM a rendering page took over 30 s to answer
        # its first selector (seen in a fresh-clone CI run, with the canvas already attached).
        self.page.goto(url, timeout=OPEN_TIMEOUT_MS)
        self.page.wait_for_selector("canvas", state="attached", timeout=OPEN_TIMEOUT_MS)
        self.page.get_by_text("Mode:").first.wait_for(timeout=OPEN_TIMEOUT_MS)
        self.numbers = {lab: row_of(self.page, lab).locator("input.mantine-NumberInput-input") for lab in SLIDERS}
        self.buttons = {name: self.page.get_by_role("button", name=name, exact=True)
                        for name in ("Plan", "Pause", "Step", "Reset")}
        self.combos = {lab: row_of(self.page, lab).locator("input[role=combobox]") for lab in ("method", "scene")}

    def fill(self, label: str, text: str) -> None:
        self.numbers[label].fill(text)

    def click(self, name: str, *, timeout_ms: float | None = None) -> None:
        self.buttons[name].click(force=True, timeout=timeout_ms)

    def choose(self, combo: str, options) -> str | None:
        """Pick an option other than the current one; returns it (None if already on the only option)."""
        current = self.combos[combo].input_value()
        others = [o for o in options if o != current]
        if not others:
            return None
        option = others[0] if len(others) == 1 else others[int(time.perf_counter() * 1e6) % len(others)]
        self.combos[combo].click(force=True)
        opt = self.page.get_by_role("option", name=option, exact=True)
        opt.wait_for(state="visible")
        opt.click(force=True)
        if opt.is_visible():  # the list is still open: close it so it does not cover the panel
            self.page.keyboard.press("Escape")
        return option

    def batch(self, acts: list[list[str]]) -> int:
        if self.render:
            self.background_sent += len(acts)
            return int(self.page.evaluate(BACKGROUND_JS, [acts, BATCH_GAP_MS]))
        return int(self.page.evaluate(BATCH_JS, [acts, BATCH_GAP_MS]))

    def wait_background(self, timeout_s: float) -> tuple[int, int, str]:
        """(batches still running, events sent, the first error) once the background batches are done."""
        end = time.monotonic() + timeout_s
        while True:
            pending, sent, error = self.page.evaluate(BACKGROUND_STATE_JS)
            if not pending or time.monotonic() > end:
                return int(pending), int(sent), str(error)
            time.sleep(0.5)

    def close(self) -> None:
        self.context.close()


# ---------------------------------------------------------------------------------------------- the test
CHECKBOXES = ("pause on dead-lock", "pause on graph search", "pause on sub-goal reached", "active pairs",
              "V_i vectors", "local graph", "earlier runs", "story mode")
# Continue is disabled unless a story moment is shown (a click then does nothing); Reload scene reloads the file.
BUTTONS = ["Plan", "Pause", "Step", "Reset", "graph", "closest pair", "scene", "Next event", "Finish", "Continue",
           "Reload scene"]
BUTTON_WEIGHTS = [6, 2, 3, 2, 1, 1, 1, 2, 1, 2, 1]


def test_two_clients_chosen_events(browser, workbench, monkeypatch):
    from workbench.gui import _planner_thread as P
    from workbench.gui import scene_files
    from workbench.planner import snapshot as S
    from workbench.problem import load_scene

    wb = workbench
    rng = random.Random(20261213)
    scenes = scene_files()
    assert SCENE in scenes and len(scenes) >= 2, scenes
    originals = {}  # scene -> obstacle poses as written (gizmo moves jitter around them)
    for name in scenes:
        sc = load_scene(name)
        originals[name] = [(np.array(o.pose.position), o.pose.quat_xyzw) for o in sc.obstacles]

    mon = Monitor()
    mon.wrap(monkeypatch, wb)
    wb.set_speed(200)  # plans end often: every ending is checked
    wb.sync()

    t_setup = time.perf_counter()
    clients = [Client(browser, wb.url, render=(i == 0)) for i in range(N_CLIENTS)]
    fps = [wait_settled(c.page, min_fps=5.0, required=False) if c.render else 0.0 for c in clients]
    assert wb.wait_for(lambda: len(wb.server.get_clients()) >= N_CLIENTS, timeout=30)
    setup_s = time.perf_counter() - t_setup
    wb.sync()
    rss_before = rss_mb()

    sent: collections.Counter[str] = collections.Counter()
    page_sent = 0
    api_sent = 0
    scene_switches = 0
    page_errors: list[str] = []

    def slider_text(label: str, typed_garbage: bool = True) -> tuple[str, bool]:
        field, lo, hi, step = SLIDERS[label]
        params = wb.planner.params
        r = rng.random()
        if label == "d_s" and r < 0.35:  # d_s >= d_i: refused
            return f"{min(max(params.d_i_m, lo), hi):g}", True
        if label == "d_i" and r < 0.25:  # d_i <= d_s: refused (when d_s is not below the slider minimum)
            return f"{max(params.d_s_m, lo):g}", True
        if typed_garbage and r < 0.08:
            return rng.choice(["-1", "1e9", "abc", "", "0"]), True
        v = lo + step * rng.randint(0, int(round((hi - lo) / step)))
        return f"{round(v, 6):g}", False

    def native_event(c: Client) -> list[str]:
        """One Playwright action (typing, a mouse click, a dropdown choice)."""
        nonlocal scene_switches
        r = rng.random()
        if r < 0.40:
            label = rng.choice(list(SLIDERS))
            text, invalid = slider_text(label)
            c.fill(label, text)
            return [f"page slider {label}" + (" (invalid)" if invalid else "")]
        if r < 0.65:
            name = rng.choices(["Plan", "Pause", "Step", "Reset"], weights=[5, 2, 2, 2])[0]
            c.click(name)
            return [f"page click {name}"]
        if r < 0.90 or scene_switches >= MAX_SCENE_SWITCHES:
            return ["page method"] if c.choose("method", METHODS) else []
        if c.choose("scene", scenes):
            scene_switches += 1
            return ["page scene"]
        return []

    compares = 0

    def batch_event(c: Client) -> list[str]:
        """BATCH_SIZE DOM events (typed values, button and checkbox clicks) in one page round-trip."""
        nonlocal compares
        acts, names = [], []
        for _ in range(RENDER_BATCH_SIZE if c.render else BATCH_SIZE):
            r = rng.random()
            if r < 0.45:
                label = rng.choice(list(SLIDERS))
                text, invalid = slider_text(label, typed_garbage=False)
                acts.append(["fill", label, text])
                names.append(f"page slider {label}" + (" (invalid)" if invalid else ""))
            elif r < 0.52:  # the inspector's slider, while plans run (it pauses them)
                acts.append(["fill", "iteration", str(rng.randint(0, max(wb.iteration, 1)))])
                names.append("page slider iteration")
            elif r < 0.62:
                label = rng.choice(CHECKBOXES)
                acts.append(["check", label, ""])
                names.append(f"page check {label}")
            elif r < 0.63 and compares < MAX_COMPARES:
                compares += 1
                acts.append(["click", "Compare methods", ""])
                names.append("page click Compare methods")
            else:
                name = rng.choices(BUTTONS, weights=BUTTON_WEIGHTS)[0]
                acts.append(["click", name, ""])
                names.append(f"page click {name}")
        assert c.batch(acts) == len(acts)
        return names

    def api_event() -> str:
        nonlocal scene_switches
        r = rng.random()
        if r < 0.32:
            label = rng.choice(list(SLIDERS))
            field, lo, hi, step = SLIDERS[label]
            params = wb.planner.params
            if rng.random() < 0.25:
                bad = rng.choice([{"d_s": params.d_i_m}, {"d_s": params.d_i_m + 0.05}, {field: -1.0},
                                  {field: float("nan")}, {field: float("inf")}, {"d_i": 0.0}])
                wb.set_params(**bad)
                return "api params (invalid)"
            wb.set_params(**{field: round(rng.uniform(lo, hi), 4)})
            return "api params"
        if r < 0.50:
            name = rng.choices(["plan", "pause", "step", "reset"], weights=[5, 2, 2, 2])[0]
            getattr(wb, name)()
            return f"api {name}"
        if r < 0.55:
            wb.inspect(rng.randint(0, max(wb.iteration, 1)))
            return "api inspect"
        if r < 0.58:
            wb.select_cell(rng.randint(-1, 40))
            return "api select cell"
        if r < 0.63:
            wb.set_method(rng.choice(METHODS))
            return "api method"
        if r < 0.83:
            which = rng.choice(["start", "goal"])
            gizmo = wb.view.ghosts[which].gizmo
            pos = np.asarray(gizmo.position) + np.array([rng.gauss(0, 0.015) for _ in range(3)])
            wb.post(P.SetGhostPose(which=which, position=tuple(float(v) for v in pos),
                                   wxyz=tuple(float(v) for v in gizmo.wxyz)))
            return "api gizmo ghost"
        if r < 0.99 or scene_switches >= MAX_SCENE_SWITCHES:
            jitter = np.array([rng.gauss(0, 0.02) for _ in range(3)])
            pick = rng.random()

            def move_obstacle() -> None:  # on the planner thread: the index always matches the loaded scene
                planner = wb.planner
                poses = originals.get(planner.spec)
                n = len(planner.problem.world.obstacle_info) if planner.problem is not None else 0
                if not poses or n != len(poses):
                    return
                i = int(pick * n)
                pos, (x, y, z, w) = poses[i]
                planner._on_SetObstaclePose(P.SetObstaclePose(index=i, position=tuple(float(v) for v in pos + jitter),
                                                              wxyz=(w, x, y, z)))

            wb.post(P.Call(fn=move_obstacle))
            return "api gizmo obstacle"
        choice = rng.choice([s for s in scenes if s != wb.planner.spec])
        wb.load_scene(choice)
        scene_switches += 1
        return "api scene"

    job_time: collections.Counter[str] = collections.Counter()
    job_count: collections.Counter[str] = collections.Counter()
    t0 = time.perf_counter()
    rounds = 0
    while (page_sent < TARGET_PAGE_EVENTS or page_sent + api_sent < MIN_EVENTS) \
            and time.perf_counter() - t0 < EVENT_PHASE_LIMIT_S and len(page_errors) <= 20:
        rounds += 1
        n_page = 0
        for c in clients:
            if page_sent >= TARGET_PAGE_EVENTS:
                break
            jobs = [batch_event] if c.render else [native_event, batch_event]
            if c.render and rounds % RENDER_CLIENT_EVERY != 1:
                jobs = []
            for job in jobs:
                tj = time.perf_counter()
                try:
                    names = job(c)
                except Exception as exc:  # a page action that timed out: recorded, the pages are checked below
                    page_errors.append(f"{type(exc).__name__}: {str(exc).splitlines()[0][:160]}")
                    continue
                finally:
                    key = "rendering client" if c.render else job.__name__
                    job_time[key] += time.perf_counter() - tj
                    job_count[key] += 1
                for name in names:
                    sent[name] += 1
                    sent["via Playwright action" if job is native_event else "via DOM event batch"] += 1
                n_page += len(names)
        page_sent += n_page
        n_api = int(API_PER_PAGE_EVENT * max(n_page, 1)) if page_sent < TARGET_PAGE_EVENTS else 20
        for _ in range(n_api):
            sent[api_event()] += 1
            api_sent += 1
        assert wb.planner.alive, "the planner thread died"
    # A slow machine ends the phase on its clock with fewer page events: the API events (no browser involved) make
    # up the total, so the planner thread always takes the full load whatever the machine's speed.
    while page_sent + api_sent < MIN_EVENTS:
        sent[api_event()] += 1
        api_sent += 1
    duration = time.perf_counter() - t0

    # The rendering client's background events, then let the queue drain, then the final plan on u_trap.
    background = [c.wait_background(90.0) for c in clients if c.render]
    wb.sync(timeout=60)
    rss_after_events = rss_mb()
    received_page = sum(mon.received.values())
    wb.load_scene(SCENE)
    wb.set_method("full")
    wb.set_story(False)  # the story checkbox may have been left on: the final plan runs to its end
    for kind in ("deadlock", "graph", "subgoal_reached"):
        wb.set_auto_pause(kind, False)
    wb.set_speed(200)
    wb.sync(timeout=60)
    wb.reset()
    wb.sync()
    assert wb.planner.spec == SCENE and wb.planner.method == "full"
    # A hidden-canvas client: the rendering one may take seconds to act. After the storm a page can still be
    # working through queued scene updates on this CPU-only machine, so its click may wait longer.
    clients[1].click("Plan", timeout_ms=4 * TIMEOUT_MS)
    snap = wb.wait_done(timeout=90)
    final_mode = snap.mode
    for c in clients:  # every page still answers and shows the outcome
        assert c.page.evaluate("1 + 1") == 2
        c.page.get_by_text(f"Mode: {final_mode}").first.wait_for(timeout=2 * TIMEOUT_MS)
    wb.sync()
    rss_after = rss_mb()

    kinds = collections.Counter()
    for name, n in sent.items():
        if name.startswith("page"):
            kinds[" ".join(name.split(" (")[0].split()[:2])] += n
    print(f"\n[load] {N_CLIENTS} clients, setup {setup_s:.1f} s (frame rates {', '.join(f'{f:.0f}' for f in fps)}/s)")
    print(f"[load] events sent: {page_sent + api_sent} in {duration:.1f} s ({page_sent} through the page, "
          f"{api_sent} through the API); {scene_switches} scene switches")
    for name in sorted(sent):
        print(f"[load]   {name:28s} {sent[name]}")
    print("[load] page round-trips: " + ", ".join(f"{k} {job_count[k]} x {job_time[k] / max(job_count[k], 1):.2f} s"
                                                 for k in sorted(job_count)))
    print(f"[load] page events by kind: {dict(sorted(kinds.items()))}")
    print(f"[load] commands received from page callbacks: {received_page} {dict(sorted(mon.received.items()))}")
    print(f"[load] parameter changes refused: {mon.refused_params}")
    print(f"[load] plans started {mon.plans_started} (refused to start {mon.plans_refused}), ended "
          f"{mon.plans_ended} {dict(mon.ended_modes)}; steps {mon.steps}; modes seen {dict(mon.modes_seen)}")
    print(f"[load] page action errors: {len(page_errors)} {page_errors[:3]}")
    print(f"[load] rendering client's background batches (pending, events, error): {background}")
    print(f"[load] internal errors: {len(mon.internal_errors)} {mon.internal_errors[:3]}")
    print(f"[load] memory (VmRSS): before {rss_before:.0f} MB, after the events {rss_after_events:.0f} MB, "
          f"at the end {rss_after:.0f} MB (growth {rss_after - rss_before:+.0f} MB)")
    print(f"[load] final Plan on {SCENE}: {final_mode} ({snap.reason}, {snap.iteration} iterations)")

    for c in clients:
        c.close()

    assert wb.planner.alive, "the planner thread died"
    assert page_sent >= MIN_PAGE_EVENTS, f"only {page_sent} page events in {duration:.0f} s ({page_errors[:3]})"
    assert page_sent + api_sent >= MIN_EVENTS
    assert len(page_errors) <= 5, page_errors
    for (pending, done, error), c in zip(background, [c for c in clients if c.render]):
        assert pending == 0 and not error and done == c.background_sent, (pending, done, error, c.background_sent)
    # The page events reached the server as commands (a typed value equal to the current one, or one the
    # number box rejects, sends nothing).
    assert received_page >= MIN_PAGE_EVENTS, (received_page, page_sent)
    assert not mon.internal_errors, mon.internal_errors[:5]
    assert not mon.nan_snapshots, mon.nan_snapshots[:5]
    assert not mon.bad_modes, mon.bad_modes[:5]
    assert set(mon.ended_modes) <= set(S.MODES) and set(mon.modes_seen) <= set(S.MODES)
    # How many plans end inside the event window is the machine's speed, a benchmark figure (the planner thread
    # made 291 steps in 58 s of events on a 2-vCPU VM, 3 plans ended): at least one must, so that endings are
    # checked under load; the final plan below must reach.
    assert mon.plans_started > 8 and mon.plans_ended >= 1, (mon.plans_started, mon.plans_ended)
    for kind in ("page slider", "page click Plan", "page click Step", "page check", "page slider iteration",
                 "api gizmo ghost", "api gizmo obstacle", "api inspect"):
        assert any(name.startswith(kind) for name in sent), f"no {kind!r} event was sent"
    assert rss_after - rss_before < MAX_RSS_GROWTH_MB, (rss_before, rss_after)
    assert final_mode == S.REACHED, snap.reason
    assert all(math.isfinite(v) for v in np.asarray(snap.q))

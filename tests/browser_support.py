"""Shared by the browser test modules: Debian's chromium through Playwright, an in-process workbench.

Import the fixtures into a test module with ``from browser_support import browser, workbench``.
"""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
# Headless Debian chromium: no GPU, so WebGL2 through SwiftShader (the last two flags), and no network but
# localhost (the background-networking, component-update and sync switches keep it from trying).
CHROMIUM_FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--use-gl=swiftshader", "--enable-unsafe-swiftshader"]
SCENE = "u_trap.toml"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def workbench(tmp_path_factory):
    from workbench.gui import Workbench

    # Story mode off: these modules test the page's other parts (tests/test_gui_story.py tests the story).
    wb = Workbench(scene=SCENE, host="127.0.0.1", port=free_port(), export_dir=tmp_path_factory.mktemp("exports"),
                   story=False)
    wb.start()
    yield wb
    wb.stop()


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.is_file():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (apt-get install chromium)", pytrace=False)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_FLAGS, headless=True)
        yield b
        b.close()


FRAME_RATE_JS = """ms => new Promise(done => { let n = 0; const t0 = performance.now();
  function tick() { n++; if (performance.now() - t0 < ms) requestAnimationFrame(tick);
                    else done(1000 * n / (performance.now() - t0)); }
  requestAnimationFrame(tick); })"""


def wait_settled(page, *, min_fps: float, timeout_s: float = 40.0, required: bool = True) -> float:
    """Wait until the page renders at ``min_fps``: on SwiftShader the first seconds after loading the meshes crawl
    (shader compilation, buffer uploads) and every Playwright action waits for animation frames. Returns the last
    measured rate; raises when ``required`` and the rate was never reached."""
    end = time.monotonic() + timeout_s
    fps = 0.0
    while time.monotonic() < end:
        fps = float(page.evaluate(FRAME_RATE_JS, 500))
        if fps >= min_fps:
            return fps
    if required:
        raise AssertionError(f"the page never rendered at {min_fps} frames/s (last {fps:.1f})")
    return fps


# Latency as the page sees it: from the first input, key or click event the user's action makes to the moment the
# page's text shows the result (a MutationObserver), in the page's own clock.
WATCH_JS = """expected => { const w = {t0: null, t1: null}; window.__wbLatency = w;
  const first = () => { if (w.t0 === null) w.t0 = performance.now(); };
  for (const k of ['pointerdown', 'keydown', 'input']) document.addEventListener(k, first, {capture: true, once: true});
  const obs = new MutationObserver(() => {
    if (w.t0 !== null && w.t1 === null && document.body.textContent.includes(expected)) {
      w.t1 = performance.now(); obs.disconnect(); } });
  obs.observe(document.body, {subtree: true, childList: true, characterData: true}); }"""


def page_latency_s(page, expected: str, action) -> float:
    """Seconds between the user's action on the page and ``expected`` appearing in the page's text."""
    page.evaluate(WATCH_JS, expected)
    action()
    page.wait_for_function("() => window.__wbLatency.t1 !== null", timeout=30_000)
    w = page.evaluate("() => window.__wbLatency")
    return (w["t1"] - w["t0"]) / 1000.0


def close_notifications(page) -> None:
    """Close the page's notifications (the browser's "software WebGL" notice) before a screenshot. Cosmetic: a
    notification still sliding in is clicked without waiting for it to stand still."""
    from playwright.sync_api import Error as PlaywrightError

    close = page.locator(".mantine-Notification-root button")
    for _ in range(close.count()):
        try:
            close.nth(0).click(force=True, timeout=5_000)
        except PlaywrightError:
            break


def row_of(page, label: str):
    """The row of the GUI control whose label text is exactly ``label`` (checkbox, dropdown, number, slider)."""
    lab = page.locator(f"xpath=//label[normalize-space(.)='{label}']").first
    return lab.locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")


def set_checkbox(page, label: str, value: bool) -> None:
    from playwright.sync_api import expect

    box = row_of(page, label).locator("input[type=checkbox]")
    if box.is_checked() != value:
        box.click(force=True)
    expect(box).to_be_checked(checked=value)

"""The page's figures under software WebGL (headless Debian chromium, SwiftShader, 1400x900): frame rate idle
and while planning, the latency of a click and of a slider change as the page sees them, and the time Finish
takes to show the end (or, on a page without Finish, a run at the speed slider's maximum).

    .venv/bin/python scripts/page_figures.py [--problem 'tests/data/mbm/box.json#box/1'] [--json]

Run it from a checkout: it imports the ``workbench`` found first on sys.path, so ``PYTHONPATH=OTHER_CHECKOUT``
measures another version of the page with the same browser and problem (docs/gui.md compares two that way).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from browser_support import CHROMIUM_FLAGS, FRAME_RATE_JS, free_port, page_latency_s, wait_settled  # noqa: E402

def measure(problem: str) -> dict:
    import workbench
    from playwright.sync_api import sync_playwright
    from workbench.gui import Workbench

    out: dict = {"workbench": str(Path(workbench.__file__).resolve().parent), "problem": problem}
    wb = Workbench(scene=problem, port=free_port(), export_dir="/tmp/page-figures-exports")
    wb.start()
    try:
        if hasattr(wb, "set_story"):
            wb.set_story(False)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_FLAGS, headless=True)
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.set_default_timeout(120_000)
            page.goto(wb.url)
            page.wait_for_selector("canvas")
            page.get_by_text("Mode:").first.wait_for()
            wait_settled(page, min_fps=10.0, required=False, timeout_s=60)

            def click(name: str) -> None:
                page.get_by_role("button", name=name, exact=True).click()

            time.sleep(1.0)
            out["idle_fps"] = statistics.median(page.evaluate(FRAME_RATE_JS, 2000) for _ in range(3))
            click("Plan")
            time.sleep(1.0)
            out["planning_fps"] = statistics.median(page.evaluate(FRAME_RATE_JS, 2000) for _ in range(4))
            out["iterations_when_measured"] = wb.iteration
            box = page.locator("xpath=//label[normalize-space(.)='xi']/ancestor::div[contains(@class,"
                               "'mantine-Flex-root')][1]").locator("input.mantine-NumberInput-input")
            slider = []
            for value in ("0.021", "0.022", "0.023"):
                slider.append(page_latency_s(page, f"xi {float(value):g} m/it",
                                        lambda: (box.fill(value), box.press("Enter"))))
            out["slider_latency_s"] = slider
            out["pause_latency_s"] = page_latency_s(page, "full, paused)", lambda: click("Pause"))
            click("Reset")
            wb.sync()
            wb.load_scene(problem)  # the scene's own parameters again
            wb.sync(timeout=120)
            time.sleep(1.0)
            if page.get_by_role("button", name="Finish", exact=True).count():
                t0 = time.perf_counter()
                click("Finish")
                out["end_shown_by"] = "Finish"
            else:
                wb.set_speed(500.0)
                t0 = time.perf_counter()
                click("Plan")
                out["end_shown_by"] = "Plan at speed 500"
            page.get_by_text("Mode: reached").first.wait_for(timeout=1_200_000)
            out["end_shown_s"] = time.perf_counter() - t0
            out["end_iterations"] = wb.iteration
            browser.close()
    finally:
        wb.stop()
    from workbench.planner.run import plan
    from workbench.problem import load_problem

    out["command_line_plan_time_s"] = plan(load_problem(problem), method="full", verify=False).stats["plan_time_s"]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", default="tests/data/mbm/box.json#box/1")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = ap.parse_args()
    figures = measure(args.problem)
    if args.json:
        print(json.dumps(figures))
    else:
        for k, v in figures.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

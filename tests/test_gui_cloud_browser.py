"""The page on a point-cloud scene in headless chromium: it opens without an error, says how many points it draws,
and its "cloud voxels" checkbox shows the collision model. (tests/test_gui_cloud.py checks the same server side, in
detail.) A screenshot of the points and voxels goes to test-artifacts/cloud_voxels.png."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from browser_support import (CHROMIUM_FLAGS, browser, close_notifications, free_port, row_of,  # noqa: F401
                             set_checkbox, wait_settled)
from playwright.sync_api import expect

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"  # gitignored; CI keeps it
TIMEOUT_MS = 90_000
expect.set_options(timeout=20_000)


@pytest.fixture(scope="module")
def wb(tmp_path_factory):
    from workbench.gui import Workbench
    from workbench.paths import SCENES_DIR
    from workbench.scene.cloud_form import cloud_scene
    from workbench.scene.toml_format import dump_scene_toml, load_scene_toml

    d = tmp_path_factory.mktemp("cloud_page")
    scene = cloud_scene(load_scene_toml(SCENES_DIR / "u_trap.toml"), density_per_m2=40_000, resolution_m=0.01,
                        cloud_path=d / "cloud.npy")
    (d / "scene.toml").write_text(dump_scene_toml(scene, base_dir=d))
    w = Workbench(scene=str(d / "scene.toml"), host="127.0.0.1", port=free_port(),
                  export_dir=tmp_path_factory.mktemp("exports"), story=False)
    w.start()
    yield w
    w.stop()


def test_the_page_draws_a_point_cloud_and_its_voxels(browser, wb):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.set_default_timeout(TIMEOUT_MS)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        page.goto(wb.url)
        page.wait_for_selector("canvas")
        page.get_by_text("Mode:").first.wait_for()
        n = wb.view.obstacles[0].cloud.display.n_points
        page.get_by_text(f"all {n:,} points shown", exact=False).first.wait_for()
        wait_settled(page, min_fps=4.0, required=False)
        set_checkbox(page, "cloud voxels", True)
        cloud = wb.view.obstacles[0].cloud
        assert wb.wait_for(lambda: cloud.layers == {"points": True, "voxels": True}, timeout=20)
        wait_settled(page, min_fps=2.0, required=False)
        set_checkbox(page, "cloud points", False)
        assert wb.wait_for(lambda: cloud.layers == {"points": False, "voxels": True}, timeout=20)
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        close_notifications(page)
        page.mouse.move(5, 5)
        time.sleep(1.5)
        page.screenshot(path=str(ARTIFACTS / "cloud_voxels.png"))
        set_checkbox(page, "cloud points", True)
        assert wb.wait_for(lambda: cloud.layers == {"points": True, "voxels": True}, timeout=20)
        assert page.get_by_text("Error:").count() == 0
        assert not [t for level, t in wb.messages if level == "error"], wb.messages
        assert not errors, errors
    finally:
        page.close()

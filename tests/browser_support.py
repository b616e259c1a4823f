"""Shared by the browser test modules: Debian's chromium through Playwright, an in-process workbench.

Import the fixtures into a test module with ``from browser_support import browser, workbench``.
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
# Headless chromium on this machine: no GPU (SwiftShader), no network but localhost (stack-facts.md).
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

    wb = Workbench(scene=SCENE, host="127.0.0.1", port=free_port(), export_dir=tmp_path_factory.mktemp("exports"))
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

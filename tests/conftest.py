import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
SCENES = ROOT / "scenes"


@pytest.fixture(scope="session")
def panda():
    from workbench.robot import load_robot

    return load_robot("panda")


def pytest_report_header(config):
    return f"workbench root: {ROOT} (python {sys.version.split()[0]})"

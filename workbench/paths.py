"""Where the project's files are: a leaf that imports nothing of the workbench."""

from __future__ import annotations

from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
SCENES_DIR = PROJECT_ROOT / "scenes"  # the shipped scenes (story mode is on by default for these)
ASSETS_DIR = PROJECT_ROOT / "assets"  # meshes the scenes use


def scene_path(path_part: str) -> Path:
    """The file a PROBLEM's path part names: the path as given, else the same name under ``scenes/``."""
    path = Path(path_part)
    if not path.exists() and not path.is_absolute() and (SCENES_DIR / path).exists():
        return SCENES_DIR / path
    return path

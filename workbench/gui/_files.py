"""Files the page reads and writes: uploaded problems (stored sanitised under the export directory), the edited
scene, and the verified trajectory export. Called on the planner thread only."""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import replace
from datetime import datetime
from pathlib import Path

from workbench.errors import WorkbenchError
from workbench.problem import PROJECT_ROOT, Problem, TargetCheck
from workbench.scene.model import Target

MAX_UPLOAD_BYTES = 5 * 1024 * 1024
UPLOAD_SUFFIXES = (".toml", ".yaml", ".yml", ".json")  # scene TOML, MoveIt YAML, MotionBenchMaker JSON
MBM_DIR = PROJECT_ROOT / "tests" / "data" / "mbm"  # the shared MotionBenchMaker (and MoveIt) problems


def sanitize_filename(name: str, *, suffix: str = ".toml", max_length: int = 80) -> str:
    """A safe file name from an uploaded one: no directories, only ``[A-Za-z0-9._-]``, the given suffix."""
    base = Path(str(name).replace("\\", "/")).name
    stem = base[: -len(suffix)] if base.lower().endswith(suffix) else base
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._-")[: max_length - len(suffix)]
    if not stem:
        stem = "upload"
    return stem + suffix


def stem(spec: str) -> str:
    path, _, fragment = spec.partition("#")
    s = Path(path).stem + (("-" + fragment) if fragment else "")
    return re.sub(r"[^A-Za-z0-9._-]+", "_", s).strip("._-") or "scene"


def store_upload(export_dir: Path, name: str, content: bytes) -> tuple[Path, str]:
    """Check and store an upload under ``export_dir/uploads``; returns (path, the PROBLEM string to open)."""
    from workbench.trajectory.export import write_atomic

    if len(content) > MAX_UPLOAD_BYTES:
        raise WorkbenchError(f"upload {name!r}: too large ({len(content)} bytes, at most {MAX_UPLOAD_BYTES})")
    suffix = Path(str(name).replace("\\", "/")).suffix.lower()
    if suffix not in UPLOAD_SUFFIXES:
        raise WorkbenchError(f"upload {name!r}: expected a scene TOML (.toml), a MoveIt scene or request (.yaml) "
                             f"or a MotionBenchMaker file (.json)")
    try:
        text = content.decode("utf-8")
    except UnicodeDecodeError:
        raise WorkbenchError(f"upload {name!r}: not UTF-8 text") from None
    path = write_atomic(export_dir / "uploads" / sanitize_filename(name, suffix=suffix), text)
    spec = str(path)
    if suffix == ".json":
        from workbench.scene.mbm import list_mbm_problems

        try:
            problems = list_mbm_problems(path)
        except WorkbenchError:
            path.unlink(missing_ok=True)
            raise
        if not problems:
            path.unlink(missing_ok=True)
            raise WorkbenchError(f"upload {name!r}: no problem in the file")
        spec = problems[0]
    return path, spec


def mbm_families(extra_dirs: tuple[Path, ...] = ()) -> dict[str, list[str]]:
    """``"file.json#family"`` -> its problems' PROBLEM strings, for the shared files and uploaded ones."""
    from workbench.scene.mbm import list_mbm_problems

    out: dict[str, list[str]] = {}
    for d in (MBM_DIR, *extra_dirs):
        if not d.is_dir():
            continue
        for path in sorted(d.glob("*.json")):
            try:
                specs = list_mbm_problems(_display_path(path))
            except WorkbenchError:
                continue
            for spec in specs:
                out.setdefault(spec.rpartition("/")[0], []).append(spec)
    return out


def moveit_files() -> list[str]:
    d = MBM_DIR / "moveit"
    return [_display_path(p) for p in sorted(d.glob("*_scene*.yaml"))] if d.is_dir() else []


def _display_path(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def save_scene(problem: Problem, ghosts: dict, export_dir: Path, spec: str) -> tuple[Path, tuple[Path, ...]]:
    """Write the edited scene as TOML under ``export_dir``; returns its path and the point-cloud files copied
    beside it. A scene names its files relative to its own folder (or assets/) and reads none from elsewhere, so
    a point cloud outside both is copied next to the saved scene, as ``<scene>-<obstacle>.<suffix>``."""
    from workbench.scene.toml_format import dump_scene_toml
    from workbench.trajectory.export import write_atomic

    export_dir.mkdir(parents=True, exist_ok=True)
    name = f"{stem(spec)}-edited"
    obstacles, copied = [], []
    for o in problem.world.obstacles:
        if o.shape.kind == "pointcloud" and o.shape.cloud and not _inside_roots(Path(o.shape.cloud), export_dir):
            source = Path(o.shape.cloud)
            target = export_dir / sanitize_filename(f"{name}-{o.name}", suffix=source.suffix.lower())
            _copy_atomic(source, target)
            copied.append(target)
            o = replace(o, shape=replace(o.shape, cloud=str(target)))
        obstacles.append(o)
    scene = replace(problem.scene, obstacles=tuple(obstacles),
                    start=Target(joints=tuple(float(x) for x in ghosts["start"].q)),
                    goal=Target(joints=tuple(float(x) for x in ghosts["goal"].q)))
    text = dump_scene_toml(scene, base_dir=export_dir)
    return write_atomic(export_dir / f"{name}.toml", text), tuple(copied)


def _inside_roots(path: Path, export_dir: Path) -> bool:
    """Whether a saved scene under ``export_dir`` can name ``path``: inside that folder or the project's assets/."""
    from workbench.paths import ASSETS_DIR

    path = path.resolve()
    return any(path.is_relative_to(root.resolve()) for root in (export_dir, ASSETS_DIR))


def _copy_atomic(source: Path, target: Path) -> None:
    tmp = target.with_name(f".{target.name}.tmp")
    try:
        shutil.copyfile(source, tmp)
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise WorkbenchError(f"save scene: cannot copy the point cloud {source} to {target}: "
                             f"{exc.strerror or exc}") from None


def export_plan(problem: Problem, stepper, export_dir: Path, spec: str):
    """Time-parameterise, verify and write the reached plan; returns (path, text, summary) or raises."""
    from workbench.planner.run import finish
    from workbench.trajectory.export import dumps, write_atomic

    checks = {}
    for which in ("start", "goal"):
        q = stepper.q_start if which == "start" else stepper.q_goal
        clearance, pair = problem.world.clearance(q)
        checks[which] = TargetCheck(q=q.copy(), in_limits=True, in_collision=clearance <= 0.0,
                                    clearance_m=clearance, closest_pair=pair)
    snapshot_problem = Problem(scene=problem.scene, world=problem.world, start=checks["start"],
                               goal=checks["goal"], params=stepper.params)
    result = finish(snapshot_problem, stepper, method=stepper.method)
    if result.document is None:
        raise WorkbenchError(f"nothing to export: {result.reason}")
    if not result.success:
        raise WorkbenchError(f"not exported: {result.reason}")
    text = dumps(result.document)
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    path = write_atomic(export_dir / f"{stem(spec)}-{stepper.method}-{stamp}.json", text)
    summary = result.verification.summary() if result.verification is not None else ""
    return path, text, summary

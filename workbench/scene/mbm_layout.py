"""MotionBenchMaker's MoveIt layout: problem sets as folders of PlanningScene + MotionPlanRequest YAML files.

MotionBenchMaker ships one folder per family (``box_panda/``) holding ``scene0001.yaml`` + ``request0001.yaml``,
... and packs the families of one arm in ``problems.tar.bz2`` (``problems/<family>/...``). A pair is also
recognised as ``<prefix>_scene0001.yaml`` + ``<prefix>_request0001.yaml``.

PROBLEM names this module resolves (``workbench.problem.load_scene`` and ``workbench bench``):

- ``FOLDER`` (a family folder): every pair in it, family = the folder's name; ``FOLDER#INDEX``: one of them.
- ``FOLDER`` holding family folders (``problems/``): every family; ``FOLDER#FAMILY/INDEX``: one problem.
- ``ARCHIVE`` (``.tar.bz2``, ``.tar.gz``, ``.tgz``, ``.tar``): unpacked once into a cache folder keyed by the
  archive's content, then as a folder of families; ``ARCHIVE#FAMILY/INDEX``. ``workbench unpack`` writes the
  families into a folder of one's choice instead.

INDEX is the number in the file names (``7`` or ``0007``).
"""

from __future__ import annotations

import hashlib
import os
import re
import tarfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from workbench.atomic import folder_atomic
from workbench.errors import SceneError

ARCHIVE_SUFFIXES = (".tar.bz2", ".tar.gz", ".tgz", ".tar")
MAX_ARCHIVE_MEMBERS = 200_000
MAX_ARCHIVE_BYTES = 2 * 1024 ** 3  # 2 GiB unpacked: far beyond MotionBenchMaker's (about 20 MB per arm)
_PAIR = re.compile(r"^(?P<prefix>(?:.*_)?)(?P<kind>scene|request)(?P<number>\d+)\.ya?ml$", re.IGNORECASE)


@dataclass(frozen=True)
class MoveItPair:
    family: str
    index: int  # the number in the file names
    scene: Path
    request: Path


def archive_stem(path: Path) -> str:
    name = path.name
    for suffix in ARCHIVE_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


def is_archive(path: Path) -> bool:
    name = path.name.lower()
    return any(name.endswith(s) for s in ARCHIVE_SUFFIXES)


def counterpart(path: Path) -> Path | None:
    """The other file of a pair (``scene0007.yaml`` <-> ``request0007.yaml``, ``x_scene7.yaml`` <->
    ``x_request7.yaml``, ``box_scene.yaml`` <-> ``box_request.yaml``), or None when the name is neither."""
    m = _PAIR.match(path.name)
    if m:
        other = "request" if m["kind"].lower() == "scene" else "scene"
        suffix = path.name[m.end("number"):]
        return path.with_name(f"{m['prefix']}{other}{m['number']}{suffix}")
    for token, other in (("_scene", "_request"), ("_request", "_scene")):
        at = path.name.rfind(token)
        if at >= 0:
            return path.with_name(path.name[:at] + other + path.name[at + len(token):])
    return None


def family_pairs(folder: Path, name: str | None = None) -> list[MoveItPair]:
    """The complete scene/request pairs of one family folder (family ``name``, default the folder's name), by
    index. A scene without its request (or the reverse), or two files of one number, is an error naming the
    file."""
    scenes: dict[tuple[str, int], Path] = {}
    requests: dict[tuple[str, int], Path] = {}
    for entry in sorted(folder.iterdir()):
        m = _PAIR.match(entry.name)
        if not m or not entry.is_file():
            continue
        key = (m["prefix"], int(m["number"]))
        table = scenes if m["kind"].lower() == "scene" else requests
        if key in table:
            raise SceneError(entry, "", f"has the same number as {table[key].name} ({key[1]})")
        table[key] = entry
    for key, path in {**scenes, **requests}.items():
        if key not in scenes or key not in requests:
            missing = "MotionPlanRequest" if key not in requests else "PlanningScene"
            raise SceneError(path, "", f"the {missing} of this problem is missing from {folder}")
    pairs = [MoveItPair(name or folder.name, key[1], scenes[key], requests[key])
             for key in sorted(scenes, key=lambda k: k[1])]
    for a, b in zip(pairs, pairs[1:]):
        if a.index == b.index:
            raise SceneError(b.scene, "", f"has the same number as {a.scene.name} ({a.index}): one family folder "
                             "holds one problem per number")
    return pairs


def families(path: Path) -> dict[str, list[MoveItPair]]:
    """Family name -> its pairs, for a family folder, a folder of family folders, or an archive."""
    folder = unpacked(path) if is_archive(path) else path
    if not folder.is_dir():
        raise SceneError(path, "", "not a folder of MoveIt problems nor a problem archive")
    own = family_pairs(folder, archive_stem(path) if is_archive(path) else None)
    if own:  # a family folder; an archive with its pairs at the top is one family named after the archive
        return {own[0].family: own}
    found: dict[str, list[MoveItPair]] = {}
    for sub in sorted(p for p in folder.rglob("*") if p.is_dir()):
        pairs = family_pairs(sub)
        if pairs:
            if sub.name in found:
                raise SceneError(sub, "", f"two family folders are named {sub.name!r}")
            found[sub.name] = pairs
    if not found:
        raise SceneError(path, "", "holds no MoveIt problem (sceneNNNN.yaml + requestNNNN.yaml)")
    return found


def sole_family(found: dict[str, list[MoveItPair]], spec: str) -> str:
    """The one family of a problem set named ``spec`` (``PATH#INDEX``), or an error naming them all."""
    if len(found) != 1:
        raise SceneError(spec, "", f"{len(found)} families here: give #FAMILY/INDEX (families: {', '.join(found)})")
    return next(iter(found))


def resolve(path: Path, fragment: str) -> MoveItPair:
    """The pair ``PATH#INDEX`` (a family folder) or ``PATH#FAMILY/INDEX`` names."""
    spec = f"{path}#{fragment}"
    if not fragment:
        found = families(path)
        example = next(iter(found))
        raise SceneError(path, "", "a problem set: pick one problem with #INDEX (a family folder) or "
                         f"#FAMILY/INDEX, e.g. {path}#{example}/{found[example][0].index}")
    family, _, index_text = fragment.rpartition("/")
    try:
        index = int(index_text)
    except ValueError:
        raise SceneError(spec, "", "INDEX must be the problem's number (as in scene0007.yaml: 7)",
                         index_text) from None
    found = families(path)
    if not family:
        family = sole_family(found, spec)
    if family not in found:
        raise SceneError(spec, "", f"no family {family!r} (families: {', '.join(found)})")
    for pair in found[family]:
        if pair.index == index:
            return pair
    numbers = [p.index for p in found[family]]
    raise SceneError(spec, "", f"family {family!r} has no problem {index} (numbers {min(numbers)}-{max(numbers)})")


def list_problems(path: Path) -> list[tuple[str, str, str]]:
    """Every problem of a folder or archive as (``PATH#FAMILY/INDEX``, family, index), family by family."""
    return [(f"{path}#{family}/{p.index}", family, str(p.index))
            for family, pairs in families(path).items() for p in pairs]


# ---------------------------------------------------------------------------------------------- archives
def cache_dir() -> Path:
    base = os.environ.get("WORKBENCH_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "workbench")
    return Path(base) / "problems"


def unpacked(archive: Path) -> Path:
    """The archive's contents in the cache (unpacked on first use, keyed by the archive's SHA-256)."""
    try:
        st = archive.stat()
        digest = _digest(str(archive.resolve()), st.st_size, st.st_mtime_ns)
    except OSError as exc:
        raise SceneError(archive, "", f"cannot read the archive: {exc.strerror or exc}") from None
    target = cache_dir() / digest[:16]
    if not target.is_dir():
        try:
            unpack(archive, target)
        except (SceneError, OSError):
            if not target.is_dir():  # not another process that unpacked it first
                raise
    return target


@lru_cache(maxsize=16)
def _digest(path: str, size: int, mtime_ns: int) -> str:
    """SHA-256 of a file, once per (path, size, mtime): every problem of an archive names the archive."""
    del size, mtime_ns  # the cache key: a rewritten archive is hashed again
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def unpack(archive: Path, out: Path) -> list[str]:
    """Extract the YAML files of a problem archive into ``out`` (written whole or not at all); returns the
    family names (a family at the archive's top is named after ``out``). Only regular ``.yaml`` files are taken, with paths kept inside ``out``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SceneError(out, "", "exists and is not a folder")
    if out.exists() and any(out.iterdir()):
        raise SceneError(out, "", "the output folder exists and is not empty")
    with folder_atomic(out) as tmp:
        try:
            with tarfile.open(archive) as tar:
                members, total = [], 0
                for count, m in enumerate(tar):
                    if count >= MAX_ARCHIVE_MEMBERS:
                        raise SceneError(archive, "", f"more than {MAX_ARCHIVE_MEMBERS} entries")
                    if not m.isfile() or not m.name.lower().endswith((".yaml", ".yml")):
                        continue
                    total += m.size
                    if total > MAX_ARCHIVE_BYTES:
                        raise SceneError(archive, "", f"unpacks to more than {MAX_ARCHIVE_BYTES // 1024 ** 2} MiB")
                    members.append(m)
                tar.extractall(tmp, members=members, filter="data")
        except (tarfile.TarError, EOFError, OSError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SceneError(archive, "", f"not a readable problem archive ({first})") from None
        families(tmp)  # holds problems, every pair complete
    return list(families(out))

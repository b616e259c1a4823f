"""Self-collision pairs chosen the way MoveIt's setup assistant chooses them, on *our* collision geometry.

The setup assistant (``compute_default_collisions``) starts from every pair of links and switches off:

- ``adjacent``: links joined by a joint (links rigidly fixed together count as one link: here, geometries on the
  same joint are never paired, and geometries on a joint and on its parent joint are adjacent);
- ``default``: pairs in collision at the robot's default posture (here: closer than ``DEFAULT_MARGIN_M`` at
  ``Robot.neutral()``, the home posture every scene starts near);
- ``always``: pairs in collision in at least ``ALWAYS_FRACTION`` of ``SAMPLES`` random configurations;
- ``never``: pairs never in collision in all the samples. MoveIt drops them outright; we drop only those that also
  never come closer than ``NEVER_MARGIN_M`` in any sample (structurally apart, such as a base and a wrist that
  cannot reach it), so a pair that grazes in some postures stays checked.

It runs on the convex hulls the planner really checks, not on the meshes an SRDF was made for: that is why an
SRDF from elsewhere may not fit (a pair it keeps can be always in collision between hulls). Random configurations
are uniform within the joint limits, drawn from a fixed seed, so the result is reproducible.

An SRDF, when there is one, wins pair by pair: a pair it disables (``<disable_collisions>``) is off and a pair it
enables (``<enable_collisions>``, srdfdom 2) is on, whatever the computation says; every other pair is decided by
the rules above.

The result is computed once per robot and cached on disk as JSON (``$WORKBENCH_CACHE_DIR``, else
``$XDG_CACHE_HOME/planning-workbench``, else ``~/.cache/planning-workbench``), keyed by a hash of the URDF's text,
the collision geometry (hull vertices), the home posture, the joint limits and the constants below. Writes are
atomic; an unreadable or inconsistent cache file is recomputed and rewritten.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import numpy as np
import pinocchio as pin

from workbench.atomic import write_atomic
from workbench.errors import RobotError

ALGORITHM_VERSION = 1  # bump when the rules change: old cache files are then ignored
SAMPLES = 10_000  # random configurations: MoveIt setup assistant's default sampling density
SEED = 14  # random generator seed of the samples (reproducible pairs)
ALWAYS_FRACTION = 0.95  # "always": in collision in >= 95 % of the samples (MoveIt's default)
DEFAULT_MARGIN_M = 0.005  # "default": closer than 5 mm at the home posture (a velocity damper could not hold it)
NEVER_MARGIN_M = 0.05  # "never": no collision in any sample and never closer than 5 cm
CACHE_ENV = "WORKBENCH_CACHE_DIR"

OFF_REASONS = ("adjacent", "default", "always", "never", "srdf-disabled", "matrix-disabled")
ON_REASONS = ("checked", "srdf-enabled", "matrix-enabled")


@dataclass(frozen=True)
class PairDecision:
    a: str  # geometry names
    b: str
    reason: str  # one of OFF_REASONS (not checked) or ON_REASONS (checked)
    collision_fraction: float  # of the random samples in collision (hulls), 0..1
    min_distance_m: float  # smallest signed distance over the samples, m (negative: penetration)

    @property
    def checked(self) -> bool:
        return self.reason in ON_REASONS


@dataclass(frozen=True)
class SelfCollisionModel:
    decisions: tuple[PairDecision, ...]
    source: str  # one line: where the pairs came from (for `workbench check`)
    cache_file: str | None

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        return tuple((d.a, d.b) for d in self.decisions if d.checked)

    def count(self, reason: str) -> int:
        return sum(1 for d in self.decisions if d.reason == reason)


def cache_dir() -> Path:
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "planning-workbench"


# ---------------------------------------------------------------------------------------------- SRDF
def read_srdf(path: str | Path, link_names: set[str]) -> dict[frozenset[str], bool]:
    """``{frozenset({link1, link2}): enabled}`` from an SRDF's disable/enable_collisions entries."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"cannot read SRDF {path}: {exc}") from None
    out: dict[frozenset[str], bool] = {}
    for k, el in enumerate(root):
        if el.tag not in ("disable_collisions", "enable_collisions"):
            continue
        l1, l2 = el.get("link1"), el.get("link2")
        for field, value in (("link1", l1), ("link2", l2)):
            if value is None:
                raise RobotError(f"{path}: {el.tag} (entry {k}): missing attribute {field}")
            if value not in link_names:
                raise RobotError(f"{path}: {el.tag} (entry {k}): {field}: no link {value!r} in the URDF")
        out[frozenset((l1, l2))] = el.tag == "enable_collisions"
    return out


# ---------------------------------------------------------------------------------------------- computation
def _candidate_pairs(model: pin.Model, cmodel: pin.GeometryModel) -> list[tuple[str, str, bool]]:
    """(a, b, adjacent) for every pair of geometries on different joints."""
    out = []
    for ga, gb in combinations(cmodel.geometryObjects, 2):
        ja, jb = int(ga.parentJoint), int(gb.parentJoint)
        if ja == jb:
            continue  # rigidly attached: their distance never changes
        adjacent = model.parents[ja] == jb or model.parents[jb] == ja
        out.append((ga.name, gb.name, adjacent))
    return out


def sample_pairs(model: pin.Model, cmodel: pin.GeometryModel, pairs: list[tuple[str, str]], q_lower: np.ndarray,
                 q_upper: np.ndarray, samples: int = SAMPLES, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """Per pair: fraction of uniform random configurations in collision, smallest signed distance (m)."""
    gm = pin.GeometryModel()
    for g in cmodel.geometryObjects:
        gm.addGeometryObject(g.copy())
    for a, b in pairs:
        gm.addCollisionPair(pin.CollisionPair(gm.getGeometryId(a), gm.getGeometryId(b)))
    gd = pin.GeometryData(gm)  # after every structural change
    data = model.createData()
    rng = np.random.default_rng(seed)
    hits = np.zeros(len(pairs))
    dmin = np.full(len(pairs), np.inf)
    results = gd.distanceResults
    for _ in range(samples):
        q = rng.uniform(q_lower, q_upper)
        pin.computeDistances(model, data, gm, gd, q)
        d = np.fromiter((r.min_distance for r in results), float, len(pairs))
        hits += d <= 0.0
        np.minimum(dmin, d, out=dmin)
    return hits / max(samples, 1), dmin


def distances_at(model: pin.Model, cmodel: pin.GeometryModel, pairs: list[tuple[str, str]],
                 q: np.ndarray) -> np.ndarray:
    gm = pin.GeometryModel()
    for g in cmodel.geometryObjects:
        gm.addGeometryObject(g.copy())
    for a, b in pairs:
        gm.addCollisionPair(pin.CollisionPair(gm.getGeometryId(a), gm.getGeometryId(b)))
    gd = pin.GeometryData(gm)
    pin.computeDistances(model, model.createData(), gm, gd, np.asarray(q, dtype=float))
    return np.array([r.min_distance for r in gd.distanceResults])


def compute_decisions(model: pin.Model, cmodel: pin.GeometryModel, q_home: np.ndarray, q_lower: np.ndarray,
                      q_upper: np.ndarray, samples: int = SAMPLES) -> list[PairDecision]:
    """The setup assistant's rules (no SRDF applied) on the given geometry."""
    cands = _candidate_pairs(model, cmodel)
    pairs = [(a, b) for a, b, _ in cands]
    frac, dmin = sample_pairs(model, cmodel, pairs, q_lower, q_upper, samples)
    home = distances_at(model, cmodel, pairs, q_home)
    out = []
    for k, (a, b, adjacent) in enumerate(cands):
        if adjacent:
            reason = "adjacent"
        elif home[k] < DEFAULT_MARGIN_M:
            reason = "default"
        elif frac[k] >= ALWAYS_FRACTION:
            reason = "always"
        elif frac[k] == 0.0 and dmin[k] > NEVER_MARGIN_M:
            reason = "never"
        else:
            reason = "checked"
        out.append(PairDecision(a, b, reason, float(frac[k]), float(dmin[k])))
    return out


def _geometry_digest(cmodel: pin.GeometryModel) -> str:
    h = hashlib.sha256()
    for g in cmodel.geometryObjects:
        h.update(f"{g.name}|{int(g.parentJoint)}|".encode())
        h.update(np.round(np.asarray(g.placement.homogeneous), 9).tobytes())
        geom = g.geometry
        pts = None
        if hasattr(geom, "points"):
            try:
                pts = np.asarray(geom.points(), dtype=float)
            except TypeError:
                pts = None
        if pts is None:
            for attr in ("halfSide", "radius", "halfLength"):
                if hasattr(geom, attr):
                    h.update(np.round(np.atleast_1d(np.asarray(getattr(geom, attr), dtype=float)), 9).tobytes())
        else:
            h.update(type(geom).__name__.encode())
            h.update(np.round(pts, 9).tobytes())
    return h.hexdigest()


def cache_key(urdf_text: str, cmodel: pin.GeometryModel, q_home: np.ndarray, q_lower: np.ndarray,
              q_upper: np.ndarray, samples: int) -> str:
    meta = {
        "version": ALGORITHM_VERSION, "samples": samples, "seed": SEED, "always": ALWAYS_FRACTION,
        "default_margin_m": DEFAULT_MARGIN_M, "never_margin_m": NEVER_MARGIN_M,
        "urdf_sha256": hashlib.sha256(urdf_text.encode("utf-8")).hexdigest(),
        "geometry_sha256": _geometry_digest(cmodel),
        "q_home": [round(float(v), 9) for v in q_home], "q_lower": [round(float(v), 9) for v in q_lower],
        "q_upper": [round(float(v), 9) for v in q_upper],
    }
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()


def _read_cache(path: Path, key: str, expected: set[frozenset[str]]) -> list[PairDecision] | None:
    """The cached decisions, or None when the file is missing, unreadable or does not match the geometry."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("key") != key or doc.get("version") != ALGORITHM_VERSION:
            return None
        out = []
        for row in doc["pairs"]:
            d = PairDecision(str(row["a"]), str(row["b"]), str(row["reason"]), float(row["collision_fraction"]),
                             float(row["min_distance_m"]))
            if d.reason not in OFF_REASONS + ON_REASONS or d.reason.startswith("srdf"):
                return None
            out.append(d)
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if {frozenset((d.a, d.b)) for d in out} != expected or len(out) != len(expected):
        return None
    return out


def _override(decisions, entries: dict[frozenset[str], bool], link_of_geom: dict[str, str], label: str) -> list:
    out = []
    for d in decisions:
        enabled = entries.get(frozenset((link_of_geom[d.a], link_of_geom[d.b])))
        if enabled is None or enabled == d.checked:
            out.append(d)  # no entry, or the entry agrees: the earlier reason stays
        else:
            out.append(PairDecision(d.a, d.b, f"{label}-enabled" if enabled else f"{label}-disabled",
                                    d.collision_fraction, d.min_distance_m))
    return out


def select_self_pairs(model: pin.Model, cmodel: pin.GeometryModel, *, robot_name: str, urdf_text: str,
                      link_of_geom: dict[str, str], link_names: set[str], q_home: np.ndarray, q_lower: np.ndarray,
                      q_upper: np.ndarray, srdf_path: str | None = None, srdf_label: str = "SRDF",
                      samples: int = SAMPLES, cache: Path | None | bool = True,
                      matrix: dict[frozenset[str], bool] | None = None,
                      matrix_label: str = "allowed collision matrix") -> SelfCollisionModel:
    """Computed (or cached) decisions, then the SRDF's entries pair by pair, then ``matrix`` (a MoveIt scene's
    allowed collision matrix, ``{frozenset({link1, link2}): checked}``) pair by pair over both.

    ``cache``: True for the default folder, a path for another one, False/None to neither read nor write.
    """
    expected = {frozenset((a, b)) for a, b, _ in _candidate_pairs(model, cmodel)}
    key = cache_key(urdf_text, cmodel, q_home, q_lower, q_upper, samples)
    folder = cache_dir() if cache is True else (Path(cache) if cache else None)
    label = re.sub(r"[^A-Za-z0-9_.-]", "_", robot_name)[:40] or "robot"  # a user's label may hold any character
    path = folder / "self-collision" / f"{label}-{key[:16]}.json" if folder is not None else None
    decisions = _read_cache(path, key, expected) if path is not None else None
    origin = "cached" if decisions is not None else "computed"
    if decisions is None:
        decisions = compute_decisions(model, cmodel, q_home, q_lower, q_upper, samples)
        if path is not None:
            doc = {"version": ALGORITHM_VERSION, "key": key, "robot": robot_name, "samples": samples, "seed": SEED,
                   "always_fraction": ALWAYS_FRACTION, "default_margin_m": DEFAULT_MARGIN_M,
                   "never_margin_m": NEVER_MARGIN_M,
                   "pairs": [d.__dict__ for d in decisions]}
            try:
                write_atomic(path, json.dumps(doc, indent=1) + "\n")
            except OSError as exc:  # a read-only home: still plan, just recompute next time
                print(f"warning: cannot write the self-collision cache {path}: {exc}", file=sys.stderr)
                path = None

    if srdf_path:
        decisions = _override(decisions, read_srdf(srdf_path, link_names), link_of_geom, "srdf")
    if matrix:
        decisions = _override(decisions, matrix, link_of_geom, "matrix")
    model_ = SelfCollisionModel(tuple(decisions), "", None if path is None else str(path))
    counts = ", ".join(f"{r} {model_.count(r)}" for r in ("adjacent", "default", "always", "never"))
    text = f"{len(model_.pairs)} checked, {origin} from {samples} random samples on the convex hulls (off: {counts}"
    if srdf_path:
        text += (f"; {srdf_label} {srdf_path} turns {model_.count('srdf-disabled')} off and "
                 f"{model_.count('srdf-enabled')} on)")
    else:
        text += "; no SRDF)"
    if matrix:
        text += (f"; the {matrix_label} turns {model_.count('matrix-disabled')} off and "
                 f"{model_.count('matrix-enabled')} on")
    if path is not None:
        text += f", cache {path}"
    return SelfCollisionModel(tuple(decisions), text, model_.cache_file)

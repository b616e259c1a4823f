"""The roboplan peer plans on our collision model: the URDF and SRDF written from the world give roboplan the same
geometry and the same pairs, and its paths go through the dense verifier like every peer's."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest

from workbench.bench.roboplan_peer import available, plan_roboplan, world_description
from workbench.cli import main
from workbench.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
U_TRAP = str(ROOT / "scenes" / "u_trap.toml")
BOX_1 = str(ROOT / "tests" / "data" / "mbm" / "box.json") + "#box/1"  # walls that touch one another


def _roboplan_scene(world):
    import roboplan.core as rc

    with tempfile.TemporaryDirectory() as tmp:
        urdf, srdf, names = world_description(world, Path(tmp))
        scene = rc.Scene("w", rc.loadUrdfSceneDescriptionFromXml(urdf, [tmp]))
    scene.importSrdf(srdf)
    return scene, names


def test_roboplan_is_installed_by_setup() -> None:
    # scripts/setup.sh installs the peer (CI runs it): a missing peer is a failure, not a skip.
    assert available(), "roboplan not installed: bash scripts/setup.sh (pip install roboplan==0.7.0)"


def test_the_written_urdf_has_our_joints_and_one_link_per_geometry(tmp_path: Path) -> None:
    world = load_problem(U_TRAP).world
    urdf, srdf, names = world_description(world, tmp_path)
    assert tuple(names) == world.robot.joint_names
    n = len(world.geometries)
    assert all(f'<link name="g{k}">' in urdf for k in range(n))
    pairs = {frozenset(p) for p in world.coal.pairs.tolist()}  # the planner's pairs and the static ones
    assert srdf.count("<disable_collisions") == n * (n - 1) // 2 - len(pairs)
    assert (f'link1="g{min(next(iter(pairs)))}" link2="g{max(next(iter(pairs)))}"' not in srdf)
    # obstacles are geometry k >= n_robot_geoms: no obstacle/obstacle pair is left enabled
    obstacles = range(world.n_robot_geoms, n)
    assert all(f'<disable_collisions link1="g{a}" link2="g{b}"' in srdf for a in obstacles for b in obstacles if a < b)


@pytest.mark.parametrize("spec", [U_TRAP, BOX_1])
def test_roboplan_sees_our_collisions(spec: str) -> None:
    """On random configurations roboplan's check agrees with World.in_collision, except where one geometry lies
    wholly inside a hull (a triangle surface has no inside): there we see a collision and roboplan does not.
    roboplan never sees a collision we do not: no pair is checked that we leave out (adjacent links, touching
    walls)."""
    world = load_problem(spec).world
    scene, _ = _roboplan_scene(world)
    rng = np.random.default_rng(0)
    n, ours_only = 1500, 0
    for _ in range(n):
        q = rng.uniform(world.robot.q_lower, world.robot.q_upper)
        ours, theirs = world.in_collision(q), scene.hasCollisions(q)
        assert not (theirs and not ours), q
        if ours and not theirs:
            ours_only += 1
            assert world.clearance(q)[0] < -0.005  # deep inside, not a grazing contact
    assert ours_only <= 0.03 * n


@pytest.mark.slow
def test_roboplan_plans_and_its_path_is_verified() -> None:
    problem = load_problem(U_TRAP)
    res = plan_roboplan(problem, time_limit_s=10.0, seed=3)
    assert res.success, res.reason
    assert res.verification is not None and res.verification.ok
    assert np.allclose(res.path[0], problem.q_start) and np.allclose(res.path[-1], problem.q_goal)
    # the straight line collides in the U: the path turns
    assert len(res.path) >= 3
    st = res.stats
    assert st["plan_time_s"] == pytest.approx(st["solve_time_s"] + st["simplify_time_s"])


@pytest.mark.slow
def test_roboplan_through_the_harness(tmp_path: Path) -> None:
    out = tmp_path / "roboplan"
    assert main(["bench", U_TRAP, "--methods", "roboplan", "--time-limit", "10", "--out", str(out),
                 "--no-progress"]) == 0
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert [r["method"] for r in rows] == ["roboplan"]
    assert rows[0]["success"] is True, rows[0]["reason"]
    assert rows[0]["extra"]["setup_time_s"] > 0
    peers = json.loads((out / "summary.json").read_text())["meta"]["peers"]
    assert peers["roboplan"]["installed"] is True
    assert "PathShortcutter" in peers["roboplan"]["post_processing"]

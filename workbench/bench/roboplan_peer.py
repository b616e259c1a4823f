"""roboplan's compiled RRT-Connect and path shortcutter as a benchmark peer, on our collision model.

roboplan (PyPI ``roboplan``, C++ on pinocchio and coal) loads its robot from a URDF and an SRDF. For a comparison
of planners rather than of collision models, it is given a URDF written from the world itself
(``world_description``): the reduced arm (our joints, limits and joint placements; the fingers and every other
locked joint fixed where our model fixes them), one link per collision geometry of ours (the convex hulls, the
slab hulls of long links, the finger boxes, the payload) at its placement, and the obstacles as links fixed to
the root. The SRDF disables every pair of links that is not one of the world's collision pairs, so roboplan
checks exactly our pairs: our self-collision pairs, robot/obstacle and payload pairs, and no obstacle/obstacle
pair.

One difference stays: a URDF has no convex-hull element, so a hull is written as its triangle surface (an STL
file) and coal checks it as a triangle mesh. The surfaces are the same; a body wholly inside a hull, touching
none of its faces, is a collision for us and not for roboplan. The dense verifier, on our model, has the last
word on every path, as for every peer.

Edges are checked every ``collision_check_step_size`` in joint space (L2), set to the dense verifier's 1 cm of
robot-point motion (``rrtconnect.verifier_check_step_rad``), as for OMPL; the shortcutter checks at the same
step. The reported planning time is RRT-Connect plus the shortcutter; building roboplan's scene (writing and
parsing the URDF) is set-up, reported apart as ``setup_time_s``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from workbench.bench.rrtconnect import RRTResult, finish_path, verifier_check_step_rad
from workbench.planner.params import PlannerParams
from workbench.problem import Problem

GROUP = "arm"
MAX_NODES = 1_000_000  # per tree: the time limit ends a search, not roboplan's default cap of 1,000 nodes
SHORTCUT_ITERATIONS = 100  # roboplan's default max_iters of PathShortcuttingOptions
SETTINGS = {
    "library": "roboplan 0.7.0 (PyPI, C++ on pinocchio and coal)",
    "planner": "roboplan.rrt.RRT with RRTOptions(rrt_connect=True, collision_check_use_bisection=True, "
               f"max_nodes={MAX_NODES}), other options at roboplan's defaults (max_connection_distance 3.0 rad, "
               "goal_biasing_probability 0.15)",
    "collision_model": "a URDF written from the world: our convex hulls (as their triangle surfaces, coal BVH), "
                       "slab hulls, finger boxes and obstacles, and an SRDF that leaves exactly the world's "
                       "collision pairs enabled (no obstacle/obstacle pair); the fingers are fixed as in our model",
    "collision_check_step_size": "1 cm / ||r|| rad (L2 in joint space), as the OMPL peer: at most 1 cm of any "
                                 "robot point between checks",
    "post_processing": f"roboplan.core.PathShortcutter (max_iters {SHORTCUT_ITERATIONS}, max_step_size as the "
                       "planner's check step), then densified to 0.05 rad steps",
    "time": "RRT-Connect plus the shortcutter; the scene's set-up (URDF written and parsed) is setup_time_s",
    "time_limit": "--time-limit seconds as max_planning_time (the shortcutter not included in it)",
    "seed": "RRT.setRngSeed(task seed), PathShortcuttingOptions(seed=task seed)",
}

# pinocchio joint model -> (URDF joint type, axis in the joint frame or None for the model's own axis)
_JOINTS = {
    "JointModelRX": ("revolute", (1.0, 0.0, 0.0)), "JointModelRY": ("revolute", (0.0, 1.0, 0.0)),
    "JointModelRZ": ("revolute", (0.0, 0.0, 1.0)), "JointModelRevoluteUnaligned": ("revolute", None),
    "JointModelPX": ("prismatic", (1.0, 0.0, 0.0)), "JointModelPY": ("prismatic", (0.0, 1.0, 0.0)),
    "JointModelPZ": ("prismatic", (0.0, 0.0, 1.0)), "JointModelPrismaticUnaligned": ("prismatic", None),
}


def available() -> bool:
    try:
        import roboplan.core  # noqa: F401
        import roboplan.rrt  # noqa: F401
    except Exception:  # noqa: BLE001  (ImportError, or a missing shared library underneath)
        return False
    return True


def _origin(placement) -> str:
    import pinocchio as pin

    xyz = " ".join(f"{v:.17g}" for v in np.asarray(placement.translation, dtype=float))
    rpy = " ".join(f"{v:.17g}" for v in pin.rpy.matrixToRpy(np.asarray(placement.rotation, dtype=float)))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _geometry_element(geom, mesh_path: Path) -> str:
    """The URDF <geometry> of a coal shape; a convex hull or a mesh is written to ``mesh_path`` as STL."""
    import coal
    import trimesh

    if isinstance(geom, coal.Box):
        size = " ".join(f"{2.0 * v:.17g}" for v in np.asarray(geom.halfSide, dtype=float))
        return f'<box size="{size}"/>'
    if isinstance(geom, coal.Sphere):
        return f'<sphere radius="{geom.radius:.17g}"/>'
    if isinstance(geom, coal.Cylinder):
        return f'<cylinder radius="{geom.radius:.17g}" length="{2.0 * geom.halfLength:.17g}"/>'
    if type(geom).__name__.startswith("Convex"):
        vertices = np.asarray(geom.points(), dtype=float)
        faces = []
        for i in range(geom.num_polygons):
            t = geom.polygons(i)
            faces.append([int(t[0]), int(t[1]), int(t[2])])
    elif hasattr(geom, "num_tris"):
        vertices = np.asarray(geom.vertices(), dtype=float)
        faces = [[int(t[0]), int(t[1]), int(t[2])] for t in (geom.tri_indices(i) for i in range(geom.num_tris))]
    else:
        raise RuntimeError(f"the roboplan peer cannot write a {type(geom).__name__} as URDF geometry")
    trimesh.Trimesh(vertices=vertices, faces=np.array(faces, dtype=int), process=False).export(str(mesh_path))
    return f"<mesh filename={quoteattr(str(mesh_path))}/>"


def world_description(world, mesh_dir: Path) -> tuple[str, str, list[str]]:
    """(URDF, SRDF, joint names) of the world as roboplan loads it: the reduced arm, one link ``g<k>`` per
    collision geometry ``k`` of ours, obstacles fixed to the root link, and an SRDF that disables every link
    pair that is not one of the world's collision pairs. Meshes go to ``mesh_dir``."""
    model, (gm, _) = world.model, world.pinocchio_geometry()
    links = ['<link name="root"/>']
    joints = []
    body = {0: "root"}
    names = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = _JOINTS.get(jm.shortname())
        if kind is None or jm.nq != 1:
            raise RuntimeError(f"the roboplan peer cannot write joint {model.names[j]!r} ({jm.shortname()})")
        urdf_type, axis = kind
        if axis is None:
            axis = tuple(float(v) for v in np.asarray(jm.extract().axis, dtype=float))
        body[j] = f"body{j}"
        names.append(model.names[j])
        links.append(f'<link name="body{j}"/>')
        iq = jm.idx_q
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        vel = float(model.velocityLimit[jm.idx_v]) or 1.0
        effort = float(model.effortLimit[jm.idx_v]) or 1.0
        joints.append(
            f'<joint name={quoteattr(model.names[j])} type="{urdf_type}"><parent link="{body[model.parents[j]]}"/>'
            f'<child link="body{j}"/>{_origin(model.jointPlacements[j])}'
            f'<axis xyz="{axis[0]:.17g} {axis[1]:.17g} {axis[2]:.17g}"/>'
            f'<limit lower="{lo:.17g}" upper="{hi:.17g}" velocity="{vel:.17g}" effort="{effort:.17g}"/></joint>')
    for k, go in enumerate(gm.geometryObjects):
        element = _geometry_element(go.geometry, mesh_dir / f"g{k}.stl")
        links.append(f'<link name="g{k}"><collision><geometry>{element}</geometry></collision></link>')
        joints.append(f'<joint name="g{k}_fixed" type="fixed"><parent link="{body[int(go.parentJoint)]}"/>'
                      f'<child link="g{k}"/>{_origin(go.placement)}</joint>')
    urdf = '<?xml version="1.0"?>\n<robot name="workbench_world">\n' + "\n".join(links + joints) + "\n</robot>\n"

    enabled = {frozenset((int(p.first), int(p.second))) for p in gm.collisionPairs}
    n = len(gm.geometryObjects)
    disabled = [f'<disable_collisions link1="g{a}" link2="g{b}" reason="Never"/>'
                for a in range(n) for b in range(a + 1, n) if frozenset((a, b)) not in enabled]
    group = "".join(f"<joint name={quoteattr(name)}/>" for name in names)
    srdf = ('<?xml version="1.0"?>\n<robot name="workbench_world">\n'
            f'<group name="{GROUP}">{group}</group>\n' + "\n".join(disabled) + "\n</robot>\n")
    return urdf, srdf, names


def plan_roboplan(problem: Problem, *, time_limit_s: float, params: PlannerParams | None = None,
                  verify: bool = True, seed: int | None = None) -> RRTResult:
    try:
        import roboplan.core as rc
        import roboplan.rrt as rr
    except Exception as exc:  # noqa: BLE001
        raise RuntimeError(f"roboplan is not installed ({type(exc).__name__}: {exc}); "
                           "pip install roboplan==0.7.0") from None
    problem.require_valid()
    world = problem.world
    step = verifier_check_step_rad(world)
    seed = 1 if seed is None else int(seed) % (2 ** 31)
    t_setup = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="roboplan-") as tmp:
        urdf, srdf, names = world_description(world, Path(tmp))
        scene = rc.Scene("workbench_world", rc.loadUrdfSceneDescriptionFromXml(urdf, [tmp]))
    scene.importSrdf(srdf)
    scene.setRngSeed(seed)
    setup_s = time.perf_counter() - t_setup
    q_start = np.array(problem.q_start, dtype=float)
    q_goal = np.array(problem.q_goal, dtype=float)
    options = rr.RRTOptions(group_name=GROUP, rrt_connect=True, collision_check_step_size=step,
                            collision_check_use_bisection=True, max_planning_time=float(time_limit_s),
                            max_nodes=MAX_NODES)
    planner = rr.RRT(scene, options)
    planner.setRngSeed(seed)
    stats: dict[str, Any] = {"iterations": 0, "deadlocks": 0, "subgoals": 0, "motion_check_step_rad": step,
                             "setup_time_s": setup_s}
    t0 = time.perf_counter()
    try:
        path = planner.plan(rc.JointConfiguration(names, q_start), rc.JointConfiguration(names, q_goal))
    except RuntimeError as exc:  # roboplan raises when it finds no path, and on an invalid start or goal
        path, failure = None, str(exc)
    else:
        failure = "" if path is not None else "no path"
    solve_s = time.perf_counter() - t0
    stats.update(solve_time_s=solve_s, mode="reached" if path is not None else "failed")
    if path is None:
        reason = f"roboplan: {failure or 'no path'} (time limit {time_limit_s:g} s)"
        stats.update(path_length_rad=None, waypoints=0, min_clearance_m=None, success=False, plan_time_s=solve_s,
                     simplify_time_s=0.0, reason=reason)
        return RRTResult(False, reason, stats, None, None, None)
    stats["raw_waypoints"] = len(path.positions)
    t1 = time.perf_counter()
    shortcutter = rc.PathShortcutter(scene, rc.PathShortcuttingOptions(
        group_name=GROUP, max_step_size=step, max_iters=SHORTCUT_ITERATIONS, seed=seed))
    short = shortcutter.shortcut(path)
    stats["simplify_time_s"] = time.perf_counter() - t1
    stats["plan_time_s"] = solve_s + stats["simplify_time_s"]
    path_arr = np.array([np.asarray(q, dtype=float) for q in short.positions])
    return finish_path(problem, path_arr, stats, params=params, method="roboplan", verify=verify)

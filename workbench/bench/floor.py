"""Where the time of one iteration goes, against the floor of what any implementation of the step must pay.

For each problem (the paper scenes, and with ``--floor-sample N`` the first N problems of each
MotionBenchMaker family given) the ``full`` method is planned ``PLAN_REPEATS`` times in this process (the
plans are deterministic: the same iterations every time) and every part of every iteration (proximity, facet
switch, QP, local graph, and the whole iteration) keeps its minimum over the repeats, the cost without
interference from other processes, as the floor's best-of-``REPEATS`` does. An iteration "outside graph
search" is one that did not run the local graph; the figures are medians over those iterations (and means by
part), "other" being the rest of the iteration (rows stacking, bounds, dead-lock detector, bookkeeping).

The floor, measured on the same machine in the same run at configurations along that plan's own path, in
slices between the plans (the first plan, every fifth configuration along the path, the second plan, the next
fifth...): a drift of the machine's speed during the run then reaches both sides of the ratio.

  distances  ``pin.computeDistances`` over all pairs of the world (one call: narrow phase of every pair, no
             broad phase, no Jacobians), median over the configurations;
  QP         one solve of the step QP alone with the same rows the planner builds at that configuration (7
             variables, the velocity-damper rows of the active pairs plus joint-limit rows, the step bounds),
             by the planner's solver called directly with its workspace reused (piqp: a set-up
             ``DenseSolver``, ``update`` + ``solve``; daqp: ``daqp.solve``; active_set: the compiled
             ``_projection_kernel.project``), median over the configurations
             with at least one row. For continuity with earlier tables the same QP through
             ``qpsolvers.solve_qp(..., solver="piqp")`` is reported beside it (``qp_qpsolvers_piqp_us_median``).

The level-1 graph evaluation (26 cells: IK, segment checks, proximity, cost) is timed at the dead-lock of the
constraints method on each problem that has one: ``LocalGraph.search`` capped at level 1, ``GRAPH_REPEATS``
runs, median and minimum.

The proximity micro-benchmark times ``workbench.collision.proximity.active_pairs`` (every pair within d_i with witness
points, normals and Jacobian rows) for the Panda among 10 box obstacles, median µs over collision-free
configurations that have active pairs; the target is at most ``PROXIMITY_TARGET_US``.

The machine's load average is recorded before and after each problem: on a shared machine the wall-clock
medians move with it (the per-iteration minimum over repeats removes most of it). The level-1 graph
evaluation, milliseconds long and so often pre-empted, is also given in the thread's CPU time
(``time.thread_time``). (CPU time was tried for the iterations too: each of the stepper's ~15 clock reads
per iteration is then a system call, which inflates the parts more than the waiting it removes.)
"""

from __future__ import annotations

import math
import os
import platform
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

PROXIMITY_TARGET_US = 150.0
ITERATION_TARGET_RATIO = 2.0  # one full iteration outside graph search, median, at most this x the floor
LEVEL1_TARGET_MS = 2.0
N_SAMPLES = 200  # configurations per problem for the floor
REPEATS = 5  # timings per configuration (the minimum is kept: the cost without interference)
PLAN_REPEATS = 5  # plans per problem for the per-iteration breakdown (the minimum per iteration is kept)
GRAPH_REPEATS = 20
PARTS = ("proximity", "facet", "qp", "displacement", "graph")  # displacement: the facet switch and its QPs in one call
_STEP_PARTS = ("proximity", "facet", "qp", "displacement")  # the parts of an iteration outside graph search


def _median_us(samples: Sequence[float]) -> float | None:
    return float(np.median(samples) * 1e6) if len(samples) else None


def _time_call(fn, repeats: int = REPEATS) -> float:
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return None


class _DirectQP:
    """The floor's QP: the planner's solver called directly with its workspace reused (see the module doc)."""

    def __init__(self, solver: str):
        self.solver = solver
        self._piqp: dict = {}

    def prepare(self, P, qv, G, h, lb, ub):
        """A callable that solves this QP once (set-up outside the timing, as the planner's reuse does)."""
        if self.solver == "active_set":
            from workbench.planner._projection_kernel import project

            d = np.ascontiguousarray(-qv)
            return lambda: project(G, h, lb, ub, d, 200)
        if self.solver == "daqp":
            import daqp

            bu = np.concatenate([ub, h])
            bl = np.concatenate([lb, np.full(len(h), -1e30)])
            return lambda: daqp.solve(P, qv, G, bu, bl)
        import piqp

        s = piqp.DenseSolver()
        s.settings.verbose = False
        s.setup(P, qv, None, None, G, None, h, lb, ub)
        s.solve()

        def run():
            s.update(c=qv, G=G, h_u=h, x_l=lb, x_u=ub)
            s.solve()
        return run


def _plan_once(problem, params, *, verify: bool):
    """(PlanResult, per-iteration timing dicts) of one run of ``full``."""
    from workbench.planner.run import plan

    rows: list[dict] = []
    res = plan(problem, method="full", params=params, callback=lambda snap: rows.append(dict(snap.timings_ms)),
               verify=verify)
    return res, rows


def _breakdown(runs: list[list[dict]]) -> dict[str, Any]:
    """Per iteration the minimum over the runs of each part; medians and means over the iterations outside
    graph search (the last, finishing step of a plan has no parts and is left out)."""
    n = len(runs[0])
    same = [r for r in runs if len(r) == n]  # deterministic plans: all of them
    keys = ("total",) + PARTS
    mins = {k: np.array([min(r[i].get(k, 0.0) for r in same) for i in range(n)]) for k in keys}
    measured = np.array([("proximity" in runs[0][i]) for i in range(n)])
    no_graph = measured & (mins["graph"] == 0.0) & np.array(["graph" not in runs[0][i] for i in range(n)])
    sel = np.flatnonzero(no_graph)
    out: dict[str, Any] = {"runs": len(same), "iterations_measured": int(sel.size),
                           "graph_iterations": int(np.sum(measured & ~no_graph))}
    if sel.size == 0:
        return out
    tot = mins["total"][sel]
    other = tot - sum(mins[k][sel] for k in _STEP_PARTS)
    out["iteration_us_median"] = float(np.median(tot) * 1e3)
    out["iteration_us_mean"] = float(np.mean(tot) * 1e3)
    out["iteration_us_p90"] = float(np.percentile(tot, 90) * 1e3)
    out["part_us_median"] = {k: float(np.median(mins[k][sel]) * 1e3) for k in _STEP_PARTS}
    out["part_us_median"]["other"] = float(np.median(other) * 1e3)
    out["part_us_mean"] = {k: float(np.mean(mins[k][sel]) * 1e3) for k in _STEP_PARTS}
    out["part_us_mean"]["other"] = float(np.mean(other) * 1e3)
    with_facet = mins["facet"][sel] > 0
    out["facet_iterations"] = int(np.sum(with_facet))
    out["facet_us_median_when_run"] = float(np.median(mins["facet"][sel][with_facet]) * 1e3) if with_facet.any() \
        else None
    return out


def _graph_level1(problem, params, d_s_pair, repeats: int = GRAPH_REPEATS) -> dict[str, Any] | None:
    """Level-1 evaluation at the dead-lock of the constraints method (None when it reaches the goal)."""
    from workbench.planner.local_graph import LocalGraph
    from workbench.planner.run import plan

    res = plan(problem, method="constraints", params=params, verify=False)
    st = res.stepper
    if st.snapshot.mode == "reached":
        return None
    q = np.array(st.q)
    p1 = params.replace(graph_max_level=1)
    graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=d_s_pair)
    r = graph.search(q, p1)  # warm-up
    times, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.thread_time()
        r = graph.search(q, p1)
        times.append(time.perf_counter() - t)
        cpu.append(time.thread_time() - c)
    cells = getattr(r, "cells", ())
    statuses: dict[str, int] = {}
    for c in cells:
        statuses[c.status] = statuses.get(c.status, 0) + 1
    return {"runs": repeats, "ms_median": float(np.median(times) * 1e3), "ms_min": float(min(times) * 1e3),
            "ms_max": float(max(times) * 1e3), "cpu_ms_median": float(np.median(cpu) * 1e3),
            "cpu_ms_min": float(min(cpu) * 1e3), "cells": len(cells), "statuses": statuses,
            "reason": getattr(r, "reason", ""), "deadlock_iteration": int(st.iteration)}


def scene_floor(spec: str, *, time_limit_s: float = 20.0, assignments: Sequence[str] = (),
                plan_repeats: int = PLAN_REPEATS, graph: bool = True) -> dict[str, Any]:
    """Breakdown of ``full`` on one problem and the floor measured along its path."""
    import pinocchio as pin
    import qpsolvers

    from workbench.planner.limits import step_bounds
    from workbench.planner.task import goal_step
    from workbench.problem import load_problem
    from workbench.collision.proximity import active_pairs
    from workbench.collision.world import GJK_MAX_ITERATIONS, GJK_TOLERANCE

    problem = load_problem(spec)
    path_part, _, frag = str(spec).partition("#")
    out: dict[str, Any] = {"scene": str(spec), "name": frag or Path(path_part).stem,
                           "family": frag.rpartition("/")[0] if frag else "scenes", "load_before": _load()}
    if not problem.valid:
        out["skipped"] = "invalid start or goal: " + "; ".join(
            f"{lab} {c.reason()}" for lab, c in (("start", problem.start), ("goal", problem.goal)) if not c.valid)
        return out
    params = problem.params.with_strings(list(assignments)) if assignments else problem.params
    params = params.replace(time_budget_s=float(time_limit_s))
    # The plans and the floor alternate: the first plan, then a slice of the floor's configurations (every
    # repeats-th along the path, so each slice samples the whole path), the next plan, the next slice... A drift
    # of the machine's speed (seen here: 2x within a minute) then reaches both sides of the ratio alike. Each
    # configuration is still timed REPEATS times in a row, its minimum kept.
    repeats = max(1, int(plan_repeats))
    result, rows = _plan_once(problem, params, verify=True)
    runs = [rows]
    st = result.stats
    stepper = result.stepper
    world = problem.world
    path = np.array(stepper.path)
    idx = np.unique(np.linspace(0, len(path) - 1, min(N_SAMPLES, len(path))).round().astype(int))
    model, data = world.model, world.data
    gm, _ = world.pinocchio_geometry()  # the floor: pinocchio's distance loop over every pair
    gd = pin.GeometryData(gm)
    for req in gd.distanceRequests:
        req.gjk_tolerance, req.gjk_max_iterations = GJK_TOLERANCE, GJK_MAX_ITERATIONS
    for k in world.cloud_pairs.tolist():  # a cloud tile's octree (0.1 ms a pair in coal): the compiled phase's
        gd.deactivateCollisionPair(k)
    nv = model.nv
    P = np.eye(nv)
    lower, upper = world.robot.q_lower, world.robot.q_upper
    direct = _DirectQP(params.qp_solver)

    def floor_at(i: int):
        """(distances s, proximity s, active pairs, (QP rows, direct QP s, qpsolvers QP s) or None) at path[i]."""
        q = path[i]
        dist = _time_call(lambda: pin.computeDistances(model, data, gm, gd, q))
        prox = _time_call(lambda: active_pairs(world, q, params.d_i_m, features=False))
        pairs = active_pairs(world, q, params.d_i_m, features=False)
        G, h, _ = stepper.local.rows(q, pairs)
        if G.shape[0] == 0:
            return dist, prox, len(pairs), None
        lb, ub = step_bounds(q, lower, upper, params.step_rad)
        qv = -np.clip(goal_step(q, problem.q_goal, params.step_rad), lb, ub)
        solve_once = direct.prepare(P, qv, G, h, lb, ub)
        t_direct = _time_call(solve_once)
        t_qpsolvers = _time_call(lambda: qpsolvers.solve_qp(P, qv, G, h, lb=lb, ub=ub, solver="piqp"))
        return dist, prox, len(pairs), (int(G.shape[0]), t_direct, t_qpsolvers)

    floor_of = {}  # (the configurations are timed out of order, every repeats-th along the path in each slice)
    for r in range(repeats):
        if r:
            runs.append(_plan_once(problem, params, verify=False)[1])
        for i in idx[r::repeats].tolist():
            floor_of[i] = floor_at(i)
    t_dist, t_qp, t_qp_qpsolvers, t_prox, rows_n, active_n = [], [], [], [], [], []
    for i in idx.tolist():  # the figures in path order, as one pass over idx would give them
        dist, prox, n_active, qp = floor_of[i]
        t_dist.append(dist)
        t_prox.append(prox)
        active_n.append(n_active)
        if qp is not None:
            rows_n.append(qp[0])
            t_qp.append(qp[1])
            t_qp_qpsolvers.append(qp[2])
    bd = _breakdown(runs)
    out.update(success=bool(result.success), reason=result.reason, iterations=int(st["iterations"]),
               qp_solver=params.qp_solver, breakdown=bd,
               iteration_ms_median=bd.get("iteration_us_median", 0.0) / 1e3,
               iteration_ms_median_single_run=float(st["iteration_time_ms_median"]),
               per_iteration_ms_mean={k: float(v) for k, v in st["time_per_iteration_ms"].items()},
               pairs_total=int(world.n_pairs + len(world.static_pairs)), obstacles=len(world.obstacles))
    dist_us, qp_us = _median_us(t_dist), _median_us(t_qp)
    floor_us = (dist_us or 0.0) + (qp_us or 0.0)
    qps_us = _median_us(t_qp_qpsolvers)
    out["floor"] = {
        "configurations": int(len(idx)),
        "compute_distances_all_pairs_us_median": dist_us,
        "qp_solver": params.qp_solver,
        "qp_direct_us_median": qp_us,
        "qp_qpsolvers_piqp_us_median": qps_us,
        "qp_piqp_us_median": qp_us if params.qp_solver == "piqp" else qps_us,  # the older field name
        "qp_rows_median": float(np.median(rows_n)) if rows_n else 0.0,
        "qp_configurations": len(t_qp),
        "floor_us": floor_us,
        "floor_qpsolvers_us": (dist_us or 0.0) + (qps_us or 0.0),
        "active_pairs_us_median": _median_us(t_prox),
        "active_pairs_count_median": float(np.median(active_n)) if active_n else 0.0,
    }
    it_us = bd.get("iteration_us_median")
    out["iteration_over_floor"] = (it_us / floor_us) if (it_us and floor_us > 0) else None
    out["iteration_over_floor_qpsolvers"] = (it_us / out["floor"]["floor_qpsolvers_us"]) \
        if (it_us and out["floor"]["floor_qpsolvers_us"] > 0) else None
    if graph:
        try:
            out["graph_level1"] = _graph_level1(problem, params, stepper.d_s_pair)
        except Exception as exc:  # noqa: BLE001  (the graph's interface is another module's)
            out["graph_level1"] = {"error": f"{type(exc).__name__}: {exc}"}
    out["load_after"] = _load()
    return out


def proximity_world(n_boxes: int = 10, seed: int = 0):
    """The Panda among ``n_boxes`` boxes placed around it (fixed seed): the micro-benchmark's world."""
    from workbench.model.robot import load_robot
    from workbench.scene.model import Obstacle, Pose, Shape
    from workbench.collision.world import World

    rng = np.random.default_rng(seed)
    obstacles = []
    for k in range(n_boxes):
        ang = 2 * math.pi * k / n_boxes + rng.uniform(-0.2, 0.2)
        r = rng.uniform(0.35, 0.65)
        z = rng.uniform(0.05, 0.85)
        size = tuple(float(s) for s in rng.uniform(0.06, 0.20, 3))
        yaw = rng.uniform(-math.pi, math.pi)
        quat = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        obstacles.append(Obstacle(f"box{k}", Shape("box", size=size),  # type: ignore[arg-type]
                                  Pose((r * math.cos(ang), r * math.sin(ang), z), quat)))
    return World(load_robot("panda"), tuple(obstacles))


def proximity_microbenchmark(*, n_boxes: int = 10, d_i: float = 0.10, n_configs: int = 200, repeats: int = 20,
                             seed: int = 0) -> dict[str, Any]:
    """Median µs of ``active_pairs`` (all pairs within ``d_i`` with Jacobian rows) over configurations."""
    from workbench.collision.proximity import active_pairs

    world = proximity_world(n_boxes, seed)
    rng = np.random.default_rng(seed + 1)
    lo, hi = world.robot.q_lower, world.robot.q_upper
    configs = []
    tries = 0
    while len(configs) < n_configs and tries < 50 * n_configs:
        tries += 1
        q = rng.uniform(lo, hi)
        if world.in_collision(q):
            continue
        if len(active_pairs(world, q, d_i, features=False)) == 0:
            continue
        configs.append(q)
    for q in configs[:10]:  # warm-up
        active_pairs(world, q, d_i, features=False)
    per_config, per_config_feat, counts, obstacle_counts = [], [], [], []
    for q in configs:
        samples = []
        for _ in range(repeats):
            t = time.perf_counter()
            active_pairs(world, q, d_i, features=False)
            samples.append(time.perf_counter() - t)
        per_config.append(float(np.median(samples)))
        per_config_feat.append(_time_call(lambda: active_pairs(world, q, d_i, features=True), 5))
        ps = active_pairs(world, q, d_i, features=False)
        counts.append(len(ps))
        obstacle_counts.append(int(np.sum(ps.obstacle >= 0)))
    median_us = _median_us(per_config)
    return {
        "robot": "panda", "boxes": n_boxes, "d_i_m": d_i, "configurations": len(configs), "repeats": repeats,
        "pairs_total": int(world.n_pairs), "active_pairs_median": float(np.median(counts)) if counts else 0.0,
        "active_pairs_max": int(max(counts)) if counts else 0,
        "active_obstacle_pairs_median": float(np.median(obstacle_counts)) if obstacle_counts else 0.0,
        "active_pairs_us_median": median_us,
        "active_pairs_us_p90": float(np.percentile(per_config, 90) * 1e6) if per_config else None,
        "active_pairs_with_features_us_median": _median_us(per_config_feat),
        "target_us": PROXIMITY_TARGET_US,
        "meets_target": bool(median_us is not None and median_us <= PROXIMITY_TARGET_US),
    }


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:  # pragma: no cover
        pass
    return platform.processor()


def run_floor(scenes: Sequence[str], *, time_limit_s: float = 20.0, assignments: Sequence[str] = (),
              plan_repeats: int = PLAN_REPEATS, graph: bool = True, micro: bool = True) -> dict[str, Any]:
    """The breakdown of every problem and the proximity micro-benchmark, in this process."""
    t0 = time.perf_counter()
    rows = []
    for s in scenes:
        try:
            rows.append(scene_floor(s, time_limit_s=time_limit_s, assignments=assignments,
                                    plan_repeats=plan_repeats, graph=graph))
        except Exception as exc:  # noqa: BLE001  (one bad scene must not end the run)
            rows.append({"scene": str(s), "name": Path(str(s)).stem, "skipped": f"error: {type(exc).__name__}: {exc}"})
    import pinocchio as pin
    import qpsolvers

    return {"host": platform.node(), "machine": platform.machine(), "processor": _cpu(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "pinocchio": pin.__version__, "qpsolvers": qpsolvers.__version__,
            "plan_repeats": plan_repeats, "scenes": rows, "proximity": proximity_microbenchmark() if micro else None,
            "elapsed_s": time.perf_counter() - t0}


def _f(v: Any, spec: str = ".1f") -> str:
    return "–" if v is None else format(v, spec)


def floor_markdown(floor: dict[str, Any]) -> str:
    lines = ["## Per-iteration cost of `full` vs the floor", "",
             f"Measured in the benchmark's main process before the tasks ran ({floor.get('host', '')}: "
             f"{floor.get('processor', '')}, {floor.get('cpus', '?')} CPUs; pinocchio {floor.get('pinocchio', '?')}). "
             f"`full` planned {floor.get('plan_repeats', PLAN_REPEATS)} times per problem, each part of each "
             "iteration its minimum over the runs; iteration and parts: medians over the iterations outside graph "
             "search (facet + QPs: the iterations where one compiled call ran the facet switch and both QPs, "
             "which it does not split; facet and QP: the others; other = rows, bounds, detector, bookkeeping; "
             "means in floor.json). Floor: "
             "`pin.computeDistances` over all pairs plus one QP of the same rows by the planner's solver called "
             "directly (medians over configurations along the plan's path, best of 5 each); the last column "
             "takes the QP through qpsolvers instead, as earlier tables did.", "",
             "| problem | result | iterations | iteration median | proximity | facet | QP | facet + QPs (one call) | other | "
             "floor: distances (all pairs) | floor: QP (rows) | floor total | iteration / floor | "
             "level-1 graph (median) | load | iteration / floor (qpsolvers QP) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in floor.get("scenes", []):
        if "skipped" in s:
            lines.append(f"| {s['name']} | skipped: {s['skipped']} |" + " |" * 14)
            continue
        bd, fl = s.get("breakdown", {}), s["floor"]
        pm = bd.get("part_us_median", {})
        res = "solved" if s["success"] else f"failed ({s['reason'][:40]})"
        g1 = s.get("graph_level1") or {}
        g1s = (f"{g1['ms_median']:.2f} ms (CPU {g1['cpu_ms_median']:.2f} ms)" if "ms_median" in g1
               else ("no dead-lock" if not g1 else "–"))
        load = s.get("load_before")
        lines.append(
            f"| {s['name']} | {res} | {s['iterations']} | {_f(bd.get('iteration_us_median'), '.0f')} µs | "
            f"{_f(pm.get('proximity'), '.0f')} µs | {_f(pm.get('facet'), '.0f')} µs | {_f(pm.get('qp'), '.0f')} µs | "
            f"{_f(pm.get('displacement'), '.0f')} µs | {_f(pm.get('other'), '.0f')} µs | {_f(fl['compute_distances_all_pairs_us_median'], '.0f')} µs "
            f"({s['pairs_total']} pairs) | {_f(fl['qp_direct_us_median'], '.0f')} µs ({fl['qp_rows_median']:.0f}, "
            f"{fl['qp_solver']}) | {fl['floor_us']:.0f} µs | {_f(s['iteration_over_floor'], '.2f')}× | {g1s} | "
            f"{load[0] if load else '–'} | {_f(s.get('iteration_over_floor_qpsolvers'), '.2f')}× |")
    ratios = [s["iteration_over_floor"] for s in floor.get("scenes", []) if s.get("iteration_over_floor")]
    g1 = [s["graph_level1"]["ms_median"] for s in floor.get("scenes", [])
          if isinstance(s.get("graph_level1"), dict) and "ms_median" in s["graph_level1"]]
    if ratios:
        lines += ["", f"Iteration / floor over {len(ratios)} problems: median {np.median(ratios):.2f}×, max "
                      f"{max(ratios):.2f}× (target <= {ITERATION_TARGET_RATIO:g}×: "
                      f"{'met on every problem' if max(ratios) <= ITERATION_TARGET_RATIO else 'not met'}; within it "
                      f"on {sum(r <= ITERATION_TARGET_RATIO for r in ratios)} of {len(ratios)})."]
    if g1:
        g1c = [s["graph_level1"]["cpu_ms_median"] for s in floor.get("scenes", [])
               if isinstance(s.get("graph_level1"), dict) and "cpu_ms_median" in s["graph_level1"]]
        lines += [f"Level-1 graph evaluation over {len(g1)} dead-locks: median of medians {np.median(g1):.2f} ms, "
                  f"max {max(g1):.2f} ms; CPU time {np.median(g1c):.2f} ms, max {max(g1c):.2f} ms "
                  f"(target <= {LEVEL1_TARGET_MS:g} ms: within it on {sum(v <= LEVEL1_TARGET_MS for v in g1)} of "
                  f"{len(g1)})."]
    m = floor.get("proximity")
    if m:
        verdict = "meets" if m["meets_target"] else "misses"
        lines += ["", "## Proximity layer micro-benchmark", "",
                  f"`workbench.collision.proximity.active_pairs` (all pairs within d_i = {m['d_i_m']:g} m with witness points, "
                  f"normals and Jacobian rows), Panda among {m['boxes']} boxes, {m['pairs_total']} pairs, "
                  f"{m['configurations']} collision-free configurations with active pairs (median "
                  f"{m['active_pairs_median']:.0f} active, max {m['active_pairs_max']}), median of {m['repeats']} "
                  "runs each:", "",
                  f"- median {_f(m['active_pairs_us_median'])} µs, 90th percentile {_f(m['active_pairs_us_p90'])} µs "
                  f"({verdict} the {m['target_us']:.0f} µs target)",
                  "- with obstacle features (facet lookup): median "
                  f"{_f(m['active_pairs_with_features_us_median'])} µs"]
    return "\n".join(lines) + "\n"

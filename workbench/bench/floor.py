"""Where the time of one iteration goes, against the floor of what any implementation of the step must pay.

For each paper scene (the ``scenes/*.toml`` files) the ``full`` method is planned once in this process and its
per-iteration cost is broken down (proximity, facet switch, QP, local graph: means per iteration, and the
median wall time of one iteration). The floor, measured on the same machine in the same run at configurations
along that plan's own path:

  distances  ``pin.computeDistances`` over all pairs of the world (one call: narrow phase of every pair, no
             broad phase, no Jacobians), median over the configurations;
  QP         one solve of the step QP alone (``qpsolvers.solve_qp(..., solver="piqp")``) with the same rows the
             planner builds at that configuration (7 variables, the velocity-damper rows of the active pairs
             plus joint-limit rows, the step bounds), median over the configurations with at least one row.

The proximity micro-benchmark times ``workbench.proximity.active_pairs`` (every pair within d_i with witness
points, normals and Jacobian rows) for the Panda among 10 box obstacles, median µs over collision-free
configurations that have active pairs; the target is at most ``PROXIMITY_TARGET_US``.
"""

from __future__ import annotations

import math
import platform
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

PROXIMITY_TARGET_US = 150.0
N_SAMPLES = 200  # configurations per scene for the floor
REPEATS = 5  # timings per configuration (the minimum is kept: the cost without interference)


def _median_us(samples: Sequence[float]) -> float | None:
    return float(np.median(samples) * 1e6) if len(samples) else None


def _time_call(fn, repeats: int = REPEATS) -> float:
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def scene_floor(spec: str, *, time_limit_s: float = 20.0, assignments: Sequence[str] = ()) -> dict[str, Any]:
    """Breakdown of ``full`` on one scene and the floor measured along its path."""
    import pinocchio as pin
    import qpsolvers

    from workbench.planner.damper import VelocityDamper
    from workbench.planner.constraints import stack
    from workbench.planner.limits import step_bounds
    from workbench.planner.run import plan
    from workbench.planner.task import goal_step
    from workbench.problem import load_problem
    from workbench.proximity import active_pairs

    problem = load_problem(spec)
    out: dict[str, Any] = {"scene": str(spec), "name": Path(str(spec).partition("#")[0]).stem}
    if not problem.valid:
        out["skipped"] = "invalid start or goal: " + "; ".join(
            f"{lab} {c.reason()}" for lab, c in (("start", problem.start), ("goal", problem.goal)) if not c.valid)
        return out
    params = problem.params.with_strings(list(assignments)) if assignments else problem.params
    params = params.replace(time_budget_s=float(time_limit_s))
    result = plan(problem, method="full", params=params)
    st = result.stats
    stepper = result.stepper
    world = problem.world
    out.update(success=bool(result.success), reason=result.reason, iterations=int(st["iterations"]),
               iteration_ms_median=float(st["iteration_time_ms_median"]),
               per_iteration_ms_mean={k: float(v) for k, v in st["time_per_iteration_ms"].items()},
               pairs_total=int(len(world.geometry_model.collisionPairs)), obstacles=len(world.obstacles))

    path = np.array(stepper.path)
    idx = np.unique(np.linspace(0, len(path) - 1, min(N_SAMPLES, len(path))).round().astype(int))
    model, data, gm, gd = world.model, world.data, world.geometry_model, world.geometry_data
    nv = model.nv
    P = np.eye(nv)
    lower, upper = world.robot.q_lower, world.robot.q_upper
    t_dist, t_qp, t_prox, rows_n, active_n = [], [], [], [], []
    for i in idx:
        q = path[i]
        t_dist.append(_time_call(lambda: pin.computeDistances(model, data, gm, gd, q)))
        t_prox.append(_time_call(lambda: active_pairs(world, q, params.d_i_m, features=False)))
        pairs = active_pairs(world, q, params.d_i_m, features=False)
        active_n.append(len(pairs))
        d_s = stepper.d_s_pair[pairs.pair] if len(pairs) else np.zeros(0)
        G, h, _ = stack([VelocityDamper(pairs, params.xi_m, params.d_i_m, d_s), stepper.limit_damper], q, nv)
        if G.shape[0] == 0:
            continue
        lb, ub = step_bounds(q, lower, upper, params.step_rad)
        qv = -np.clip(goal_step(q, problem.q_goal, params.step_rad), lb, ub)
        rows_n.append(int(G.shape[0]))
        t_qp.append(_time_call(lambda: qpsolvers.solve_qp(P, qv, G, h, lb=lb, ub=ub, solver="piqp")))
    dist_us, qp_us = _median_us(t_dist), _median_us(t_qp)
    floor_us = (dist_us or 0.0) + (qp_us or 0.0)
    out["floor"] = {
        "configurations": int(len(idx)),
        "compute_distances_all_pairs_us_median": dist_us,
        "qp_piqp_us_median": qp_us,
        "qp_rows_median": float(np.median(rows_n)) if rows_n else 0.0,
        "qp_configurations": len(t_qp),
        "floor_us": floor_us,
        "active_pairs_us_median": _median_us(t_prox),
        "active_pairs_count_median": float(np.median(active_n)) if active_n else 0.0,
    }
    out["iteration_over_floor"] = (out["iteration_ms_median"] * 1e3 / floor_us) if floor_us > 0 else None
    return out


def proximity_world(n_boxes: int = 10, seed: int = 0):
    """The Panda among ``n_boxes`` boxes placed around it (fixed seed): the micro-benchmark's world."""
    from workbench.robot import load_robot
    from workbench.scene.model import Obstacle, Pose, Shape
    from workbench.world import World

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
    from workbench.proximity import active_pairs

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


def run_floor(scenes: Sequence[str], *, time_limit_s: float = 20.0, assignments: Sequence[str] = ()) -> dict[str, Any]:
    """The breakdown of every scene and the proximity micro-benchmark, in this process."""
    t0 = time.perf_counter()
    rows = []
    for s in scenes:
        try:
            rows.append(scene_floor(s, time_limit_s=time_limit_s, assignments=assignments))
        except Exception as exc:  # noqa: BLE001  (one bad scene must not end the run)
            rows.append({"scene": str(s), "name": Path(str(s)).stem, "skipped": f"error: {type(exc).__name__}: {exc}"})
    micro = proximity_microbenchmark()
    import pinocchio as pin
    import qpsolvers

    return {"host": platform.node(), "machine": platform.machine(), "processor": platform.processor(),
            "python": platform.python_version(), "pinocchio": pin.__version__, "qpsolvers": qpsolvers.__version__,
            "scenes": rows, "proximity": micro, "elapsed_s": time.perf_counter() - t0}


def _f(v: Any, spec: str = ".1f") -> str:
    return "–" if v is None else format(v, spec)


def floor_markdown(floor: dict[str, Any]) -> str:
    lines = ["## Per-iteration cost of `full` vs the floor", "",
             f"Measured in the benchmark's main process before the tasks ran ({floor.get('host', '')}, "
             f"pinocchio {floor.get('pinocchio', '?')}, qpsolvers {floor.get('qpsolvers', '?')}). "
             "Means per iteration by part; the floor is `pin.computeDistances` over all pairs plus one piqp QP "
             "solve of the same rows, medians over configurations along the plan's path.", "",
             "| scene | result | iterations | iteration median | proximity | facet | QP | graph | "
             "floor: distances (all pairs) | floor: QP (rows) | floor total | iteration / floor |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in floor.get("scenes", []):
        if "skipped" in s:
            lines.append(f"| {s['name']} | skipped: {s['skipped']} |" + " |" * 10)
            continue
        p, fl = s["per_iteration_ms_mean"], s["floor"]
        res = "solved" if s["success"] else f"failed ({s['reason']})"
        lines.append(
            f"| {s['name']} | {res} | {s['iterations']} | {s['iteration_ms_median'] * 1e3:.0f} µs | "
            f"{p.get('proximity', 0) * 1e3:.0f} µs | {p.get('facet', 0) * 1e3:.0f} µs | "
            f"{p.get('qp', 0) * 1e3:.0f} µs | "
            f"{p.get('graph', 0) * 1e3:.0f} µs | {_f(fl['compute_distances_all_pairs_us_median'], '.0f')} µs "
            f"({s['pairs_total']} pairs) | {_f(fl['qp_piqp_us_median'], '.0f')} µs ({fl['qp_rows_median']:.0f}) | "
            f"{fl['floor_us']:.0f} µs | {_f(s['iteration_over_floor'], '.1f')}× |")
    m = floor.get("proximity")
    if m:
        verdict = "meets" if m["meets_target"] else "misses"
        lines += ["", "## Proximity layer micro-benchmark", "",
                  f"`workbench.proximity.active_pairs` (all pairs within d_i = {m['d_i_m']:g} m with witness points, "
                  f"normals and Jacobian rows), Panda among {m['boxes']} boxes, {m['pairs_total']} pairs, "
                  f"{m['configurations']} collision-free configurations with active pairs (median "
                  f"{m['active_pairs_median']:.0f} active, max {m['active_pairs_max']}), median of {m['repeats']} "
                  "runs each:", "",
                  f"- median {_f(m['active_pairs_us_median'])} µs, 90th percentile {_f(m['active_pairs_us_p90'])} µs "
                  f"({verdict} the {m['target_us']:.0f} µs target)",
                  "- with obstacle features (facet lookup): median "
                  f"{_f(m['active_pairs_with_features_us_median'])} µs"]
    return "\n".join(lines) + "\n"

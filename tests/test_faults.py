"""Fault injection: impossible problems fail early and clearly, numerical faults never put NaN into the planner's
state, and no plan is a false success under a verifier twice as fine as the one used when planning.

Figures are printed (run with ``-s``); docs/reliability.md quotes them.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import workbench.collision.proximity as prox

from workbench.errors import InvalidProblem, ParameterError
from workbench.planner import snapshot as S
from workbench.planner.params import METHODS, PlannerParams
from workbench.planner.run import finish, plan
from workbench.planner.drivers import make_stepper
from workbench.planner.stepper import Stepper
from workbench.problem import load_problem
from workbench.scene.mbm import list_mbm_problems
from workbench.trajectory.verify import verify_document

from conftest import DATA, SCENES

BUDGET_S = 3.0
SLACK_S = 4.0  # wall-clock allowance beyond the budget (IK, setup, one graph search; the machine may be loaded)
U_TRAP = SCENES / "u_trap.toml"


# ---------------------------------------------------------------------------------------------- helpers
def _fmt(v) -> str:
    return "[" + ", ".join(f"{float(x):.6f}" for x in v) + "]"


def _scene_text(start: str, goal: str, obstacles: list[tuple[str, tuple, tuple]], extra: str = "") -> str:
    """A TOML scene: ``start``/``goal`` are TOML bodies, obstacles (name, size, position) are boxes."""
    out = ['format = 1', 'name = "fault"', '', '[robot]', 'name = "panda"', '']
    for name, size, pos in obstacles:
        out += ['[[obstacles]]', f'name = "{name}"', 'shape = "box"', f'size = {_fmt(size)}',
                f'position = {_fmt(pos)}', '']
    out += ['[start]', start, '', '[goal]', goal, '', '[params]', 'd_i = 0.10', 'd_s = 0.015', extra]
    return "\n".join(out) + "\n"


def _u_trap_q():
    p = load_problem(U_TRAP)
    return p, p.q_start.copy(), p.q_goal.copy()


def _snap_finite(snap: S.Snapshot) -> bool:
    arrays = (snap.q, snap.target, snap.ee_position, snap.pair_d, snap.pair_alpha, snap.pair_p1, snap.pair_p2,
              snap.pair_n, snap.vec_origin, snap.vec_v)
    return all(np.all(np.isfinite(a)) for a in arrays) and math.isfinite(snap.step_rad)


def _run_checked(stepper: Stepper, *, timeout_s: float = 60.0) -> tuple[S.Snapshot, int]:
    """Step to the end; every snapshot and every q must be finite. Returns the last snapshot and the count."""
    n = 0
    t0 = time.monotonic()
    while not stepper.done:
        snap = stepper.step()
        n += 1
        assert np.all(np.isfinite(stepper.q)), f"NaN in q at iteration {snap.iteration}"
        assert _snap_finite(snap), f"non-finite snapshot at iteration {snap.iteration} ({snap.mode})"
        assert snap.mode in S.MODES
        assert time.monotonic() - t0 < timeout_s, "stepper ran past the test's timeout"
    assert all(np.all(np.isfinite(q)) for q in stepper.path)
    return stepper.snapshot, n


def _geom_aabb(world, q, indices) -> tuple[np.ndarray, np.ndarray]:
    """World-frame axis-aligned bounds of robot collision geometries (convex hulls or boxes) at ``q``."""
    import coal

    world.update_placements(q)
    gm, gd = world.robot_geometry_model, world.robot_geometry_data
    pts = []
    for i in indices:
        g = gm.geometryObjects[i].geometry
        if isinstance(g, coal.Box):
            h = np.asarray(g.halfSide)
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        else:
            local = np.asarray(g.points())
        M = gd.oMg[i]
        pts.append(local @ M.rotation.T + M.translation)
    P = np.vstack(pts)
    return P.min(axis=0), P.max(axis=0)


def _box_walls(lo, hi, t, *, hole=None, prefix="wall"):
    """Six walls of thickness ``t`` enclosing the inner box [lo, hi]; ``hole`` = (xlo, xhi, ylo, yhi) cuts a
    rectangular opening in the top wall (then made of four boards)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, s = (lo + hi) / 2, hi - lo
    outer = s + 2 * t
    walls = [
        (f"{prefix}_bottom", (outer[0], outer[1], t), (c[0], c[1], lo[2] - t / 2)),
        (f"{prefix}_xlo", (t, outer[1], s[2]), (lo[0] - t / 2, c[1], c[2])),
        (f"{prefix}_xhi", (t, outer[1], s[2]), (hi[0] + t / 2, c[1], c[2])),
        (f"{prefix}_ylo", (s[0], t, s[2]), (c[0], lo[1] - t / 2, c[2])),
        (f"{prefix}_yhi", (s[0], t, s[2]), (c[0], hi[1] + t / 2, c[2])),
    ]
    zt = hi[2] + t / 2
    if hole is None:
        walls.append((f"{prefix}_top", (outer[0], outer[1], t), (c[0], c[1], zt)))
    else:
        x0, x1, y0, y1 = hole
        X0, X1, Y0, Y1 = lo[0] - t, hi[0] + t, lo[1] - t, hi[1] + t
        walls += [  # four boards around the opening
            (f"{prefix}_top_xlo", (x0 - X0, Y1 - Y0, t), ((X0 + x0) / 2, (Y0 + Y1) / 2, zt)),
            (f"{prefix}_top_xhi", (X1 - x1, Y1 - Y0, t), ((x1 + X1) / 2, (Y0 + Y1) / 2, zt)),
            (f"{prefix}_top_ylo", (x1 - x0, y0 - Y0, t), ((x0 + x1) / 2, (Y0 + y0) / 2, zt)),
            (f"{prefix}_top_yhi", (x1 - x0, Y1 - y1, t), ((x0 + x1) / 2, (y1 + Y1) / 2, zt)),
        ]
    return walls


# ---------------------------------------------------------------------------------------------- (a) impossible
@pytest.fixture(scope="module")
def u_trap():
    return _u_trap_q()


def _invalid_problems(tmp: Path, u_trap) -> dict[str, tuple[Path, str]]:
    """name -> (scene file, the words its failure must contain)."""
    _, qs, qg = u_trap
    u_walls = [("back_wall", (0.40, 0.03, 0.45), (0.50, 0.0, 0.225)),
               ("side_near", (0.03, 0.20, 0.45), (0.30, -0.10, 0.225)),
               ("side_far", (0.03, 0.20, 0.45), (0.70, -0.10, 0.225))]
    pose_goal = 'position = [0.50, 0.30, 0.25]\nrpy = [3.14159265, 0.0, 0.0]'
    out_of_limits = qg.copy()
    out_of_limits[3] = 0.5  # joint 4's upper limit is -0.0698 rad
    cases = {
        # start pose inside the back wall
        "start in collision": (_scene_text('position = [0.50, 0.0, 0.25]\nrpy = [3.14159265, 0.0, 0.0]',
                                           pose_goal, u_walls), "start in collision"),
        "goal outside joint limits": (_scene_text(f"joints = {_fmt(qs)}", f"joints = {_fmt(out_of_limits)}",
                                                  u_walls), "goal outside joint limits"),
        "goal unreachable by IK (3 m away)": (_scene_text(f"joints = {_fmt(qs)}",
                                                          'position = [3.0, 0.5, 0.5]', u_walls),
                                              "goal end-effector pose unreachable by IK"),
    }
    files = {}
    for name, (text, words) in cases.items():
        path = tmp / (name.split()[0] + "_" + name.split()[1] + ".toml")
        path.write_text(text, encoding="utf-8")
        files[name] = (path, words)
    return files


@pytest.mark.parametrize("method", METHODS)
def test_invalid_start_or_goal_fails_early_with_its_reason(tmp_path, u_trap, method):
    for name, (path, words) in _invalid_problems(tmp_path, u_trap).items():
        t0 = time.perf_counter()
        problem = load_problem(path)
        assert not problem.valid, name
        with pytest.raises(InvalidProblem) as info:
            plan(problem, method=method, params=problem.params.replace(time_budget_s=BUDGET_S))
        elapsed = time.perf_counter() - t0
        msg = str(info.value)
        assert words in msg and "\n" not in msg, (name, msg)
        assert elapsed < BUDGET_S + SLACK_S, (name, elapsed)
        print(f"\n[faults] {method:11s} {name:36s} refused in {elapsed:4.2f} s: {msg.split(': ', 1)[1]}")


@pytest.mark.parametrize("method", METHODS)
def test_stepper_driven_past_the_checks_never_succeeds(tmp_path, u_trap, method):
    """Bypass plan()'s validity check and drive the stepper from a colliding start / to an out-of-limits goal:
    the plan must end (budget) and finish() must never call it a success."""
    files = _invalid_problems(tmp_path, u_trap)
    for name in ("start in collision", "goal outside joint limits"):
        problem = load_problem(files[name][0])
        params = problem.params.replace(time_budget_s=BUDGET_S)
        t0 = time.perf_counter()
        stepper = make_stepper(problem.world, problem.start.q, problem.goal.q, params=params, method=method)
        snap, _ = _run_checked(stepper)
        result = finish(problem, stepper, method=method)
        elapsed = time.perf_counter() - t0
        assert not result.success, (name, result.reason)
        assert snap.done and snap.reason
        assert elapsed < BUDGET_S + SLACK_S + 3.0, (name, elapsed)  # + the verifier of a 'reached' path
        print(f"\n[faults] {method:11s} {name:28s} stepper forced: {snap.mode}: {result.reason[:90]} "
              f"({elapsed:.2f} s)")


def _sealed_problem(tmp: Path, u_trap, *, closed: bool) -> Path:
    """The u_trap start and goal (as joints), the U removed, the goal hand enclosed by a box of thin walls.

    ``closed=False``: a ship in a bottle. The top wall has an opening that fits link 7 (which must pass there)
    but is narrower than the hand: start valid, goal valid, no path. ``closed=True``: six closed walls; the
    arm cannot be inside a closed box with a fixed base, so the goal is in collision (link 7 crosses the top).
    """
    problem, qs, qg = u_trap
    world = problem.world
    names = [g.name for g in world.robot_geometry_model.geometryObjects]
    hand = [i for i, n in enumerate(names) if n.startswith(("panda_hand", "panda_leftfinger", "panda_rightfinger"))]
    link7 = [i for i, n in enumerate(names) if n.startswith("panda_link7")]
    hlo, hhi = _geom_aabb(world, qg, hand)
    llo, lhi = _geom_aabb(world, qg, link7)
    margin, t = 0.02, 0.01
    hole = (llo[0] - 0.01, lhi[0] + 0.01, llo[1] - 0.01, lhi[1] + 0.01)
    lo = np.minimum(hlo, [hole[0], hole[2], hlo[2]]) - margin
    hi = np.maximum(hhi, [hole[1], hole[3], hhi[2]]) + [margin, margin, 0.0]
    hi[2] = hhi[2] + 0.006  # top wall just above the hand, across link 7
    walls = _box_walls(lo, hi, t, hole=None if closed else hole, prefix="seal")
    path = tmp / ("sealed_closed.toml" if closed else "sealed_bottle.toml")
    path.write_text(_scene_text(f"joints = {_fmt(qs)}", f"joints = {_fmt(qg)}", walls), encoding="utf-8")
    if not closed:
        hand_y = hhi[1] - hlo[1]
        assert hand_y > (hole[3] - hole[2]) + 0.03, "the hand must not fit through the opening"
    return path


def test_sealed_goal_closed_box_is_reported_in_collision(tmp_path, u_trap):
    problem = load_problem(_sealed_problem(tmp_path, u_trap, closed=True))
    assert problem.start.valid, problem.start.reason()
    assert not problem.goal.valid and problem.goal.in_collision, problem.goal.reason()
    with pytest.raises(InvalidProblem, match="goal in collision"):
        plan(problem, method="full")
    print(f"\n[faults] sealed goal, closed box: {problem.goal.reason()}")


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_sealed_goal_fails_within_budget(tmp_path, u_trap, method):
    problem = load_problem(_sealed_problem(tmp_path, u_trap, closed=False))
    assert problem.start.valid, problem.start.reason()
    assert problem.goal.valid, problem.goal.reason()
    t0 = time.perf_counter()
    seen: list[S.Snapshot] = []

    def check(snap):
        assert np.all(np.isfinite(snap.q))
        seen.append(snap)

    result = plan(problem, method=method, params=problem.params.replace(time_budget_s=BUDGET_S), callback=check)
    elapsed = time.perf_counter() - t0
    assert not result.success, f"{method} 'escaped' a sealed box: {result.reason}"
    assert result.stepper.snapshot.mode == S.FAILED and result.reason
    assert elapsed < BUDGET_S + SLACK_S, elapsed
    print(f"\n[faults] {method:11s} sealed goal (ship in a bottle): failed after {result.stepper.iteration} "
          f"iterations, {elapsed:.2f} s: {result.reason[:90]}")


# ---------------------------------------------------------------------------------------------- (b) numerics
def test_safe_normals_repairs_degenerate_normals():
    from workbench.collision.proximity import _safe_normals

    p1 = np.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.3], [1.0, 1.0, 1.0], [0, 0, 0]])
    p2 = np.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.4], [1.0, 1.0, 1.0], [0, 0, 0]])
    n = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [np.nan, np.nan, np.nan], [np.inf, 0.0, 0.0]])
    d = np.array([0.0, 0.1, -0.01, 0.02])
    out = _safe_normals(n, p1, p2, d)
    assert np.all(np.isfinite(out)) and np.allclose(np.linalg.norm(out, axis=1), 1.0)
    assert np.allclose(out[1], [0, 0, 1])  # p2 - p1


class _FakeDistance:
    """A coal DistanceResult with a degenerate normal and/or coincident witness points."""

    def __init__(self, real, mode: str):
        self.min_distance = float(real.min_distance)
        p1 = np.array(real.getNearestPoint1())
        self._p1 = p1
        self._p2 = p1.copy() if mode in ("coincident", "nan") else np.array(real.getNearestPoint2())
        self.normal = {"coincident": np.zeros(3), "zero": np.zeros(3), "nan": np.full(3, np.nan)}[mode]

    def getNearestPoint1(self):
        return self._p1

    def getNearestPoint2(self):
        return self._p2


FAULT_LOG: list[str] = []


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["coincident", "zero", "nan"])
@pytest.mark.parametrize("method", ["full", "constraints", "apf"])
def test_degenerate_proximity_never_gives_nan(monkeypatch, u_trap, mode, method):
    """Every distance result the planner reads from coal has a zero or NaN normal (and coincident witness
    points). The compiled narrow phase is switched off so that coal answers every pair (its own normals are
    (p2 - p1) / d with d > 1 nm, never degenerate: tests/test_gjk_kernel.py)."""
    problem = u_trap[0]
    monkeypatch.setattr(prox, "_gjk_kernel", None)
    from workbench.collision.coal_pairs import CoalPairs

    real = CoalPairs.distance
    hits = [0]

    def fake(self, k, gd):
        hits[0] += 1
        return _FakeDistance(real(self, k, gd), mode)

    monkeypatch.setattr(CoalPairs, "distance", fake)
    stepper = Stepper(problem.world, problem.q_start, problem.q_goal,
                      params=problem.params.replace(time_budget_s=BUDGET_S, max_iterations=400), method=method)
    snap, n = _run_checked(stepper)
    assert hits[0] > 0
    assert snap.mode in (S.REACHED, S.FAILED) and snap.reason
    FAULT_LOG.append(f"degenerate normals ({mode}), {method}: {n} steps, {snap.mode}: {snap.reason}")
    print(f"\n[faults] {FAULT_LOG[-1]}")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["full", "constraints"])
def test_infeasible_qp_is_relaxed_and_recorded(monkeypatch, u_trap, method):
    """Two rows that pull joint 1 apart (dq_1 <= -1 and dq_1 >= 1, beyond the 0.05 rad step bound): infeasible
    every step. The QP is relaxed, each step records a qp_relaxed event, and q stays finite."""
    import workbench.planner.local_step as step_mod  # the one local step stacks the rows

    real_stack = step_mod.stack

    def stack(sources, q, nv):
        G, h, names = real_stack(sources, q, nv)
        extra = np.zeros((2, nv))
        extra[0, 0], extra[1, 0] = 1.0, -1.0
        return np.vstack([G, extra]), np.concatenate([h, [-1.0, -1.0]]), list(names) + ["pull+", "pull-"]

    monkeypatch.setattr(step_mod, "stack", stack)
    problem = u_trap[0]
    stepper = Stepper(problem.world, problem.q_start, problem.q_goal,
                      params=problem.params.replace(time_budget_s=BUDGET_S, max_iterations=60), method=method)
    snap, n = _run_checked(stepper)
    relaxed = [e for e in stepper.events if e.kind == "qp_relaxed"]
    assert stepper.relaxed_steps >= 1 and len(relaxed) == stepper.relaxed_steps
    assert snap.done
    FAULT_LOG.append(f"infeasible QP, {method}: {n} steps, {len(relaxed)} qp_relaxed events, {snap.mode}: "
                     f"{snap.reason}")
    print(f"\n[faults] {FAULT_LOG[-1]}")


def test_infeasible_and_non_finite_qp_inputs():
    from workbench.planner.qp import solve_step

    lb, ub = np.full(7, -0.05), np.full(7, 0.05)
    G = np.zeros((2, 7))
    G[0, 0], G[1, 0] = 1.0, -1.0
    sol = solve_step(np.full(7, 0.01), G, np.array([-1.0, -1.0]), lb, ub)
    assert sol.relaxed and np.all(np.isfinite(sol.dq)) and sol.max_violation > 0.9
    assert np.all(sol.dq >= lb - 1e-9) and np.all(sol.dq <= ub + 1e-9)
    sol = solve_step(np.full(7, np.nan), G, np.array([-1.0, -1.0]), lb, ub)  # NaN desired step
    assert np.all(np.isfinite(sol.dq))


@pytest.mark.slow
@pytest.mark.parametrize("path", ["python", "one-call"])
def test_non_finite_step_ends_the_plan(monkeypatch, u_trap, path):
    """A NaN step from the QP ends the plan, whether the Python path (StepQP) or the one-call displacement
    kernel returned it."""
    import workbench.planner.displacement as displacement_mod  # the displacement parts call the QP
    from workbench.planner.qp import StepQP, StepSolution

    class NaNQP(StepQP):
        def solve(self, dq_des, **_):
            return StepSolution(np.full(dq_des.shape, np.nan), False, "fake", 0.0, np.zeros(self.m))

    monkeypatch.setattr(displacement_mod, "StepQP", NaNQP)
    if path == "python" or displacement_mod._two is None:
        monkeypatch.setattr(displacement_mod, "_two", None)
    else:
        real = displacement_mod._two

        def nan_step(*args):
            out = real(*args)
            return (out[0], np.full(out[1].shape, np.nan)) + out[2:]

        monkeypatch.setattr(displacement_mod, "_two", nan_step)
    problem = u_trap[0]
    stepper = Stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params, method="full")
    snap, n = _run_checked(stepper)
    assert snap.mode == S.FAILED and "non-finite" in snap.reason, snap.reason
    assert stepper.events[-1].kind == "failed"
    FAULT_LOG.append(f"QP returns NaN, full: {n} step(s), {snap.mode}: {snap.reason}")
    print(f"\n[faults] {FAULT_LOG[-1]}")


def test_damped_pinv_singular_jacobians():
    from workbench.planner.facet_switch import damped_pinv_step

    dx = np.array([0.01, -0.02, 0.03])
    for damping in (1e-4, 0.0):
        dq = damped_pinv_step(np.zeros((3, 7)), dx, damping)
        assert dq.shape == (7,) and np.all(np.isfinite(dq)) and np.allclose(dq, 0.0)
        J1 = np.outer([1.0, 2.0, -1.0], np.arange(1, 8) / 7.0)  # rank 1
        dq = damped_pinv_step(J1, dx, damping)
        assert np.all(np.isfinite(dq))
        if damping > 0:  # damped: the least-squares step along the one direction J can move, bounded
            assert np.linalg.norm(J1 @ dq) <= np.linalg.norm(dx) + 1e-9
    # nearly singular (rank 1 + 1e-12) undamped: finite or zero, never NaN
    J = np.outer([1.0, 0.0, 0.0], np.ones(7)) + 1e-12 * np.random.default_rng(0).standard_normal((3, 7))
    assert np.all(np.isfinite(damped_pinv_step(J, dx, 0.0)))


def test_facet_switch_steps_with_zero_jacobian():
    from workbench.planner.facet_switch import FacetVectors, facet_switch_steps
    from workbench.collision.proximity import PairSet

    nv = 7
    e3 = np.zeros((1, 3))
    pairs = PairSet(np.zeros(1, int), np.zeros(1, int), np.zeros(1, int), np.array([0.02]), e3, e3,
                    np.array([[0.0, 0.0, 1.0]]), np.zeros((1, 3, nv)), np.zeros((1, 3, nv)), np.zeros((1, nv)),
                    (None,), (("a", "b"),))
    vec = FacetVectors(np.zeros(1, int), np.zeros(1, int), e3, np.array([[0.0, 0.01, 0.0]]), e3, np.zeros(1),
                       np.ones(1, bool))
    for damping in (1e-4, 0.0):
        out = facet_switch_steps(vec, pairs, np.array([0]), 0.03, damping, step_rad=0.05,
                                 dq_goal=np.full(nv, 0.01), null_space_weight=1.0)
        assert all(o is None or np.all(np.isfinite(o)) for o in out)


EXTREME = {
    "step 1e-6, xi 1e-6": dict(step_rad=1e-6, xi_m=1e-6),
    "step 0.2 (GUI max), xi 0.1": dict(step_rad=0.2, xi_m=0.1),
    "jacobian_damping 0, facet_step 0": dict(jacobian_damping=0.0, facet_step_m=0.0),
    "d_i 0.4, d_s 0 (every pair active, no margin)": dict(d_i_m=0.4, d_s_m=0.0),
    "zeta 1e-6, graph cell 1e-4, window 1": dict(zeta=1e-6, graph_cell_m=1e-4, zigzag_window=1, progress_window=1),
    "xi 1e3, joint_xi 1e3": dict(xi_m=1e3, joint_xi_rad=1e3),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(EXTREME))
def test_extreme_valid_params_never_give_nan(u_trap, name):
    problem = u_trap[0]
    params = problem.params.replace(time_budget_s=BUDGET_S, max_iterations=400, **EXTREME[name])
    outcomes = []
    for method in ("full", "apf"):
        t0 = time.perf_counter()
        stepper = Stepper(problem.world, problem.q_start, problem.q_goal, params=params, method=method)
        snap, n = _run_checked(stepper)
        assert snap.done and snap.reason
        assert time.perf_counter() - t0 < BUDGET_S + SLACK_S
        if snap.mode == S.REACHED:  # a success must still be collision-free
            result = finish(problem, stepper, method=method)
            assert result.verification is not None
            outcomes.append(f"{method}: reached, verifier {'ok' if result.success else 'REJECTED'}")
        else:
            outcomes.append(f"{method}: {snap.mode} after {n} steps ({snap.reason[:60]})")
    FAULT_LOG.append(f"params {name}: " + "; ".join(outcomes))
    print(f"\n[faults] {FAULT_LOG[-1]}")


def test_invalid_params_are_refused():
    base = PlannerParams()
    for bad in (dict(xi_m=-0.01), dict(xi_m=float("nan")), dict(step_rad=0.0), dict(d_s_m=0.2, d_i_m=0.1),
                dict(d_s_m=0.1, d_i_m=0.1), dict(time_budget_s=float("inf")), dict(max_iterations=0)):
        with pytest.raises(ParameterError):
            base.replace(**bad)


def test_stepper_rejects_non_finite_configurations(u_trap):
    problem, qs, qg = u_trap
    bad = qg.copy()
    bad[2] = np.nan
    with pytest.raises(ParameterError):
        Stepper(problem.world, qs, bad, params=problem.params)
    with pytest.raises(ParameterError):
        Stepper(problem.world, qs[:5], qg, params=problem.params)


# ---------------------------------------------------------------------------------------------- (c) no false success
def _no_false_success_specs() -> list[str]:
    specs = []
    for f in sorted((DATA / "mbm").glob("*.json")):
        specs += list_mbm_problems(f)[:5]
    specs += [str(p) for p in sorted(SCENES.glob("*.toml"))]
    return specs


@pytest.mark.slow
@pytest.mark.parametrize("spec", _no_false_success_specs())  # one test per problem: xdist spreads them on the cores
def test_no_false_success_at_5mm(spec):
    """Every success of full and constraints on this problem is confirmed at 5 mm along the executed motion
    (most of the time goes to plans that fail on their clock). test_scenes checks that the scenes' plans do
    succeed, so these tests are not vacuous as a whole."""
    problem = load_problem(spec)
    assert problem.valid, f"{spec}: the shipped problems all have a valid start and goal"
    t0 = time.perf_counter()
    checks, successes, false = 0, [], []
    for method in ("full", "constraints"):
        result = plan(problem, method=method)
        if not result.success:
            continue
        successes.append(method)
        assert result.document is not None
        v = verify_document(result.document, resolution_m=0.005)
        checks += v.checks
        if v.collisions or not v.ok:
            false.append(f"{spec} {method}: {v.summary()}")
    print(f"\n[faults] no false success on {spec}: successes {successes}, {checks} checks at 5 mm, "
          f"{time.perf_counter() - t0:.1f} s")
    assert not false, false

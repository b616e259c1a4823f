"""One local step of the constraints method, shared by every driver.

``LocalStep`` is the step of section 2.1 (and 2.2 with the facet-switch displacement), chosen once per plan:

  1. proximity: every pair closer than d_i, with witness points and gradients (``active_pairs``);
  2. the constraint sources' rows, stacked: the velocity dampers of eq. 4-5 and the joint-limit dampers;
  3. the displacement (``displacement.py``): the QP of eq. 3 toward eq. 6, or toward the eq. 7 blend;
  4. the sweep clamp (``limits.SweepLimit``): no robot point moves more than d_i - d_s in one step.

``Stepper.step()`` (the paper's loop: detection and unblocking around this step) and escape's local runs
(``local_run.py``) both call it; neither writes a row of its own.

The security distance of each pair and joint (``SecurityDistances``) is fixed per plan by one rule: a pair (or a
joint) already closer than d_s at the start or the goal gets half that clearance as its own d_s, so the start is
feasible and the goal reachable (docs/planner.md). The local graph's cells use the same per-pair values.
"""

from __future__ import annotations

import math

from dataclasses import dataclass

import numpy as np

from workbench._arrays import all_finite
from workbench.planner.constraints import stack
from workbench.planner.damper import VelocityDamper
from workbench.planner.displacement import StepInput, StepOutput
from workbench.planner import limits as _limits
from workbench.planner.limits import JointLimitDamper, SweepLimit, step_bounds
from workbench.planner.params import PlannerParams
from workbench.planner.task import goal_step
from workbench.collision.proximity import PairSet, active_pairs
from workbench.collision.world import World

_NO_D_S = np.zeros(0)  # the security distances of no pair (never written)


@dataclass(frozen=True)
class SecurityDistances:
    """The d_s of every world pair (m) and of every joint's limits (rad) for one plan."""

    pair_m: np.ndarray  # (n_pairs,)
    joint_rad: np.ndarray  # (nv,)


class SecurityRule:
    """The clearances of a plan's start and goal, and the security distances they imply for given parameters:
    min(d_s, half the smaller clearance at the start or the goal), per pair and per joint. The clearances are
    measured at the first call, for the pairs within 2 d_s, and again when d_s grows beyond that."""

    def __init__(self, world: World, q_start: np.ndarray, q_goal: np.ndarray):
        self._world, self._ends = world, (np.array(q_start, dtype=float), np.array(q_goal, dtype=float))
        self._cap_m = -math.inf  # tight_m holds every clearance below this (m); above it, a bound no smaller
        self.tight_m = np.zeros(0)  # (n_pairs,) the smaller clearance at the start or the goal, m (beyond _cap_m:
        # a lower bound of it, no smaller than _cap_m); empty until the first call
        lo, hi = world.robot.q_lower, world.robot.q_upper
        self.margin_rad = np.minimum.reduce([q_start - lo, hi - q_start, q_goal - lo, hi - q_goal])  # (nv,)

    def _tight(self, d_s_m: float) -> np.ndarray:
        """``tight_m`` exact below 2 d_s: a clearance of 2 d_s or more gives d_s, as any bound beyond it does,
        so only the pairs near the start or the goal are measured (re-measured when d_s grows)."""
        cap_m = 2.0 * float(d_s_m)
        if cap_m > self._cap_m:
            (a, b), world = self._ends, self._world
            self.tight_m = np.minimum(world.distances_below(a, cap_m), world.distances_below(b, cap_m))
            self._cap_m = cap_m
        return self.tight_m

    def __call__(self, params: PlannerParams) -> SecurityDistances:
        tight_m = self._tight(params.d_s_m)
        return SecurityDistances(pair_m=np.minimum(params.d_s_m, np.maximum(0.5 * tight_m, 0.0)),
                                 joint_rad=np.minimum(params.joint_d_s_rad, np.maximum(0.5 * self.margin_rad, 0.0)))


def goal_and_bounds(q: np.ndarray, target: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                    step_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the goal step toward ``target``, eq. 6: ``task.goal_step``; the step bounds: ``limits.step_bounds``), rad,
    in one compiled call when numba is there (``_limit_kernel.goal_and_bounds``, the same arithmetic)."""
    kernel = _limits._limit_kernel
    if kernel is not None:  # (q and target writable float64, as the stepper's are; step_bounds asks the same)
        return kernel.goal_and_bounds(q, target, lower, upper, float(step_rad))
    return (goal_step(q, target, step_rad), *step_bounds(q, lower, upper, step_rad))


class LocalStep:
    """The step of one iteration from q toward a target, for one plan's world, displacement and parameters.

    ``sweep_clamp=False`` leaves out step 4, for a driver that guards the jump between two configurations itself
    (escape's runs undo a step whose next query finds a penetration, and every edge they keep is checked)."""

    def __init__(self, world: World, q_start: np.ndarray, q_goal: np.ndarray, params: PlannerParams, *,
                 displacement, sweep_clamp: bool = True):
        self.world = world
        self.displacement = displacement
        self.rule = SecurityRule(world, q_start, q_goal)
        self.sweep = SweepLimit(world) if sweep_clamp and displacement.constrained else None
        self.set_params(params)

    def _limit_damper(self, p: PlannerParams) -> JointLimitDamper:
        robot = self.world.robot
        return JointLimitDamper(robot.q_lower, robot.q_upper, p.joint_xi_rad, p.joint_d_i_rad,
                                self.security.joint_rad)

    def set_params(self, params: PlannerParams) -> None:
        """New parameters for the next steps (the security distances follow the new d_s)."""
        self.params = params
        self.security = self.rule(params)
        self.limit_damper = self._limit_damper(params)

    @property
    def d_s_pair(self) -> np.ndarray:
        return self.security.pair_m

    def pairs(self, q: np.ndarray) -> PairSet:
        """Step 1: every pair closer than d_i at q."""
        return active_pairs(self.world, q, self.params.d_i_m, features=False)

    def pair_d_s(self, pairs: PairSet) -> np.ndarray:
        """(N,) the security distance of each of ``pairs``, m."""
        return self.security.pair_m[pairs.pair] if len(pairs) else _NO_D_S

    def rows(self, q: np.ndarray, pairs: PairSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step 2: (G, h, d_s) the constraint sources' rows G dq <= h at q, the pairs' damper rows first (one per
        pair), and each pair's security distance (m)."""
        p = self.params
        d_s = self.pair_d_s(pairs)
        G, h, _ = stack([VelocityDamper(pairs, p.xi_m, p.d_i_m, d_s), self.limit_damper], q, self.world.model.nv)
        return G, h, d_s

    def __call__(self, q: np.ndarray, pairs: PairSet, target: np.ndarray) -> StepOutput:
        """Steps 2-4 at q, whose proximity is ``pairs``; raises ``NoSolutionFound`` when no QP step exists. A
        non-finite step is returned as it is (not clamped): the driver decides what it ends."""
        p = self.params
        world = self.world
        G, h, d_s = self.rows(q, pairs)
        dq_goal, lb, ub = goal_and_bounds(q, target, world.robot.q_lower, world.robot.q_upper, p.step_rad)
        out = self.displacement(StepInput(world, q, pairs, d_s, dq_goal, G, h, lb, ub, p))
        if self.sweep is not None and all_finite(out.dq):  # no point may jump a pair the dampers do not see yet
            scale = self.sweep.scale(out.dq, p.d_i_m - p.d_s_m, pairs.placements)
            if scale != 1.0:
                out.dq = out.dq * scale
        return out

"""Every method's stepper offers one surface (``PlanStepper``), the one the command line, the benchmark and the
page read; the parameters it is given reach its local step."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.planner._surface import PlanStepper
from workbench.planner.drivers import make_stepper
from workbench.planner.params import METHODS
from workbench.problem import load_problem

from conftest import SCENES


@pytest.fixture(scope="module")
def u_trap():
    return load_problem(SCENES / "u_trap.toml")


def _surface_names() -> list[str]:
    names = set(getattr(PlanStepper, "__annotations__", {}))
    names |= {n for n in vars(PlanStepper) if not n.startswith("_")}
    return sorted(names)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_builds_a_plan_stepper(u_trap, method):
    s = make_stepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params, method=method)
    assert isinstance(s, PlanStepper)
    missing = [n for n in _surface_names() if not hasattr(s, n)]
    assert not missing, missing
    snap = s.step()
    assert snap.iteration == s.iteration == 1 and snap.method == method
    assert np.array_equal(s.q, snap.q) and len(s.path) >= 1 and s.plan_time_s > 0.0
    assert set(s.timing_totals_ms) >= {"proximity", "qp"}


def test_the_protocol_names_the_surface_the_runner_reads():
    names = _surface_names()
    for name in ("step", "run", "done", "snapshot", "path", "q", "target", "subgoal", "iteration", "deadlocks",
                 "subgoals", "events", "plan_time_s", "iteration_times_ms", "timing_totals_ms", "graph_searches_ms",
                 "min_clearance_m", "relaxed_steps", "params", "set_params", "q_start", "q_goal", "world", "method"):
        assert name in names, name

    class NotAStepper:
        def step(self):
            return None

    assert not isinstance(NotAStepper(), PlanStepper)


@pytest.mark.parametrize("method", ["full", "escape"])
def test_a_new_d_s_reaches_the_local_step_between_steps(u_trap, method):
    s = make_stepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params, method=method)
    s.step()
    local = s.local if hasattr(s, "local") else s.connector.local
    before = local.d_s_pair.copy()
    s.set_params(u_trap.params.replace(d_s_m=u_trap.params.d_s_m / 2))
    s.step()
    local = s.local if hasattr(s, "local") else s.connector.local
    assert local.params.d_s_m == pytest.approx(u_trap.params.d_s_m / 2)
    assert np.all(local.d_s_pair <= before) and np.any(local.d_s_pair < before)

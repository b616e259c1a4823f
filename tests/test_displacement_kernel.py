"""The facet-switch displacement in one compiled call (``_displacement_kernel``) against the Python path it
replaces (three compiled calls and their joins): the same steps, binding rows, V_i and blend weights, to the
bit, iteration after iteration of whole plans; and the Python path still finishes what the kernel declines."""

import os

import numpy as np
import pytest

import workbench.planner.displacement as D
from workbench.planner.drivers import make_stepper
from workbench.problem import load_problem

FIELDS = ("q", "pair_binding", "pair_switched", "vec_pair", "vec_origin", "vec_v", "vec_score", "vec_chosen",
          "vec_weight")


def _plan(problem, monkeypatch, *, one_call: bool, iterations: int):
    with monkeypatch.context() as m:
        if not one_call:
            m.setattr(D, "_two", None)
        st = make_stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params, method="full")
        snaps = []
        while not st.done and st.iteration < iterations:
            snaps.append(st.step())
    return snaps


@pytest.mark.skipif(bool(os.environ.get("WORKBENCH_NO_NUMBA")), reason="the one-call path is compiled")
@pytest.mark.parametrize("spec", ["scenes/u_trap.toml", "scenes/paper_insertion.toml",
                                  "tests/data/mbm/box.json#box/2", "tests/data/mbm/table_pick.json#table_pick/2"])
def test_one_call_displacement_is_the_python_path(spec, monkeypatch):
    """paper_insertion's pillar and the MotionBenchMaker cylinders are not boxes: when such a pair must switch
    facets the kernel declines and the Python path finishes from its goal-step solution."""
    problem = load_problem(spec)
    fast = _plan(problem, monkeypatch, one_call=True, iterations=400)
    ref = _plan(problem, monkeypatch, one_call=False, iterations=400)
    assert len(fast) == len(ref)
    one_call = 0
    for a, b in zip(fast, ref):
        assert a.mode == b.mode and a.reason == b.reason, a.iteration
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f"{f} at iteration {a.iteration}")
        assert a.step_rad == b.step_rad
        one_call += "displacement" in a.timings_ms
        assert "displacement" not in b.timings_ms
    assert one_call >= 0.8 * len(fast)  # the one-call path is the one that runs


def test_what_the_kernel_declines_the_python_path_finishes(monkeypatch):
    """On table_pick/2 the kernel declines some iterations (a can or another cylinder among the pairs to switch,
    a QP left to DAQP) after solving the goal-step QP: the Python path then finishes from that solution (the
    plan's steps are checked against the Python path's in the test above)."""
    if D._two is None:
        assert os.environ.get("WORKBENCH_NO_NUMBA")
        return
    problem = load_problem("tests/data/mbm/table_pick.json#table_pick/2")
    statuses = []
    real = D._two

    def spy(*args):
        out = real(*args)
        statuses.append((out[0], out[12]))
        return out

    monkeypatch.setattr(D, "_two", spy)
    st = make_stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params, method="full")
    declined = 0
    while not st.done and st.iteration < 400:
        snap = st.step()
        if statuses and statuses[-1][0] == 0:
            declined += 1
            assert statuses[-1][1]  # the goal step was solved in the kernel: the Python path starts from it
            assert "qp" in snap.timings_ms and "displacement" not in snap.timings_ms
        statuses.clear()
    assert declined > 0

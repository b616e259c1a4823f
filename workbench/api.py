"""The Python front door: ``workbench.load_problem`` and ``workbench.plan``.

    import workbench

    result = workbench.plan("scenes/u_trap.toml", method="escape")
    result.success, result.reason, result.stats["path_length_rad"], result.document  # trajectory JSON

``plan`` is what ``workbench plan`` runs: the method's stepper to its end, then the time parameterisation and the
independent dense verifier; ``success`` means a verified executed motion. Bad input raises a
``workbench.errors.WorkbenchError`` subclass naming the file, field and value (``ParameterError`` for a bad
parameter, ``InvalidProblem`` for a start or goal in collision or outside the joint limits).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from workbench.planner.run import PlanResult
    from workbench.problem import Problem


def load_problem(problem: "str | Path") -> "Problem":
    """A problem from a PROBLEM string, as the command line takes it: a scene TOML, a MoveIt scene YAML, or
    ``PATH#FAMILY/INDEX`` for a MotionBenchMaker problem. Start and goal are checked (``problem.start.valid``)."""
    from workbench.problem import load_problem as _load

    return _load(str(problem))


def plan(problem: "str | Path | Problem", *, method: str = "full", verify: bool = True,
         **params: Any) -> "PlanResult":
    """Plan ``problem`` with ``method`` (``workbench.planner.params.METHODS``); ``params`` override the scene's
    planner parameters by long name or short alias (``xi=0.02``, ``d_i=0.08``, ``preset="paper"``).

    Raises ``InvalidProblem`` when the start or goal is invalid, ``ParameterError`` for an unknown method or
    parameter or a bad value. ``verify=False`` skips the dense verifier (then ``success`` means only reached)."""
    from workbench.errors import ParameterError
    from workbench.planner.params import METHODS
    from workbench.planner.run import plan as _plan
    from workbench.problem import Problem
    from workbench.scene._fields import resolve_parameter

    if method not in METHODS:
        raise ParameterError(f"method: unknown method {method!r} (one of {', '.join(METHODS)})")
    loaded = problem if isinstance(problem, Problem) else load_problem(problem)
    for name in params:
        resolve_parameter(name, f"parameter {name}")
    planner_params = loaded.params.with_mapping(params) if params else loaded.params
    loaded.require_valid()
    return _plan(loaded, method=method, params=planner_params, verify=verify)


__all__ = ["load_problem", "plan"]

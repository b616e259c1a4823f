"""The Python front door: ``workbench.plan`` and ``workbench.load_problem``, and a light ``import workbench``."""

from __future__ import annotations

import subprocess
import sys

import pytest

import workbench
from workbench.errors import InvalidProblem, ParameterError


def test_plan_returns_a_verified_result():
    result = workbench.plan("scenes/u_trap.toml", method="escape")
    assert result.success, result.reason
    assert result.verification is not None and result.verification.ok
    assert result.document is not None and result.document["joint_trajectory"]["points"]
    assert result.stats["path_length_rad"] > 0


def test_plan_takes_parameters_by_alias_and_a_loaded_problem():
    problem = workbench.load_problem("scenes/u_trap.toml")
    assert problem.start.valid and problem.goal.valid
    result = workbench.plan(problem, method="constraints", d_i=0.2, verify=False)
    assert result.stepper.params.d_i_m == 0.2 and result.stepper.method == "constraints"
    assert not result.success  # the constraints method alone dead-locks in the trap (README)


def test_plan_refuses_bad_input_with_typed_errors(tmp_path):
    with pytest.raises(ParameterError, match="unknown method 'nope'"):
        workbench.plan("scenes/u_trap.toml", method="nope")
    with pytest.raises(ParameterError, match="unknown parameter 'x_i'"):
        workbench.plan("scenes/u_trap.toml", x_i=0.1)
    with pytest.raises(ParameterError):
        workbench.plan("scenes/u_trap.toml", d_s=0.5)  # d_s >= d_i
    problem = workbench.load_problem("scenes/u_trap.toml")
    problem.start = type(problem.start)(**{**problem.start.__dict__, "in_collision": True})
    with pytest.raises(InvalidProblem, match="start"):
        workbench.plan(problem)


@pytest.mark.parametrize("code", ["import workbench",
                                  "from workbench.cli import build_parser; build_parser()"])
def test_import_and_help_load_no_planner(code):
    """``import workbench`` and the command line's parser (``workbench --help``) import neither numba nor
    pinocchio: the front door and the commands import what they run when they run."""
    out = subprocess.run([sys.executable, "-c", code + "; import sys; print(sorted(m for m in ('numba', "
                          "'pinocchio', 'coal', 'viser') if m in sys.modules))"], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError):
        workbench.no_such_thing  # noqa: B018

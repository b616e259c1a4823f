"""`workbench plan PROBLEM`: plan one problem with one method.

Exit status: 0 a plan whose executed motion verified (and, with --out, the file written), 1 invalid problem
(start or goal in collision, outside joint limits, unreachable by IK; as ``check``), 2 bad input (file, --set),
3 planning failed or the verifier rejected the trajectory (nothing written)."""

from __future__ import annotations

import argparse
import time

from workbench.commands import _robot_files
import sys

from typing import TYPE_CHECKING

from workbench.errors import EXIT_FAILED, EXIT_OK, ParameterError
from workbench.planner.params import METHODS

if TYPE_CHECKING:  # the command line imports what a command runs only when it runs (workbench --help stays light)
    from workbench.planner.params import PlannerParams


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", help="scene file, or PATH#FAMILY/INDEX for a MotionBenchMaker problem")
    parser.add_argument("--method", choices=METHODS, default="full")
    parser.add_argument("--set", dest="assignments", action="append", default=[], metavar="NAME=VALUE",
                        help="override a planner parameter (repeatable), e.g. --set xi=0.01 --set d_i=0.08")
    parser.add_argument("--out", metavar="FILE.json", help="write the trajectory JSON (only on success)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    parser.add_argument("--no-verify", action="store_true", help=argparse.SUPPRESS)
    _robot_files.add_arguments(parser)


def apply_assignments(params: PlannerParams, assignments: list[str]) -> PlannerParams:
    """``--set NAME=VALUE`` overrides; errors say ``--set``, list long names with their short aliases, and name
    parameters the way the command line did."""
    from workbench.scene._fields import in_user_names, resolve_parameter

    used = []
    for text in assignments:
        if "=" not in text:
            raise ParameterError(f"--set {text!r}: expected NAME=VALUE")
        key = text.split("=", 1)[0].strip()
        resolve_parameter(key, f"--set {key}")
        used.append(key)
    try:
        return params.with_strings(assignments)
    except ParameterError as exc:
        message = str(exc)
        raise ParameterError(in_user_names(message if message.startswith("--set") else f"--set: {message}",
                                           used)) from None


def run(args: argparse.Namespace) -> int:
    from workbench.planner.run import plan
    from workbench.problem import load_problem
    from workbench.trajectory.export import dumps, write_atomic

    t0 = time.perf_counter()
    problem = load_problem(args.problem, robot_files=_robot_files.from_args(args))
    load_s = time.perf_counter() - t0  # the scene read, the robot loaded, the world built
    params = apply_assignments(problem.params, args.assignments)
    problem.require_valid()
    result = plan(problem, method=args.method, params=params, verify=not args.no_verify)
    out = {"problem": args.problem, "method": args.method, "load_time_s": load_s, **result.stats}
    if args.out and result.document is not None and result.success:
        write_atomic(args.out, dumps(result.document))
        out["out"] = args.out
    if args.json:
        print(dumps(out))
    else:
        s = result.stats
        print(f"{args.problem}: {args.method}: {'SUCCESS' if result.success else 'FAILURE'} ({result.reason})")
        print(f"  iterations {s['iterations']}, dead-locks {s['deadlocks']}, sub-goals {s['subgoals']}, "
              f"relaxed QPs {s['relaxed_qps']}")
        print(f"  plan time {s['plan_time_s'] * 1e3:.1f} ms, median iteration {s['iteration_time_ms_median']:.3f} ms")
        raw = s.get("raw_path_length_rad")
        shortened = (f" (shortcut stage: from {raw:.3f} rad in {s['shortcut_time_s'] * 1e3:.1f} ms; "
                     "--set shortcut=off exports the planner's own path)") if raw is not None else ""
        print(f"  path length {s['path_length_rad']:.3f} rad{shortened}, min clearance "
              f"{s['min_clearance_m'] * 1e3:.1f} mm")
        if "duration_s" in s:
            print(f"  trajectory duration {s['duration_s']:.2f} s (TOPP-RA), {s.get('points', '?')} points")
        if s.get("executed_clearance_m") is not None:
            print(f"  executed motion (quintic, as a joint_trajectory_controller runs it): clearance "
                  f"{s['executed_clearance_m'] * 1e3:.1f} mm, deviation from the checked path "
                  f"{s['executed_deviation_rad'] * 1e3:.2f} mrad (<= {s['executed_deviation_m'] * 1e3:.2f} mm)")
        if args.out:
            print(f"  wrote {args.out}" if "out" in out else "  no trajectory written (no success)")
    sys.stdout.flush()
    return EXIT_OK if result.success else EXIT_FAILED

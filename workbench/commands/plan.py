"""`workbench plan PROBLEM`: plan one problem with one method."""

from __future__ import annotations

import argparse
import sys

from workbench.planner.params import METHODS
from workbench.problem import load_problem
from workbench.trajectory.export import dumps, write_atomic


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", help="scene file, or PATH#FAMILY/INDEX for a MotionBenchMaker problem")
    parser.add_argument("--method", choices=METHODS, default="full")
    parser.add_argument("--set", dest="assignments", action="append", default=[], metavar="NAME=VALUE",
                        help="override a planner parameter (repeatable), e.g. --set xi=0.01 --set d_i=0.08")
    parser.add_argument("--out", metavar="FILE.json", help="write the trajectory JSON (only on success)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    parser.add_argument("--no-verify", action="store_true", help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    from workbench.planner.run import plan

    problem = load_problem(args.problem)
    params = problem.params.with_strings(args.assignments)
    problem.require_valid()
    result = plan(problem, method=args.method, params=params, verify=not args.no_verify)
    out = {"problem": args.problem, "method": args.method, **result.stats}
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
        print(f"  path length {s['path_length_rad']:.3f} rad, min clearance {s['min_clearance_m'] * 1e3:.1f} mm")
        if "duration_s" in s:
            print(f"  trajectory duration {s['duration_s']:.2f} s (TOPP-RA)")
        if args.out:
            print(f"  wrote {args.out}" if "out" in out else "  no trajectory written (no success)")
    sys.stdout.flush()
    return 0 if result.success else 1

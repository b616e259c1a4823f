"""Hashes of the planned paths over a fixed set of problems and methods: a refactor that must not change the
plans prints the same lines before and after (run it at two commits and diff the outputs).

    .venv/bin/python scripts/plan_hashes.py > /tmp/after.txt

The clocks are lifted (time budgets of 10^6 s), so a path depends only on the code, not on the machine's load.
"""

from __future__ import annotations

import argparse
import hashlib
import sys

import numpy as np

MBM = "../shared/benchmarks/motionbenchmaker-panda"
PROBLEMS = ["scenes/u_trap.toml", "scenes/paper_insertion.toml", "scenes/paper_bar.toml"] + [
    f"{MBM}/{family}.json#{family}/{i}" for family in ("box", "bookshelf_small", "table_pick") for i in (1, 2, 3)]
METHODS = ["constraints", "facet", "full", "escape"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--problems", nargs="*", default=PROBLEMS)
    ap.add_argument("--save", metavar="FILE.npz", help="also write the paths, for a comparison beyond the hashes")
    args = ap.parse_args()
    from workbench.planner.drivers import make_stepper
    from workbench.problem import load_problem

    paths = {}
    for spec in args.problems:
        problem = load_problem(spec)
        for method in args.methods.split(","):
            params = problem.params.replace(time_budget_s=1e6, graph_time_budget_s=1e6)
            stepper = make_stepper(problem.world, problem.start.q, problem.goal.q, params=params, method=method)
            snap = stepper.run()
            path = np.round(np.array(stepper.path), 12)
            digest = hashlib.sha256(path.tobytes()).hexdigest()[:16]
            print(f"{spec} {method} {snap.mode} {len(path)} {digest}", flush=True)
            paths[f"{spec} {method}"] = path
    if args.save:
        np.savez(args.save, **paths)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The paper's story in the shipped scenes under nearby settings (docs/planner.md, "Margins").

For each scene and each of 7 settings (nominal, step 0.04 / 0.06 rad, xi -25 % / +25 %, d_i -20 % / +20 %),
plans with `constraints`, `facet` and `full` and prints whether the ladder holds: constraints and facet end in a
dead-lock, full reaches the goal with at least ``--min-subgoals`` sub-goals.

    .venv/bin/python scripts/scene_margins.py scenes/paper_insertion.toml scenes/paper_bar.toml scenes/u_trap.toml
"""

from __future__ import annotations

import argparse
import sys

from workbench.planner.run import plan
from workbench.problem import load_problem


def settings(params):
    yield "nominal", {}
    yield "step 0.04", {"step_rad": 0.04}
    yield "step 0.06", {"step_rad": 0.06}
    yield "xi -25 %", {"xi_m": params.xi_m * 0.75}
    yield "xi +25 %", {"xi_m": params.xi_m * 1.25}
    yield "d_i -20 %", {"d_i_m": params.d_i_m * 0.8}
    yield "d_i +20 %", {"d_i_m": params.d_i_m * 1.2}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--min-subgoals", type=int, default=2)
    args = ap.parse_args(argv)
    for spec in args.scenes:
        base = load_problem(spec)
        held = 0
        for label, change in settings(base.params):
            params = base.params.replace(**change)
            out = {}
            for method in ("constraints", "facet", "full"):
                res = plan(base, method=method, params=params, verify=False)
                st = res.stepper
                out[method] = (st.snapshot.mode, st.iteration, st.subgoals)
            ok = (out["constraints"][0] == "failed" and out["facet"][0] == "failed" and out["full"][0] == "reached"
                  and out["full"][2] >= args.min_subgoals)
            held += ok
            print(f"{spec} {label:10s} {'holds' if ok else 'BREAKS'}  " + "  ".join(
                f"{m}: {mode} {it} it. {sg} sub-goals" for m, (mode, it, sg) in out.items()), flush=True)
        print(f"{spec}: the ladder holds in {held} of 7 settings", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Inspect one iteration of a run and compare the methods, from Python (the page shows the same state).

    .venv/bin/python examples/03_inspect_and_compare.py [--port 8082] [--serve]

u_trap with d_i = 0.2 m dead-locks once: the script pauses there ("pause on graph search"), prints the
inspector's view of that iteration (the 26 first-level cells sorted by F), lets the run finish, goes back to the
graph's iteration, then runs every method on the problem and prints the runs table.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time

from workbench.gui import Workbench
from workbench.gui._inspector import graph_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=8082)
    parser.add_argument("--serve", action="store_true", help="keep serving after the script (Ctrl-C to stop)")
    args = parser.parse_args()

    with Workbench(scene="u_trap.toml", port=args.port, export_dir=tempfile.mkdtemp(prefix="wb-"), speed=60) as wb:
        print(f"serving {wb.url}")
        wb.set_params(d_i=0.2)
        wb.set_auto_pause("graph", True)
        wb.plan()
        wb.wait_for(lambda: bool(wb.planner.paused_by) or (wb.snapshot is not None and wb.snapshot.done), timeout=60)
        wb.sync()
        snap = wb.snapshot
        print(f"  {wb.planner.paused_by or snap.mode}")
        if snap.graph is not None:
            print(f"  graph of iteration {snap.iteration}: level {snap.graph.level}, {len(snap.graph.level1)} cells")
            for rank, (k, c) in enumerate(graph_rows(snap.graph)[:5], start=1):
                F = f"{c.F:.3f}" if math.isfinite(c.F) else "inf"
                print(f"    {rank}. cell {k} {c.offset} {c.status:11s} F {F} g {c.g:.3f} h {c.h:.3f} k {c.k}"
                      + ("  <- chosen" if c.chosen else ""))
        g = snap.iteration
        wb.set_auto_pause("graph", False)
        wb.plan()
        final = wb.wait_done(timeout=60)
        print(f"  {final.mode} after {final.iteration} iterations")
        wb.inspect(g)  # robot, pairs, V_i and graph of iteration g again, in the page too
        wb.sync()
        print(f"  inspecting iteration {wb.planner.inspect}: {wb.planner.run.at(g).mode}")

        wb.compare_methods()
        wb.sync()
        wb.wait_for(lambda: wb.planner.compare is None, timeout=300)
        wb.sync()
        print("  runs:")
        for r in wb.runs:
            changed = ", ".join(f"{k}={v}" for k, v in r.changed) or "scene's"
            print(f"    {r.number} {r.method:12s} {r.mode:8s} {r.iterations:5d} it. {r.deadlocks} dead-locks "
                  f"{r.subgoals} sub-goals clearance {r.clearance_m * 1000:.1f} mm {r.time_s:.2f} s ({changed})")
        if args.serve:
            print("serving until Ctrl-C")
            try:
                while True:
                    time.sleep(3600)
            except KeyboardInterrupt:
                pass


if __name__ == "__main__":
    main()

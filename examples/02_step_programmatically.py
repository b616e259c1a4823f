"""Drive the workbench from Python: the page shows every step while a script steps, retunes and exports.

    .venv/bin/python examples/02_step_programmatically.py [--port 8081] [--serve]

Everything goes through the planner thread (the same commands the buttons post), so a browser connected to the
printed URL sees the same state. ``--serve`` keeps the server up at the end.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from workbench.gui import Workbench


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="u_trap.toml")
    parser.add_argument("--port", type=int, default=8081)
    parser.add_argument("--export-dir", default=None, help="default: a temporary directory")
    parser.add_argument("--serve", action="store_true", help="keep serving after the script (Ctrl-C to stop)")
    args = parser.parse_args()
    export_dir = args.export_dir or tempfile.mkdtemp(prefix="workbench-example-")

    with Workbench(scene=args.scene, port=args.port, export_dir=export_dir, speed=100) as wb:
        print(f"serving {wb.url} (scene {args.scene})")

        # Five single steps, exactly like pressing "Step" five times.
        for _ in range(5):
            wb.step()
            wb.sync()
            s = wb.snapshot
            print(f"  step {s.iteration}: mode {s.mode}, {s.n_active} active pairs, "
                  f"closest {s.min_distance_m * 1000:.1f} mm")

        # Run, and retune the influence distance while it runs: applied at the next step.
        wb.plan()
        wb.wait_for(lambda: wb.iteration >= 15, timeout=10)
        wb.set_params(d_i=0.12)
        wb.wait_for(lambda: wb.stepper is not None and wb.stepper.params.d_i_m == 0.12, timeout=10)
        posted, applied = wb.planner.param_log[-1] if wb.planner.param_log else (-1, -1)
        print(f"  d_i -> 0.12 m posted at iteration {posted}, used from iteration {applied}")

        # A refused change (d_s must stay below d_i): the parameters do not change.
        wb.set_params(d_s=0.5)
        wb.sync()
        print(f"  refused: {wb.messages[-1][1]}")

        s = wb.wait_done(timeout=60)
        print(f"  {s.mode} after {s.iteration} iterations: {s.reason}")
        if s.mode == "reached":
            wb.export()
            wb.sync(timeout=120)
            print(f"  {wb.messages[-1][1]}")
        if args.serve:
            print("serving until Ctrl-C")
            try:
                while True:
                    time.sleep(3600)
            except KeyboardInterrupt:
                pass


if __name__ == "__main__":
    main()

"""How the whole `workbench plan` command grows with the scene: u_trap plus N small boxes (out of reach, and
within it), and u_trap's three boxes given as an N-point cloud (their surfaces sampled). One process per row,
as a user runs it; each row is the median of ``--repeats`` runs. Prints a markdown table (docs/benchmarks.md).

    .venv/bin/python scripts/scale_bench.py --out /tmp/scale [--repeats 3] [--methods full,escape]

Columns: the whole command (s), its peak memory (MB), the load time (scene read, robot, world built: the plan
command's ``load_time_s``), the planner's iteration median (ms), its result, and what the verifier checked.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
U_TRAP = ROOT / "scenes" / "u_trap.toml"
U_TRAP_BOXES = [((0.40, 0.03, 0.50), (0.50, 0.0, 0.25)), ((0.03, 0.20, 0.45), (0.30, -0.10, 0.225)),
                ((0.03, 0.20, 0.50), (0.70, -0.10, 0.25))]


def _with_obstacles(blocks: list[str]) -> str:
    text = U_TRAP.read_text()
    return text.replace("[start]", "\n".join(blocks) + "\n[start]")


def far_boxes(n: int) -> str:
    """u_trap plus n 5 cm boxes on a grid from 3 m away (beyond the Panda's reach plus the 1 m margin)."""
    return _with_obstacles([f'[[obstacles]]\nname = "far{i}"\nshape = "box"\nsize = [0.05, 0.05, 0.05]\n'
                            f'position = [{3.0 + (i % 20) * 0.2:.2f}, {-2.0 + ((i // 20) % 20) * 0.2:.2f}, '
                            f'{(i // 400) * 0.2:.2f}]\n' for i in range(n)])


def near_boxes(n: int, seed: int = 0) -> str:
    """u_trap plus n 5 cm boxes behind the robot, 1.3-1.7 m from its base: within reach of the world's pairs,
    off the plan's way."""
    rng = np.random.default_rng(seed)
    blocks = []
    while len(blocks) < n:
        p = rng.uniform([-1.7, -1.7, 0.0], [-0.3, 1.7, 1.2])
        if 1.3 <= np.linalg.norm(p) <= 1.7:
            blocks.append(f'[[obstacles]]\nname = "near{len(blocks)}"\nshape = "box"\nsize = [0.05, 0.05, 0.05]\n'
                          f'position = [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}]\n')
    return _with_obstacles(blocks)


def cloud_scene(n: int, folder: Path, seed: int = 0) -> str:
    """u_trap with its three boxes as n points sampled uniformly over their surfaces (area-weighted)."""
    import trimesh

    meshes = [trimesh.creation.box(extents=s, transform=trimesh.transformations.translation_matrix(c))
              for s, c in U_TRAP_BOXES]
    points, _ = trimesh.sample.sample_surface(trimesh.util.concatenate(meshes), n, seed=seed)
    np.save(folder / f"cloud{n}.npy", np.asarray(points, dtype=float))
    text = U_TRAP.read_text()
    head, rest = text.split("[[obstacles]]", 1)
    return (head + f'[[obstacles]]\nname = "cloud"\nshape = "pointcloud"\nfile = "cloud{n}.npy"\n'
            f'resolution = 0.01\n\n' + rest[rest.index("[start]"):])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the generated scenes")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--methods", default="full,escape")
    ap.add_argument("--boxes", default="10,100,1000,3000,10000")
    ap.add_argument("--points", default="10000,100000,1000000")
    ap.add_argument("--near-max", type=int, default=10000, help="boxes within reach only up to this count")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    cases = [("u_trap", "primitives", 3, U_TRAP)]
    for n in [int(x) for x in args.boxes.split(",") if int(x) > 0]:
        for kind, make in (("far", far_boxes), ("near", near_boxes)):
            if kind == "near" and n > args.near_max:
                continue
            path = args.out / f"{kind}{n}.toml"
            path.write_text(make(n))
            cases.append((f"+{n} boxes {'beyond reach' if kind == 'far' else 'within reach'}", "primitives",
                          3 + n, path))
    for n in [int(x) for x in args.points.split(",") if x]:
        path = args.out / f"cloud{n}.toml"
        path.write_text(cloud_scene(n, args.out))
        cases.append((f"boxes as {n:,} points", "points", n, path))
    for label, unit, count, path in cases:
        for method in args.methods.split(","):
            runs = [run_one(path, method) for _ in range(args.repeats)]
            med = {k: statistics.median([r[k] for r in runs]) for k in
                   ("wall_s", "peak_mb", "load_time_s", "iteration_time_ms_median", "plan_time_s")}
            ok = sum(bool(r["success"]) and bool(r.get("executed_verified")) for r in runs)
            rows.append((label, count, unit, method, med, ok, len(runs)))
            print(f"{label:34s} {method:7s} {med['wall_s']:6.2f} s {med['peak_mb']:6.0f} MB load "
                  f"{med['load_time_s']:6.2f} s iteration {med['iteration_time_ms_median']:.3f} ms "
                  f"verified {ok}/{len(runs)}", file=sys.stderr, flush=True)
    base = {m: next(r for r in rows if r[0] == "u_trap" and r[3] == m)[4] for m in args.methods.split(",")}
    print("| scene | method | whole command | peak memory | load (scene, robot, world) | iteration median | "
          "verified |")
    print("|---|---|---|---|---|---|---|")
    for label, count, unit, method, med, ok, n in rows:
        b = base[method]
        print(f"| {label} | {method} | {med['wall_s']:.2f} s ({med['wall_s'] / b['wall_s']:.2f}x) | "
              f"{med['peak_mb']:.0f} MB ({med['peak_mb'] / b['peak_mb']:.2f}x) | {med['load_time_s']:.2f} s | "
              f"{med['iteration_time_ms_median']:.3f} ms ({med['iteration_time_ms_median'] / b['iteration_time_ms_median']:.2f}x) | "
              f"{ok}/{n} |")
    return 0


def run_one(path: Path, method: str) -> dict:
    """One `workbench plan` in a process of its own, measured from outside: wall time and peak RSS (GNU time's
    way, wait4's rusage of that one child)."""
    import os

    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "workbench.cli", "plan", str(path), "--method", method, "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    out_text = proc.stdout.read()
    err = proc.stderr.read()
    code = os.waitstatus_to_exitcode(status)
    if code not in (0, 3):
        raise SystemExit(f"{path}: exit {code}: {err.strip()[-400:]}")
    out = json.loads(out_text)
    out["wall_s"] = wall
    out["peak_mb"] = usage.ru_maxrss / 1024
    return out


if __name__ == "__main__":
    sys.exit(main())

"""`workbench bench PROBLEMS...`: benchmark methods over many problems (CSV, JSON, Markdown, plots).

PROBLEMS are scene .toml files, MotionBenchMaker .json files (every family, or those of --families) and single
``PATH#FAMILY/INDEX`` problems. One task is one problem with one method, run in a worker process (``--workers``)
or on a Dask cluster (``--cluster``). A problem whose start or goal is invalid under our collision model is
reported ``valid=false`` with the reason, apart from failures, and not run. Writes into --out: results.csv,
results.jsonl (every row with its details), summary.json, summary.md, success_rate.png, time_distribution.png
(and floor.json, floor.md with --floor). ``--forms primitive,cloud`` also runs every problem in its cloud form
(its obstacles' surfaces sampled into one point cloud, written once into OUT/clouds/), each row naming its form.
Exit status 0 when the run completed (whatever the success rates).
"""

from __future__ import annotations

import argparse

from workbench.commands import _robot_files
import shlex
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from workbench.errors import WorkbenchError

DEFAULT_METHODS = "full,constraints,apf,rrtconnect"
PARTIAL_EVERY_S = 60.0  # results.csv / results.jsonl are rewritten this often while the run goes on


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problems", nargs="+", metavar="PROBLEMS",
                        help="scene .toml files, MotionBenchMaker .json files, or PATH#FAMILY/INDEX")
    parser.add_argument("--methods", default=DEFAULT_METHODS,
                        help=f"comma-separated methods (default {DEFAULT_METHODS})")
    parser.add_argument("--families", default=None,
                        help="comma-separated MotionBenchMaker families to take from the .json files (default all)")
    parser.add_argument("--limit", type=int, default=None, metavar="N", help="first N problems of each family")
    parser.add_argument("--time-limit", type=float, default=10.0, metavar="S",
                        help="seconds per problem: our planner's time_budget_s and OMPL's solve time (default 10)")
    parser.add_argument("--workers", type=int, default=1, metavar="N", help="local worker processes (default 1)")
    parser.add_argument("--cluster", default=None, metavar="ADDRESS",
                        help="run the tasks on a Dask distributed scheduler, e.g. tcp://host:8786 (the problem "
                             "files must be at the same absolute paths on the workers)")
    parser.add_argument("--out", default="bench-out", metavar="DIR", help="output directory (default bench-out/)")
    parser.add_argument("--set", dest="assignments", action="append", default=[], metavar="NAME=VALUE",
                        help="override a planner parameter for every problem (repeatable)")
    parser.add_argument("--seed", type=int, default=1,
                        help="base seed of RRTConnect (each problem's seed derives from it; default 1)")
    parser.add_argument("--floor", action="store_true",
                        help="also measure the per-iteration cost of full vs the floor on the paper scenes and the "
                             "proximity micro-benchmark (in this process, before the tasks)")
    parser.add_argument("--floor-sample", type=int, default=0, metavar="N",
                        help="with --floor, also measure the first N problems of each MotionBenchMaker family "
                             "among PROBLEMS (default 0: the scenes only)")
    parser.add_argument("--floor-repeats", type=int, default=None, metavar="N",
                        help="with --floor, plans per problem for the per-iteration breakdown (default 5)")
    parser.add_argument("--floor-only", action="store_true",
                        help="measure the floor (implies --floor) and write floor.json / floor.md, run no tasks")
    parser.add_argument("--forms", default="primitive",
                        help="comma-separated forms of each problem: primitive (as given), cloud (its obstacles' "
                             "surfaces sampled into a point cloud, OUT/clouds/); default primitive")
    parser.add_argument("--cloud-density", type=float, default=None, metavar="PER_M2",
                        help="with the cloud form: samples per m^2 of obstacle surface (default 40000)")
    parser.add_argument("--cloud-resolution", type=float, default=None, metavar="M",
                        help="with the cloud form: voxel edge of the cloud's collision model, m (default 0.01)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--no-plots", action="store_true", help=argparse.SUPPRESS)
    _robot_files.add_arguments(parser)


def _split(text: str | None) -> list[str]:
    return [s.strip() for s in (text or "").split(",") if s.strip()]


def _forms(args: argparse.Namespace) -> tuple[list[str], float, float]:
    """--forms, --cloud-density, --cloud-resolution, checked: (forms, density per m^2, voxel edge m)."""
    from workbench.bench.runner import check_forms
    from workbench.scene.cloud_form import DEFAULT_CLOUD_DENSITY_PER_M2, check_density, check_resolution
    from workbench.scene.model import DEFAULT_CLOUD_RESOLUTION_M

    forms = check_forms(_split(args.forms))
    density = DEFAULT_CLOUD_DENSITY_PER_M2 if args.cloud_density is None else args.cloud_density
    resolution = DEFAULT_CLOUD_RESOLUTION_M if args.cloud_resolution is None else args.cloud_resolution
    return forms, check_density(density, "--cloud-density"), check_resolution(resolution, "--cloud-resolution")


def _floor_scenes(problems: list[str], refs=(), sample: int = 0) -> list[str]:
    """The scene files given (else every paper scene), then the first ``sample`` problems of each
    MotionBenchMaker family among ``refs``."""
    from workbench.paths import SCENES_DIR

    given = [p for p in problems if "#" not in p and p.lower().endswith(".toml")]
    out = given or [str(p) for p in sorted(SCENES_DIR.glob("*.toml"))]
    count: dict[str, int] = {}
    for r in refs:
        if "#" in r.spec and count.get(r.family, 0) < sample:
            count[r.family] = count.get(r.family, 0) + 1
            out.append(r.spec)
    return out


def _source_state() -> dict[str, str | None]:
    """The commit checked out and a digest of the package's sources as the workers will import them (the
    working tree may differ from the commit): which code produced a results directory."""
    import hashlib

    root = Path(__file__).resolve().parents[2]
    digest = hashlib.sha256()
    for path in sorted((root / "workbench").rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    head = None
    try:
        ref = (root / ".git" / "HEAD").read_text(encoding="utf-8").strip()
        if ref.startswith("ref: "):
            ref_path = root / ".git" / ref[5:]
            head = ref_path.read_text(encoding="utf-8").strip() if ref_path.exists() else ref[5:]
        else:
            head = ref
    except OSError:
        pass
    return {"git_head": head, "source_sha256": digest.hexdigest()[:16]}


def run(args: argparse.Namespace) -> int:
    from workbench.bench.report import write_report
    from workbench.bench.runner import (METHODS, Progress, describe, expand_problems, make_tasks, run_tasks,
                                        split_variant)
    from workbench.commands.plan import apply_assignments
    from workbench.planner.params import PlannerParams

    methods = _split(args.methods)
    if not methods:
        raise WorkbenchError("--methods: no method given")
    for m in methods:  # a variant's parameters must parse here, not fail in every task
        try:
            apply_assignments(PlannerParams(), split_variant(m)[1])
        except WorkbenchError as exc:
            raise WorkbenchError(f"--methods {m}: {str(exc).removeprefix('--set').lstrip(': ')}") from None
    unknown = [m for m in methods if split_variant(m)[0] not in METHODS]
    if unknown:
        raise WorkbenchError(f"--methods: unknown method {', '.join(map(repr, unknown))} (one of {', '.join(METHODS)})")
    methods = list(dict.fromkeys(methods))
    if not (args.time_limit > 0):
        raise WorkbenchError("--time-limit must be a positive number of seconds")
    if args.workers < 1:
        raise WorkbenchError("--workers must be at least 1")
    if args.limit is not None and args.limit < 1:
        raise WorkbenchError("--limit must be a positive integer")
    apply_assignments(PlannerParams(), args.assignments)  # a bad --set fails here, not in every task
    forms, density, resolution = _forms(args)

    if any(split_variant(m)[0] == "vamp" for m in methods):  # an optional peer: fail here when it is missing
        from workbench.bench.vamp_peer import require

        require()
    refs = expand_problems(args.problems, families=_split(args.families) or None, limit=args.limit)
    if not refs:
        raise WorkbenchError("no problems to run")
    robot_files = _robot_files.from_args(args)
    if robot_files is not None:  # a bad URDF or SRDF fails here, once, and the self-collision cache is made once
        from workbench.problem import load_problem

        load_problem(refs[0].spec, robot_files=robot_files)
    out = Path(args.out)
    clouds, cloud_meta = None, None
    if args.floor_only:  # no tasks run: no clouds to write
        forms = ["primitive"]
    if "cloud" in forms:
        from workbench.bench.forms import CLOUDS_DIR, write_clouds

        print(f"workbench bench: the cloud form of {len(refs)} problem(s), {density:g} points per m^2, voxel edge "
              f"{resolution:g} m, into {out / CLOUDS_DIR}/...", file=sys.stderr, flush=True)
        clouds = write_clouds(refs, out / CLOUDS_DIR, density_per_m2=density, resolution_m=resolution,
                              seed=args.seed, robot_files=robot_files, log=sys.stderr)
        cloud_meta = {"density_per_m2": density, "resolution_m": resolution, "folder": str(out / CLOUDS_DIR),
                      "written": sum(1 for c in clouds.values() if not c.error)}
    tasks = make_tasks(refs, methods, time_limit_s=args.time_limit, assignments=args.assignments, seed=args.seed,
                       robot_files=robot_files, forms=forms, clouds=clouds)
    out.mkdir(parents=True, exist_ok=True)
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    meta = {"command": "workbench bench " + " ".join(shlex.quote(a) for a in sys.argv[2:])
            if len(sys.argv) > 1 and sys.argv[1] == "bench" else None,
            "methods": methods, "time_limit_s": args.time_limit, "workers": None if args.cluster else args.workers,
            "cluster": args.cluster, "parameters": list(args.assignments), "seed": args.seed, "started": started,
            "problems": len(refs), "tasks": len(tasks), "forms": forms}
    if cloud_meta is not None:
        meta["cloud"] = cloud_meta
    from workbench.bench.runner import peer_settings

    meta["peers"] = peer_settings(methods)  # how each sampling-based peer was run, to reproduce it
    import platform
    meta["host"] = platform.node()
    meta.update(_source_state())
    log = sys.stderr
    where = f"cluster {args.cluster}" if args.cluster else f"{args.workers} worker(s)"
    print(f"workbench bench: {describe(tasks)}; {where}"
          f"; time limit {args.time_limit:g} s; writing {out}/", file=log, flush=True)

    floor = None
    if args.floor or args.floor_only:
        from workbench.bench.floor import PLAN_REPEATS, floor_markdown, run_floor

        scenes = _floor_scenes(list(args.problems), refs, max(0, args.floor_sample))
        print(f"workbench bench: floor on {len(scenes)} problem(s) and the proximity micro-benchmark...", file=log,
              flush=True)
        floor = run_floor(scenes, time_limit_s=args.time_limit, assignments=args.assignments,
                          plan_repeats=args.floor_repeats or PLAN_REPEATS)
        floor["command"] = meta["command"]
        if args.floor_only:
            import json

            from workbench.bench.report import write_atomic

            write_atomic(out / "floor.json", json.dumps(floor, indent=1, default=_json_default) + "\n")
            write_atomic(out / "floor.md", floor_markdown(floor))
            print(f"workbench bench: floor of {len(scenes)} problem(s) in {floor['elapsed_s']:.1f} s; wrote "
                  f"floor.json, floor.md to {out}/", file=log)
            print(floor_markdown(floor).rstrip())
            return 0

    from workbench.bench.report import results_csv, results_jsonl, write_atomic

    progress = Progress(len(tasks), log, enabled=not args.no_progress)
    done_rows: list[dict] = []
    last_partial = [time.monotonic()]

    def on_row(row: dict) -> None:
        done_rows.append(row)
        progress.update(row)
        now = time.monotonic()
        if now - last_partial[0] >= PARTIAL_EVERY_S:
            rows = sorted(done_rows, key=lambda r: r["order"])
            write_atomic(out / "results.csv", results_csv(rows))
            write_atomic(out / "results.jsonl", results_jsonl(rows))
            last_partial[0] = now

    try:
        rows = run_tasks(tasks, workers=args.workers, cluster=args.cluster, on_row=on_row)
    except KeyboardInterrupt:
        progress.close()
        rows = sorted(done_rows, key=lambda r: r["order"])
        meta.update(elapsed_s=time.perf_counter() - t0, interrupted=True)
        write_report(out, rows, meta=meta, floor=floor, plots=not args.no_plots)
        print(f"workbench bench: interrupted; {len(rows)} of {len(tasks)} rows written to {out}/", file=log)
        raise
    progress.close()
    meta["elapsed_s"] = time.perf_counter() - t0
    files = write_report(out, rows, meta=meta, floor=floor, plots=not args.no_plots)

    n_valid = sum(1 for r in rows if r["valid"] is True)
    n_ok = sum(1 for r in rows if r["success"])
    n_invalid = sum(1 for r in rows if r["valid"] is False)
    print(f"workbench bench: {len(rows)} rows, {n_ok} solved, {n_valid} valid, {n_invalid} invalid "
          f"(not run), {meta['elapsed_s']:.1f} s; wrote {', '.join(sorted(files))} to {out}/", file=log)
    print((out / "summary.md").read_text(encoding="utf-8").split("## Failure reasons")[0].rstrip())
    sys.stdout.flush()
    return 0


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)

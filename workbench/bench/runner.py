"""Benchmark tasks: expand PROBLEMS into specs, run one (spec, method) per task, locally or on a Dask cluster.

A task is one problem with one method. Workers load the problem themselves from the spec (a path, absolute
so that it means the same on every machine of a cluster that shares the file system, plus ``#FAMILY/INDEX``
for a MotionBenchMaker problem) and keep the last few loaded problems per thread, so the methods of one
problem share one load. ``run_task`` never raises: any exception becomes a row with ``success=False`` and
the error text as its reason.

Local runs use a ``ProcessPoolExecutor`` with the ``spawn`` start method (no fork of a parent holding
pinocchio, OpenBLAS or OMPL state). A worker process that dies (a crash inside a C++ library) does not end the
run: the tasks that were in flight are re-run one at a time in fresh processes to find the one that killed it,
which becomes an error row. ``--cluster ADDRESS`` sends the same tasks to ``distributed.Client(ADDRESS)``.
"""

from __future__ import annotations

import math
import os
import platform
import threading
import time
import traceback
import zlib
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from workbench.errors import WorkbenchError

from workbench.bench.peers import PEERS, run_peer, settings as peer_settings_of
from workbench.planner.params import METHODS as PLANNER_METHODS

PEER_METHODS = tuple(PEERS)
METHODS = PLANNER_METHODS + PEER_METHODS
OUR_METHODS = PLANNER_METHODS
SCENE_FAMILY = "scenes"  # the family of problems given as single scene files
FORMS = ("primitive", "cloud")  # a problem as given, and its cloud form (workbench.scene.cloud_form)
_PROBLEM_CACHE_SIZE = 2  # problems kept per worker thread


@dataclass(frozen=True)
class ProblemRef:
    spec: str  # what workers load: absolute path (+ #FAMILY/INDEX)
    family: str
    index: str  # the MBM index, or the scene file's stem


@dataclass(frozen=True)
class Task:
    order: int  # position in the expanded list: rows are reported in this order
    spec: str
    family: str
    index: str
    method: str
    time_limit_s: float
    assignments: tuple[str, ...] = ()
    seed: int = 1  # RRTConnect's seed: a function of (base seed, family, index), the same on every executor
    robot_files: Any = None  # workbench.scene.model.RobotFiles: the arm of MoveIt problems (--urdf, --srdf)
    form: str = "primitive"  # one of FORMS
    cloud: Any = None  # the cloud form: workbench.scene.cloud_form.CloudForm (its file, written once per problem)


def task_seed(base: int, family: str, index: str) -> int:
    return max(1, zlib.crc32(f"{base}:{family}/{index}".encode()) & 0x7FFFFFFF)


# ---------------------------------------------------------------------------------------------- expansion
def _resolve_path(text: str) -> Path:
    from workbench.problem import SCENES_DIR

    path = Path(text)
    if not path.exists() and not path.is_absolute() and (SCENES_DIR / path).exists():
        path = SCENES_DIR / path
    if not path.exists():
        raise WorkbenchError(f"{text}: file does not exist")
    return path.resolve()


def expand_problems(problems: Sequence[str], *, families: Sequence[str] | None = None,
                    limit: int | None = None) -> list[ProblemRef]:
    """PROBLEMS (scene files, MBM .json files, single ``PATH#FAMILY/INDEX``) as a list of problems.

    ``families`` filters the problems of MBM files (a family missing from every given file is an error);
    ``limit`` keeps the first N problems of each family (scene files form the family ``scenes``).
    """
    from workbench.scene import mbm_layout
    from workbench.scene.mbm import list_mbm_problems

    if limit is not None and limit < 1:
        raise WorkbenchError("--limit must be a positive integer")
    wanted = list(dict.fromkeys(families)) if families else None
    refs: list[ProblemRef] = []
    seen_families: set[str] = set()
    for text in problems:
        path_part, sep, fragment = str(text).partition("#")
        path = _resolve_path(path_part)
        suffix = path.suffix.lower()
        layout = path.is_dir() or mbm_layout.is_archive(path)  # MoveIt problems in MotionBenchMaker's layout
        if sep:
            family, slash, index = fragment.rpartition("/")
            if layout and not slash and index.strip():  # FOLDER#INDEX, ARCHIVE#INDEX: its one family
                family, slash = mbm_layout.sole_family(mbm_layout.families(path), text), "/"
            if not slash or not family or not index:
                raise WorkbenchError(f"{text}: expected PATH#FAMILY/INDEX" + (" or FOLDER#INDEX" if layout else ""))
            refs.append(ProblemRef(f"{path}#{family}/{index.strip()}", family, index.strip()))
            continue
        if layout:
            for spec, family, index in mbm_layout.list_problems(path):
                seen_families.add(family)
                if wanted is None or family in wanted:
                    refs.append(ProblemRef(spec, family, index))
        elif suffix == ".json":
            for spec in list_mbm_problems(path):
                family, _, index = spec.rpartition("#")[2].rpartition("/")
                seen_families.add(family)
                if wanted is None or family in wanted:
                    refs.append(ProblemRef(spec, family, index))
        elif suffix in (".toml", ".yaml", ".yml"):
            refs.append(ProblemRef(str(path), SCENE_FAMILY, path.stem))
        else:
            raise WorkbenchError(f"{text}: unknown problem file type {suffix!r} (expected .toml, .json, .yaml, "
                                 "a folder or archive of MoveIt problems, or PATH#FAMILY/INDEX)")
    if wanted is not None:
        missing = [f for f in wanted if f not in seen_families]
        if missing:
            raise WorkbenchError(f"--families: no family {', '.join(map(repr, missing))} in the given "
                                 f"MotionBenchMaker files (families: {', '.join(sorted(seen_families)) or 'none'})")
    refs = list(OrderedDict((r.spec, r) for r in refs).values())  # duplicates once, first position kept
    if limit is not None:
        count: dict[str, int] = {}
        kept = []
        for r in refs:
            count[r.family] = count.get(r.family, 0) + 1
            if count[r.family] <= limit:
                kept.append(r)
        refs = kept
    return refs


def check_forms(forms: Sequence[str]) -> list[str]:
    """``--forms`` as a list, each once, every one of FORMS."""
    forms = list(dict.fromkeys(forms))
    if not forms:
        raise WorkbenchError("--forms: no form given")
    unknown = [f for f in forms if f not in FORMS]
    if unknown:
        raise WorkbenchError(f"--forms: unknown form {', '.join(map(repr, unknown))} (one of {', '.join(FORMS)})")
    return forms


def make_tasks(refs: Sequence[ProblemRef], methods: Sequence[str], *, time_limit_s: float,
               assignments: Sequence[str] = (), seed: int = 1, robot_files: Any = None,
               forms: Sequence[str] = ("primitive",), clouds: Mapping[str, Any] | None = None) -> list[Task]:
    """Problem-major order (all forms and methods of a problem next to each other: one load per worker). The
    cloud form needs each problem's cloud, ``clouds[spec]`` (``workbench.bench.forms.write_clouds``); the seed of
    a problem is the same in every form."""
    check_forms(forms)
    tasks = []
    for r in refs:
        for form in forms:
            cloud = None
            if form == "cloud":
                if clouds is None or r.spec not in clouds:
                    raise WorkbenchError(f"{r.spec}: no cloud form written for this problem")
                cloud = clouds[r.spec]
            for m in methods:
                tasks.append(Task(len(tasks), r.spec, r.family, r.index, m, float(time_limit_s), tuple(assignments),
                                  task_seed(seed, r.family, r.index), robot_files, form, cloud))
    return tasks


# ---------------------------------------------------------------------------------------------- one task
_local = threading.local()


def _load(spec: str, robot_files: Any = None, cloud: Any = None):
    """The problem of ``spec``; with ``cloud`` (a CloudForm), its cloud form."""
    from workbench.problem import load_problem, load_scene

    cache: OrderedDict | None = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = OrderedDict()
    key = (spec, robot_files, cloud)
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    scene = None
    if cloud is not None:
        from workbench.scene.cloud_form import with_cloud

        scene = load_scene(spec, robot_files=robot_files)  # a problem that does not load says so, as its primitive
        if cloud.error:
            raise WorkbenchError(f"no cloud form: {cloud.error}")
        scene = with_cloud(scene, cloud)
    problem = load_problem(spec, robot_files=robot_files, scene=scene)
    cache[key] = problem
    while len(cache) > _PROBLEM_CACHE_SIZE:
        cache.popitem(last=False)
    return problem


def _base_row(task: Task) -> dict[str, Any]:
    extra: dict[str, Any] = {}
    if task.cloud is not None:
        c = task.cloud
        extra.update(cloud=c.path, cloud_points=c.points, cloud_resolution_m=c.resolution_m,
                     cloud_density_per_m2=c.density_per_m2)
    return {"family": task.family, "index": task.index, "method": task.method, "form": task.form,
            "valid": None, "success": False,
            "reason": "", "time_s": None, "iterations": None, "deadlocks": None, "subgoals": None,
            "path_length_rad": None, "min_clearance_m": None,
            "spec": task.spec, "order": task.order, "time_limit_s": task.time_limit_s, "seed": task.seed,
            "host": platform.node(), "pid": os.getpid(), "wall_s": None, "extra": extra}


def _error_text(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def error_row(task: Task, message: str, *, valid: bool | None = None) -> dict[str, Any]:
    row = _base_row(task)
    row["valid"] = valid
    row["reason"] = message
    return row


def run_task(task: Task) -> dict[str, Any]:
    """Run one (problem, method); always returns a row, never raises."""
    t_wall = time.perf_counter()
    row = _base_row(task)
    try:
        try:
            problem = _load(task.spec, task.robot_files, task.cloud)
        except Exception as exc:  # noqa: BLE001
            row["reason"] = f"error loading the problem: {_error_text(exc)}"
            return row
        row["valid"] = bool(problem.valid)
        if not problem.valid:
            parts = [f"{label} {check.reason()}" for label, check in (("start", problem.start),
                                                                       ("goal", problem.goal)) if not check.valid]
            row["reason"] = "; ".join(parts)
            return row
        try:
            _run_method(task, problem, row)
        except Exception as exc:  # noqa: BLE001
            row["success"] = False
            row["reason"] = f"error: {_error_text(exc)}"
            row["extra"]["traceback"] = traceback.format_exc(limit=8)
        return row
    finally:
        row["wall_s"] = time.perf_counter() - t_wall


def split_variant(method: str) -> tuple[str, list[str]]:
    """``full[preset=paper;graph_max_level=3]`` -> ("full", ["preset=paper", "graph_max_level=3"]): a method
    with its own parameter changes (on top of the problem's and ``--set``), for ablation tables."""
    if "[" not in method:
        return method, []
    if not method.endswith("]"):
        raise WorkbenchError(f"--methods: {method!r}: expected METHOD[NAME=VALUE;...]")
    base, inner = method[:-1].split("[", 1)
    return base, [a for a in inner.split(";") if a.strip()]


def _run_method(task: Task, problem, row: dict[str, Any]) -> None:
    base, variant = split_variant(task.method)
    assignments = list(task.assignments) + variant
    params = problem.params.with_strings(assignments) if assignments else problem.params
    params = params.replace(time_budget_s=float(task.time_limit_s))
    if base in PEERS:
        res = run_peer(base, problem, time_limit_s=task.time_limit_s, params=params, seed=task.seed)
        success, reason, stats = res.success, res.reason, res.stats
    elif base in OUR_METHODS:
        from workbench.planner.run import plan

        res = plan(problem, method=base, params=params)
        success, reason, stats = res.success, res.reason, res.stats
    else:
        raise WorkbenchError(f"unknown method {task.method!r} (one of {', '.join(METHODS)})")
    row["success"] = bool(success)
    row["reason"] = reason
    row["time_s"] = _num(stats.get("plan_time_s"))
    for key in ("iterations", "deadlocks", "subgoals"):
        row[key] = None if stats.get(key) is None else int(stats[key])
    row["path_length_rad"] = _num(stats.get("path_length_rad"))
    row["min_clearance_m"] = _num(stats.get("min_clearance_m"))
    keep = ("iteration_time_ms_median", "time_per_iteration_ms", "relaxed_qps", "waypoints", "duration_s",
            "time_parameterization_s", "verify_time_s", "solve_time_s", "simplify_time_s", "validity_checks",
            "ompl_status", "graph_search_ms_median", "setup_time_s", "raw_waypoints", "vamp_solved", "mode",
            "motion_check_step_rad", "motion_resolution_fraction", "motion_bound_m",
            "executed_deviation_rad", "executed_deviation_m", "executed_clearance_m")  # the verifier's figures
    row["extra"].update({k: stats[k] for k in keep if k in stats})


def _num(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else (math.inf if v > 0 else None)


# ---------------------------------------------------------------------------------------------- executors
def _init_worker() -> None:
    """Runs first in every spawned worker process: one BLAS thread, Ctrl-C left to the parent."""
    import signal

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from ompl import util as ou
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
    except Exception:  # noqa: BLE001
        pass


Callback = Callable[[dict[str, Any]], None]


def run_tasks(tasks: Sequence[Task], *, workers: int = 1, cluster: str | None = None,
              on_row: Callback | None = None,
              fn: Callable[[Task], dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Run every task and return the rows in task order; ``on_row(row)`` as each one finishes.

    ``fn`` (default ``run_task``) must be importable by name in the workers."""
    fn = fn or run_task
    if cluster:
        rows = _run_dask(tasks, cluster, on_row, fn)
    else:
        rows = _run_pool(tasks, max(1, int(workers)), on_row, fn)
    return sorted(rows, key=lambda r: r["order"])


def _pool(workers: int):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_init_worker)


def _run_pool(tasks: Sequence[Task], workers: int, on_row: Callback | None, fn) -> list[dict[str, Any]]:
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    rows: list[dict[str, Any]] = []

    def emit(row: dict[str, Any]) -> None:
        rows.append(row)
        if on_row is not None:
            on_row(row)

    pending = list(tasks)[::-1]  # pop() from the end keeps task order
    in_flight_max = 2 * workers
    pool = _pool(workers)
    try:
        futures: dict[Any, Task] = {}
        while pending or futures:
            while pending and len(futures) < in_flight_max:
                t = pending.pop()
                futures[pool.submit(fn, t)] = t
            done, _ = wait(list(futures), return_when=FIRST_COMPLETED)
            broken = False
            for fut in done:
                task = futures.pop(fut)
                try:
                    emit(fut.result())
                except BrokenProcessPool:
                    broken = True
                    futures[fut] = task  # a suspect, handled below
                except Exception as exc:  # noqa: BLE001  (pickling errors and the like)
                    emit(error_row(task, f"error: {_error_text(exc)}"))
            if broken:
                suspects = sorted(futures.values(), key=lambda t: t.order)
                futures = {}
                pool.shutdown(wait=False, cancel_futures=True)
                for task in suspects:  # one at a time, each in a fresh process: find the one that kills it
                    emit(_run_isolated(task, fn))
                pool = _pool(workers)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return rows


def _run_isolated(task: Task, fn) -> dict[str, Any]:
    from concurrent.futures.process import BrokenProcessPool

    pool = _pool(1)
    try:
        return pool.submit(fn, task).result()
    except BrokenProcessPool:
        return error_row(task, "error: the worker process died (a crash in native code) while running this task")
    except Exception as exc:  # noqa: BLE001
        return error_row(task, f"error: {_error_text(exc)}")
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_dask(tasks: Sequence[Task], address: str, on_row: Callback | None, fn) -> list[dict[str, Any]]:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover
        raise WorkbenchError(f"--cluster needs dask.distributed ({exc})") from None
    try:
        client = Client(address, timeout="30s")
    except Exception as exc:  # noqa: BLE001
        raise WorkbenchError(f"--cluster {address}: cannot connect to the Dask scheduler "
                             f"({_error_text(exc)})") from None
    rows: list[dict[str, Any]] = []
    try:
        client.run(_init_worker_dask)
        futures = client.map(fn, list(tasks), pure=False,
                             key=[f"bench-{t.order}-{t.method}-{os.getpid()}-{time.time_ns()}" for t in tasks])
        by_key = {f.key: t for f, t in zip(futures, tasks)}
        for fut in as_completed(futures):
            task = by_key[fut.key]
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001  (KilledWorker after retries, a lost connection...)
                row = error_row(task, f"error: {_error_text(exc)}")
            rows.append(row)
            if on_row is not None:
                on_row(row)
            fut.release()
    finally:
        client.close()
    return rows


def _init_worker_dask() -> None:
    try:
        from ompl import util as ou
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
    except Exception:  # noqa: BLE001
        pass


# ---------------------------------------------------------------------------------------------- progress
class Progress:
    """A one-line progress bar on a stream: counts, successes, invalid problems, elapsed time and ETA.

    On a terminal the line is redrawn with ``\\r`` (at most 10 times a second); otherwise (a log file) a full line
    is printed every 5 % of the tasks or every minute.
    """

    def __init__(self, total: int, stream=None, *, enabled: bool = True, width: int = 24):
        import sys

        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.width = width
        self.done = self.ok = self.invalid = self.errors = 0
        self.t0 = time.monotonic()
        self._last = 0.0
        self._last_done_line = 0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        if row.get("valid") is False:
            self.invalid += 1
        elif row.get("success"):
            self.ok += 1
        elif str(row.get("reason", "")).startswith("error"):
            self.errors += 1
        self._draw()

    def line(self) -> str:
        elapsed = time.monotonic() - self.t0
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(self.width * frac))
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        text = (f"[{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total}  ok {self.ok}  "
                f"invalid {self.invalid}")
        if self.errors:
            text += f"  errors {self.errors}"
        return text + f"  elapsed {_clock(elapsed)}  ETA {_clock(eta)}"

    def _draw(self, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self._tty:
            if final or now - self._last >= 0.1 or self.done == self.total:
                self.stream.write("\r" + self.line() + "\x1b[K")
                self.stream.flush()
                self._last = now
        else:
            step = max(1, self.total // 20)
            if final or self.done - self._last_done_line >= step or now - self._last >= 60 or self.done == self.total:
                if self.done != self._last_done_line or final:
                    self.stream.write(self.line() + "\n")
                    self.stream.flush()
                self._last, self._last_done_line = now, self.done

    def close(self) -> None:
        if self.enabled and self._tty:
            self._draw(final=True)
            self.stream.write("\n")
            self.stream.flush()


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def describe(tasks: Iterable[Task]) -> str:
    tasks = list(tasks)
    fams = OrderedDict()
    for t in tasks:
        fams.setdefault(t.family, set()).add(t.index)
    methods = list(OrderedDict.fromkeys(t.method for t in tasks))
    forms = list(OrderedDict.fromkeys(t.form for t in tasks))
    parts = ", ".join(f"{f} ({len(ix)})" for f, ix in fams.items())
    text = f"{len(tasks)} tasks: {parts} x {', '.join(methods)}"
    return text if forms == ["primitive"] else f"{text} x forms {', '.join(forms)}"


def peer_settings(methods: Sequence[str]) -> dict[str, Any]:
    """What each sampling-based peer among ``methods`` was run with (written into summary.json)."""
    bases = dict.fromkeys(split_variant(m)[0] for m in methods)
    return {m: peer_settings_of(m) for m in bases if m in PEERS}
"""`workbench bench`: expansion of PROBLEMS, the four methods end to end, the output files and their columns,
invalid-problem accounting, exceptions as rows, the floor, and the Dask path giving the same rows."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import colliding_start_toml

from workbench.bench import report as R
from workbench.bench.runner import Progress, Task, expand_problems, make_tasks, run_task, run_tasks, task_seed
from workbench.planner.params import PlannerParams
from workbench.cli import main
from workbench.errors import WorkbenchError

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "mbm"
BOX = str(DATA / "box.json")
U_TRAP = str(ROOT / "scenes" / "u_trap.toml")
METHODS = ["full", "constraints", "apf", "rrtconnect"]
KEY = ("family", "index", "method", "valid", "success")
# The local and the cluster runs must end the same way on any machine load: an iteration budget decides the
# stepper's plans (box/2 full reaches at 1,642 iterations, about 4 s here: a 5 s clock once cut it off in one
# run only), the clock only bounds them.
SAME_EVERYWHERE = ["--time-limit", "30", "--set", "max_iterations=600"]

COLLIDING_TOML = colliding_start_toml(goal=[0.3, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _bench(argv: list[str], capsys: pytest.CaptureFixture[str] | None = None) -> int:
    return main(["bench", *argv, "--no-progress"])


def _keys(rows):
    return [tuple(r[k] for k in KEY) for r in rows]


# ---------------------------------------------------------------------------------------------- expansion
def test_expand_problems_limit_families_and_single_specs() -> None:
    refs = expand_problems([BOX], limit=2)
    assert [(r.family, r.index) for r in refs] == [("box", "1"), ("box", "2")]
    assert all(Path(r.spec.partition("#")[0]).is_absolute() for r in refs)
    assert len(expand_problems([BOX])) == 100
    assert len(expand_problems([BOX, str(DATA / "table_pick.json")], families=["table_pick"], limit=3)) == 3
    refs = expand_problems([f"{BOX}#box/7", "u_trap.toml", f"{BOX}#box/7"])  # scenes/ resolved, duplicate once
    assert [(r.family, r.index) for r in refs] == [("box", "7"), ("scenes", "u_trap")]
    with pytest.raises(WorkbenchError, match="no family 'shelf'"):
        expand_problems([BOX], families=["shelf"])
    with pytest.raises(WorkbenchError, match="does not exist"):
        expand_problems(["no/such/file.json"])


def test_tasks_are_problem_major_with_stable_seeds() -> None:
    refs = expand_problems([BOX], limit=2)
    tasks = make_tasks(refs, METHODS, time_limit_s=3.0)
    assert [(t.index, t.method) for t in tasks[:5]] == [("1", m) for m in METHODS] + [("2", "full")]
    assert [t.order for t in tasks] == list(range(8))
    assert tasks[0].seed == tasks[3].seed == task_seed(1, "box", "1") != tasks[4].seed


def test_cli_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert _bench([BOX, "--methods", "full,prm"]) == 2
    assert "unknown method 'prm'" in capsys.readouterr().err
    assert _bench([BOX, "--families", "nope"]) == 2
    assert "no family 'nope'" in capsys.readouterr().err
    assert _bench([BOX, "--set", "nonsense=1"]) == 2
    assert "unknown parameter" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- one task
def test_exception_in_a_task_becomes_a_row(monkeypatch: pytest.MonkeyPatch) -> None:
    import workbench.planner.run as run_mod

    def boom(*args, **kwargs):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(run_mod, "plan", boom)
    row = run_task(Task(0, U_TRAP, "scenes", "u_trap", "full", 1.0))
    assert row["valid"] is True and row["success"] is False
    assert row["reason"] == "error: RuntimeError: boom"
    assert "traceback" in row["extra"]


def test_unloadable_problem_becomes_a_row(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("format = 1\n[[obstacles]]\nshape = 'teapot'\n", encoding="utf-8")
    row = run_task(Task(0, str(bad), "scenes", "bad", "apf", 1.0))
    assert row["valid"] is None and row["success"] is False
    assert row["reason"].startswith("error loading the problem: ")


def crash_on_apf(task: Task) -> dict:
    """Runs in a spawned worker (imported from this file): the apf task kills its process."""
    if task.method == "apf":
        os._exit(3)
    return run_task(task)


@pytest.mark.slow
def test_a_dying_worker_does_not_end_the_run(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]))
    from test_bench import crash_on_apf as fn  # the module name the workers import

    tasks = make_tasks(expand_problems([U_TRAP]), ["full", "apf", "constraints"], time_limit_s=3.0)
    rows = run_tasks(tasks, workers=2, fn=fn)
    assert [r["method"] for r in rows] == ["full", "apf", "constraints"]
    assert rows[1]["success"] is False and "worker process died" in rows[1]["reason"]
    assert rows[0]["valid"] is True and rows[2]["valid"] is True
    assert not rows[0]["reason"].startswith("error") and not rows[2]["reason"].startswith("error")


# ---------------------------------------------------------------------------------------------- report
def _row(family, index, method, valid, success, reason="goal reached", t=None, length=None):
    return {"family": family, "index": index, "method": method, "valid": valid, "success": success,
            "reason": reason, "time_s": t, "iterations": 1, "deadlocks": 0, "subgoals": 0,
            "path_length_rad": length, "min_clearance_m": float("inf"), "order": 0}


def test_summary_counts_invalid_apart_and_rates_over_valid() -> None:
    rows = [_row("f", "1", "full", True, True, t=1.0, length=2.0),
            _row("f", "2", "full", True, True, t=3.0, length=4.0),
            _row("f", "3", "full", True, False, "too many dead-locks (60)"),
            _row("f", "4", "full", False, False, "start in collision (panda_link1 / crate, -12.0 mm)"),
            _row("f", "5", "full", None, False, "error loading the problem: SceneError: x")]
    s = R.summarize(rows)["per_family"]["f"]["full"]
    assert (s["problems"], s["valid"], s["invalid"], s["errors_before_validity"], s["solved"]) == (5, 3, 1, 1, 2)
    assert s["success_rate"] == pytest.approx(2 / 4)
    assert s["time_median_s"] == pytest.approx(2.0) and s["time_p95_s"] == pytest.approx(2.9)
    assert s["path_length_median_rad"] == pytest.approx(3.0)
    assert s["failure_reasons"] == {"too many dead-locks": 1, "error loading the problem: SceneError": 1}
    assert s["invalid_reasons"] == {"start in collision": 1}
    assert R.reason_class("start in collision (a / b, -1.0 mm); goal outside joint limits: j4=0.1 outside [-3, -0.07]; "
                          "j5=9 outside [-1, 1]") == "start in collision; goal outside joint limits"
    text = R.results_csv(rows)
    assert text.splitlines()[0] == ",".join(R.COLUMNS)
    assert text.splitlines()[4].startswith("f,4,full,false,false,")
    json.loads(R.results_jsonl(rows).splitlines()[0])  # inf becomes null: valid JSON


def test_progress_line() -> None:
    buf = io.StringIO()
    p = Progress(4, buf)
    p.update({"valid": True, "success": True})
    p.update({"valid": False, "success": False})
    line = buf.getvalue().splitlines()[-1]
    assert "2/4" in line and "ok 1" in line and "invalid 1" in line and "ETA" in line


# ---------------------------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def local_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("bench-local")
    rc = _bench([BOX, U_TRAP, "--limit", "2", "--methods", ",".join(METHODS), *SAME_EVERYWHERE,
                 "--workers", "2", "--out", str(out)])
    assert rc == 0
    return out, R.read_results_csv(out / "results.csv")


@pytest.mark.slow
def test_four_methods_end_to_end(local_run: tuple[Path, list[dict]]) -> None:
    out, rows = local_run
    assert (out / "results.csv").read_text().splitlines()[0] == ",".join(R.COLUMNS)
    assert [(r["family"], r["index"], r["method"]) for r in rows] == (
        [("box", i, m) for i in ("1", "2") for m in METHODS] + [("scenes", "u_trap", m) for m in METHODS])
    assert all(r["valid"] is True for r in rows)
    assert not [r for r in rows if r["reason"].startswith("error")], rows
    for r in rows:
        assert isinstance(r["success"], bool) and r["reason"]
        if r["success"]:
            assert r["time_s"] > 0 and r["path_length_rad"] > 0 and r["iterations"] >= 1
    by = {(r["index"], r["method"]): r for r in rows}
    assert by[("u_trap", "full")]["success"], by[("u_trap", "full")]  # the paper's U trap: the full method escapes
    assert by[("u_trap", "rrtconnect")]["success"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["families"] == ["box", "scenes"] and summary["methods"] == METHODS
    st = summary["per_family"]["scenes"]["full"]
    assert {"valid", "invalid", "solved", "success_rate", "time_median_s", "time_p95_s", "path_length_median_rad",
            "failure_reasons"} <= set(st)
    assert "| box | rrtconnect |" in (out / "summary.md").read_text()
    peers = summary["meta"]["peers"]  # how the peer ran, to reproduce it
    assert set(peers) == {"rrtconnect"} and peers["rrtconnect"]["motion_resolution_m"] == 0.01
    jl = {(r["index"], r["method"]): r for r in map(json.loads, (out / "results.jsonl").read_text().splitlines())}
    assert jl[("u_trap", "rrtconnect")]["extra"]["motion_bound_m"] == pytest.approx(0.01)
    for png in ("success_rate.png", "time_distribution.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    jsonl = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(jsonl) == len(rows) and all("spec" in r and "extra" in r for r in jsonl)


@pytest.mark.slow
def test_invalid_problems_reported_apart(tmp_path: Path) -> None:
    scene = tmp_path / "colliding.toml"
    scene.write_text(COLLIDING_TOML, encoding="utf-8")
    out = tmp_path / "out"
    assert _bench([str(scene), U_TRAP, "--methods", "apf,rrtconnect", "--time-limit", "3", "--out", str(out)]) == 0
    rows = R.read_results_csv(out / "results.csv")
    bad = [r for r in rows if r["index"] == "colliding"]
    assert [r["method"] for r in bad] == ["apf", "rrtconnect"]
    for r in bad:
        assert r["valid"] is False and r["success"] is False
        assert r["reason"].startswith("start in collision") and r["time_s"] is None
    s = json.loads((out / "summary.json").read_text())["per_family"]["scenes"]["rrtconnect"]
    assert (s["problems"], s["valid"], s["invalid"]) == (2, 1, 1)
    assert s["success_rate"] == (1.0 if s["solved"] else 0.0)  # over the one valid problem only
    assert s["invalid_reasons"] == {"start in collision; goal in collision": 1}  # the crate holds the shoulder
    assert not any("collision" in k for k in s["failure_reasons"])
    assert "invalid (not run, apart from failures): 1 problems" in (out / "summary.md").read_text()


@pytest.mark.slow
def test_dask_cluster_gives_the_same_rows(local_run: tuple[Path, list[dict]], tmp_path: Path) -> None:
    import distributed  # a dependency (dask[distributed]): its absence is a failure
    out = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        rc = _bench([BOX, U_TRAP, "--limit", "2", "--methods", ",".join(METHODS), *SAME_EVERYWHERE,
                     "--cluster", cluster.scheduler_address, "--out", str(out)])
    assert rc == 0
    rows = R.read_results_csv(out / "results.csv")
    assert _keys(rows) == _keys(local_run[1])
    assert json.loads((out / "summary.json").read_text())["meta"]["cluster"] == cluster.scheduler_address


@pytest.mark.slow
def test_floor_and_proximity_microbenchmark(tmp_path: Path) -> None:
    out = tmp_path / "floor"
    assert _bench([U_TRAP, "--methods", "full", "--floor", "--floor-repeats", "2", "--out", str(out)]) == 0
    floor = json.loads((out / "floor.json").read_text())
    (scene,) = floor["scenes"]
    assert scene["name"] == "u_trap" and scene["iterations"] > 0 and scene["iteration_ms_median"] > 0
    assert set(scene["per_iteration_ms_mean"]) == {"proximity", "facet", "qp", "displacement", "graph"}
    bd = scene["breakdown"]
    assert bd["runs"] == 2 and bd["iterations_measured"] > 0
    assert set(bd["part_us_mean"]) == {"proximity", "facet", "qp", "displacement", "other"}
    # with the compiled kernels the facet switch and its QPs run as one call on u_trap's boxes
    assert os.environ.get("WORKBENCH_NO_NUMBA") or bd["part_us_median"]["displacement"] > 0
    fl = scene["floor"]
    assert fl["compute_distances_all_pairs_us_median"] > 0 and fl["qp_direct_us_median"] > 0
    assert fl["qp_qpsolvers_piqp_us_median"] > 0 and fl["qp_solver"] == PlannerParams().qp_solver == "active_set"
    assert fl["floor_us"] == pytest.approx(fl["compute_distances_all_pairs_us_median"] + fl["qp_direct_us_median"])
    assert scene["iteration_over_floor"] == pytest.approx(bd["iteration_us_median"] / fl["floor_us"])
    g1 = scene["graph_level1"]  # the constraints method dead-locks in the U: level 1 is timed there
    assert g1["cells"] == 26 and g1["ms_median"] > 0 and g1["runs"] > 1
    micro = floor["proximity"]
    assert micro["boxes"] == 10 and micro["configurations"] > 50 and micro["active_pairs_us_median"] > 0
    assert micro["target_us"] == 150.0 and isinstance(micro["meets_target"], bool)
    md = (out / "summary.md").read_text()
    assert "Proximity layer micro-benchmark" in md and "| u_trap |" in md


@pytest.mark.slow
def test_the_floor_is_timed_between_the_plans(monkeypatch) -> None:
    """The plans and the floor alternate, so a drift of the machine during a run reaches both sides of the ratio:
    a slice of the floor's configurations after each plan, every configuration timed once (in a row)."""
    from workbench.bench import floor as F

    order: list[str] = []
    plan_once, time_call = F._plan_once, F._time_call

    verified: list[bool] = []

    def counted_plan(*a, **k):
        order.append("plan")
        verified.append(k["verify"])
        return plan_once(*a, **k)

    def counted_time(fn, repeats=F.REPEATS):
        order.append("time")
        return time_call(fn, repeats)

    monkeypatch.setattr(F, "_plan_once", counted_plan)
    monkeypatch.setattr(F, "_time_call", counted_time)
    row = F.scene_floor(U_TRAP, plan_repeats=3, graph=False)
    plans = [k for k, e in enumerate(order) if e == "plan"]
    assert len(plans) == 3 and plans[0] == 0 and row["breakdown"]["runs"] == 3
    assert verified == [True, False, False]  # the first plan's path is the one verified and sampled
    slices = [order[a + 1:b].count("time") for a, b in zip(plans, plans[1:] + [len(order)])]
    n_configs = row["floor"]["configurations"]
    assert all(n >= 2 * (n_configs // 3) for n in slices)  # a third of the configurations after each plan
    assert order.count("time") == 4 * row["floor"]["qp_configurations"] + 2 * (n_configs - row["floor"][
        "qp_configurations"])  # distances and proximity at each; both QPs where there are rows


@pytest.mark.slow
def test_floor_only_with_a_motionbenchmaker_sample(tmp_path: Path) -> None:
    out = tmp_path / "floor_only"
    assert _bench([U_TRAP, BOX, "--floor-only", "--floor-sample", "1", "--floor-repeats", "1", "--time-limit", "5",
                   "--out", str(out)]) == 0
    floor = json.loads((out / "floor.json").read_text())
    assert [s["name"] for s in floor["scenes"]] == ["u_trap", "box/1"]
    assert (out / "floor.md").exists() and not (out / "results.csv").exists()


def test_peer_motion_check_step_keeps_every_point_within_a_centimetre(panda) -> None:
    """The check step of the sampling-based peers (1 cm / ||r|| in joint space): no vertex of any robot
    geometry moves more than 1 cm between two checks, at random configurations and directions."""
    import pinocchio as pin

    from workbench.bench.rrtconnect import motion_reach, verifier_check_step_rad
    from workbench.collision.world import World

    world = World(panda, ())
    step = verifier_check_step_rad(world)
    assert 0.002 < step < 0.01  # the Panda: about 5 mrad
    assert np.all(motion_reach(world) > 0)
    verts = [(k, np.asarray(g.geometry.points())) for k, g in enumerate(world.robot_geometry_model.geometryObjects)
             if g.parentJoint > 0 and hasattr(g.geometry, "points")]
    assert verts
    rng = np.random.default_rng(0)
    data = world.model.createData()
    gd = pin.GeometryData(world.robot_geometry_model)
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        d = rng.normal(size=7)
        d *= step / np.linalg.norm(d)
        pts = []
        for qq in (q, q + d):
            pin.forwardKinematics(world.model, data, qq)
            pin.updateGeometryPlacements(world.model, data, world.robot_geometry_model, gd)
            pts.append(np.vstack([v @ gd.oMg[k].rotation.T + gd.oMg[k].translation for k, v in verts]))
        worst = max(worst, float(np.linalg.norm(pts[1] - pts[0], axis=1).max()))
    assert worst <= 0.01, worst
    assert worst > 0.002  # not absurdly conservative


@pytest.mark.slow
def test_pyroboplan_peer_through_the_harness(tmp_path: Path) -> None:
    from workbench.bench.pyroboplan_peer import available

    # scripts/setup.sh installs the peer (CI runs it), so a missing peer is a failure, not a skip.
    assert available(), "pyroboplan not installed: bash scripts/setup.sh (pip install --no-deps pyroboplan==1.3.1)"
    out = tmp_path / "pyroboplan"
    assert _bench([U_TRAP, "--methods", "pyroboplan_rrtconnect,rrtconnect_coarse", "--time-limit", "10",
                   "--out", str(out)]) == 0
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert [r["method"] for r in rows] == ["pyroboplan_rrtconnect", "rrtconnect_coarse"]
    assert not [r for r in rows if r["reason"].startswith("error")], rows
    peers = json.loads((out / "summary.json").read_text())["meta"]["peers"]
    assert peers["pyroboplan_rrtconnect"]["installed"] is True and peers["pyroboplan_rrtconnect"]["shortcut"] is False
    assert peers["rrtconnect_coarse"]["motion_resolution_fraction"] == 0.001

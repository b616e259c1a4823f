"""Property-based: malformed and hostile scene, MotionBenchMaker and MoveIt inputs always give a typed error with
a one-line message naming the file (never another exception), and the command line exits 2 with no output file."""

import json
import re
import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from workbench.errors import WorkbenchError
from workbench.problem import load_problem

from conftest import DATA, SCENES

pytestmark = pytest.mark.slow

COUNTS = {"toml": 0, "json": 0, "yaml": 0}
TOML_TEXT = (SCENES / "u_trap.toml").read_text()
MBM = json.loads((DATA / "mbm" / "box.json").read_text())
MBM_ONE = {"robot": MBM["robot"], "joints": MBM["joints"], "problems": {"box": [MBM["problems"]["box"][0]]}}
YAML_SCENE = (DATA / "mbm" / "moveit" / "box_scene0001.yaml").read_text()
YAML_REQUEST = (DATA / "mbm" / "moveit" / "box_request0001.yaml").read_text()

HOSTILE_VALUES = ["nan", "inf", "-inf", "1e308", "-1e308", "-1.0", "0", '"text"', "[]", "[1, 2]", "{}", "true",
                  '"../../../../etc/passwd"', "99999999999999999999", '"' + "x" * 200 + '"']
HOSTILE_JSON = [float("nan"), float("inf"), -1.0, 0, "text", [], [1, 2], {}, True, None, 1e308, -1e308,
                "../../etc/passwd", 10**20, [[1, 2, 3]] * 3]


def _expect_clean_failure(path: Path, spec: str) -> None:
    try:
        problem = load_problem(spec)
    except WorkbenchError as exc:
        message = str(exc)
        assert "\n" not in message and str(path.parent) in message, message
        return
    # Some mutations leave a loadable problem: it must then be a coherent one.
    assert problem.scene is not None
    for check in (problem.start, problem.goal):
        assert check.valid or check.reason()
        assert check.q is None or all(math.isfinite(v) for v in check.q)


def _mutate_lines(lines: list[str], data) -> list[str]:
    ops = data.draw(st.lists(st.sampled_from(["drop", "value", "dup", "junk", "truncate", "key"]), min_size=1,
                             max_size=4))
    for op in ops:
        if not lines:
            break
        i = data.draw(st.integers(0, len(lines) - 1))
        if op == "drop":
            del lines[i]
        elif op == "value" and "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {data.draw(st.sampled_from(HOSTILE_VALUES))}"
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "junk":
            lines.insert(i, data.draw(st.text(max_size=30)))
        elif op == "truncate":
            lines[i] = lines[i][: data.draw(st.integers(0, max(0, len(lines[i]) - 1)))]
        elif op == "key":
            lines.insert(i, f"{data.draw(st.from_regex(r'[a-z_]{1,12}', fullmatch=True))} = 1")
    return lines


def test_mutated_toml_scenes(tmp_path_factory):
    @settings(max_examples=500, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.data())
    def case(data):
        path = tmp_path_factory.mktemp("toml") / "scene.toml"
        path.write_text("\n".join(_mutate_lines(TOML_TEXT.splitlines(), data)), encoding="utf-8")
        _expect_clean_failure(path, str(path))
        COUNTS["toml"] += 1

    before = COUNTS["toml"]
    case()
    assert COUNTS["toml"] - before >= 450, COUNTS  # the generated inputs were all tried


def _mutate_json(obj, data, depth=0):
    if isinstance(obj, dict) and obj:
        key = data.draw(st.sampled_from(sorted(obj)))
        choice = data.draw(st.sampled_from(["replace", "delete", "recurse", "extra"]))
        out = dict(obj)
        if choice == "replace":
            out[key] = data.draw(st.sampled_from(HOSTILE_JSON))
        elif choice == "delete":
            del out[key]
        elif choice == "extra":
            out["unexpected_" + key] = 1
        else:
            out[key] = _mutate_json(obj[key], data, depth + 1)
        return out
    if isinstance(obj, list) and obj:
        i = data.draw(st.integers(0, len(obj) - 1))
        out = list(obj)
        choice = data.draw(st.sampled_from(["replace", "delete", "recurse", "many"]))
        if choice == "replace":
            out[i] = data.draw(st.sampled_from(HOSTILE_JSON))
        elif choice == "delete":
            del out[i]
        elif choice == "many":
            out = out * 50
        else:
            out[i] = _mutate_json(obj[i], data, depth + 1)
        return out
    return data.draw(st.sampled_from(HOSTILE_JSON))


def test_mutated_motionbenchmaker_json(tmp_path_factory):
    @settings(max_examples=400, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.data())
    def case(data):
        path = tmp_path_factory.mktemp("json") / "fam.json"
        doc = MBM_ONE
        for _ in range(data.draw(st.integers(1, 3))):
            doc = _mutate_json(doc, data)
        path.write_text(json.dumps(doc, allow_nan=True), encoding="utf-8")
        _expect_clean_failure(path, f"{path}#box/1")
        COUNTS["json"] += 1

    before = COUNTS["json"]
    case()
    assert COUNTS["json"] - before >= 360, COUNTS  # the generated inputs were all tried


def test_mutated_moveit_yaml(tmp_path_factory):
    @settings(max_examples=200, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.data())
    def case(data):
        folder = tmp_path_factory.mktemp("yaml")
        which = data.draw(st.sampled_from(["scene", "request"]))
        scene, request = YAML_SCENE, YAML_REQUEST
        if which == "scene":
            scene = "\n".join(_mutate_lines(scene.splitlines(), data))
        else:
            request = "\n".join(_mutate_lines(request.splitlines(), data))
        (folder / "p_scene0001.yaml").write_text(scene, encoding="utf-8")
        (folder / "p_request0001.yaml").write_text(request, encoding="utf-8")
        _expect_clean_failure(folder / "p_scene0001.yaml", str(folder / "p_scene0001.yaml"))
        COUNTS["yaml"] += 1

    before = COUNTS["yaml"]
    case()
    assert COUNTS["yaml"] - before >= 180, COUNTS  # the generated inputs were all tried


def test_hundred_megabyte_file_is_refused_before_parsing(tmp_path):
    path = tmp_path / "huge.toml"
    with open(path, "wb") as f:
        f.truncate(100 * 1024 * 1024)
    with pytest.raises(WorkbenchError, match="too large"):
        load_problem(path)


def test_cli_exits_2_without_partial_output(tmp_path):
    path = tmp_path / "broken.toml"
    broken = re.sub(r"size = \[([0-9.]+), ([0-9.]+),", r"size = [\1, nan,", TOML_TEXT, count=1)
    assert broken != TOML_TEXT  # the first obstacle's size really has a NaN now
    path.write_text(broken)
    out = tmp_path / "out.json"
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "plan", str(path), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and not out.exists()
    assert "obstacles[0].size[1]" in proc.stderr and "nan" in proc.stderr

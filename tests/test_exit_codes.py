"""One meaning per exit status across every command (README, "The command line"):
0 ok, 1 invalid problem (start or goal), 2 bad input, 3 planning failed or trajectory rejected."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, SCENES, colliding_start_toml
from workbench.cli import main
from workbench.errors import (EXIT_BAD_INPUT, EXIT_CODES, EXIT_FAILED, EXIT_INVALID_PROBLEM, EXIT_OK,
                              EXIT_INTERRUPTED)

U_TRAP = str(SCENES / "u_trap.toml")


def test_the_codes_are_the_documented_ones() -> None:
    assert (EXIT_OK, EXIT_INVALID_PROBLEM, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED) == (0, 1, 2, 3, 130)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for code, meaning in EXIT_CODES.items():
        assert f"| {code} | {meaning} |" in readme  # the README's table says the same


@pytest.fixture()
def colliding(tmp_path: Path) -> str:
    path = tmp_path / "crate.toml"
    path.write_text(colliding_start_toml())
    return str(path)


@pytest.fixture()
def malformed(tmp_path: Path) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(colliding_start_toml().replace("size = [0.3, 0.3, 0.2]", "size = [0.3, -0.3, 0.2]"))
    return str(path)


def _one_error_line(err: str, command: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"workbench {command}: error: ")
    return lines[0]


def test_check(capsys, colliding, malformed) -> None:
    assert main(["check", U_TRAP]) == EXIT_OK
    assert main(["check", colliding]) == EXIT_INVALID_PROBLEM
    capsys.readouterr()
    assert main(["check", malformed]) == EXIT_BAD_INPUT
    line = _one_error_line(capsys.readouterr().err, "check")
    assert f"{malformed}: obstacles[0].size[1]: must be positive (got -0.3); obstacles[0] is \"crate\"" in line


def test_plan(capsys, colliding, malformed, tmp_path) -> None:
    out = tmp_path / "out.json"
    assert main(["plan", U_TRAP, "--out", str(out)]) == EXIT_OK and out.exists()
    out.unlink()
    capsys.readouterr()
    # The same invalid problem as check: the same status, one line, nothing written.
    assert main(["plan", colliding, "--out", str(out)]) == EXIT_INVALID_PROBLEM and not out.exists()
    assert "start in collision" in _one_error_line(capsys.readouterr().err, "plan")
    assert main(["plan", malformed, "--out", str(out)]) == EXIT_BAD_INPUT and not out.exists()
    _one_error_line(capsys.readouterr().err, "plan")
    assert main(["plan", U_TRAP, "--set", "d_s=0.5", "--out", str(out)]) == EXIT_BAD_INPUT and not out.exists()
    _one_error_line(capsys.readouterr().err, "plan")
    # A valid problem the method cannot solve: planning failure, nothing written.
    assert main(["plan", U_TRAP, "--method", "constraints", "--out", str(out)]) == EXIT_FAILED
    assert not out.exists()
    text = capsys.readouterr().out
    assert "FAILURE (dead-lock (" in text
    assert "dead-locks 0" not in text and "dead-locks 1," in text  # the terminal dead-lock is counted


def test_plan_json_counts_the_terminal_deadlock(capsys) -> None:
    assert main(["plan", U_TRAP, "--method", "constraints", "--json"]) == EXIT_FAILED
    out = json.loads(capsys.readouterr().out)
    assert out["reason"].startswith("dead-lock (") and out["deadlocks"] >= 1


def test_verify(capsys, tmp_path) -> None:
    out = tmp_path / "u.json"
    assert main(["plan", U_TRAP, "--out", str(out)]) == EXIT_OK
    assert main(["verify", str(out)]) == EXIT_OK
    doc = json.loads(out.read_text())
    q = doc["joint_trajectory"]["points"][0]["positions"]
    doc["joint_trajectory"]["points"][5]["positions"] = [q[0] + 9.0] + q[1:]  # far outside joint 1's limits
    rejected = tmp_path / "rejected.json"
    rejected.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["verify", str(rejected)]) == EXIT_FAILED
    assert "FAILED" in capsys.readouterr().out
    for text in ("{\"format\": \"other\"}", "not json", "[]"):
        bad = tmp_path / "bad.json"
        bad.write_text(text)
        assert main(["verify", str(bad)]) == EXIT_BAD_INPUT
        assert str(bad) in _one_error_line(capsys.readouterr().err, "verify")
    assert main(["verify", str(tmp_path / "missing.json")]) == EXIT_BAD_INPUT
    _one_error_line(capsys.readouterr().err, "verify")
    assert main(["verify", str(out), "--resolution", "-1"]) == EXIT_BAD_INPUT
    assert "--resolution" in _one_error_line(capsys.readouterr().err, "verify")


def test_bench(capsys, tmp_path, colliding) -> None:
    # Completed runs exit 0 whatever the success rate; an invalid problem is reported, not a failure.
    out = tmp_path / "bench"
    assert main(["bench", U_TRAP, colliding, "--methods", "constraints", "--out", str(out), "--no-progress",
                 "--no-plots", "--time-limit", "5"]) == EXIT_OK
    summary = json.loads((out / "summary.json").read_text())
    overall = summary["overall"]["constraints"]
    assert overall["invalid"] == 1 and overall["solved"] == 0
    capsys.readouterr()
    assert main(["bench", U_TRAP, "--methods", "nope", "--out", str(out)]) == EXIT_BAD_INPUT
    _one_error_line(capsys.readouterr().err, "bench")


def test_serve_bad_input(tmp_path) -> None:
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "serve", "--scene", str(tmp_path / "none.toml"),
                           "--port", "0"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == EXIT_BAD_INPUT
    assert "file does not exist" in _one_error_line(proc.stderr, "serve")


@pytest.mark.parametrize("argv", [["plan"], ["check", U_TRAP, "--nope"], ["frobnicate"], ["serve", "--port", "x"],
                                  ["verify"], ["bench", U_TRAP, "--workers", "many"]])
def test_usage_errors_are_bad_input(argv) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == EXIT_BAD_INPUT


def test_broken_pipe_is_not_a_traceback() -> None:
    proc = subprocess.run(f"{sys.executable} -m workbench.cli check {U_TRAP} | head -c 1", shell=True,
                          capture_output=True, text=True, timeout=120)
    assert proc.stdout == "p" and "Traceback" not in proc.stderr


def _readme_examples() -> list[tuple[str, int]]:
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## The command line"):text.index("## Methods")]
    block = section[section.index("Examples"):]
    block = block[block.index("```bash") + 7:block.index("```", block.index("```bash") + 7)]
    out = []
    for line in block.strip().splitlines():
        m = re.match(r"\.venv/bin/workbench (.*?)\s+# (.+); exit (\d+)$", line)
        assert m, f"README example without '# what it shows; exit N': {line}"
        out.append((m.group(1), int(m.group(3))))
    return out


@pytest.mark.slow
def test_readme_examples_end_as_they_say(tmp_path) -> None:
    import shlex

    examples = _readme_examples()
    assert len(examples) >= 5
    for command, status in examples:  # in order: verify reads what plan --out wrote
        argv = [a.replace("exports/", f"{tmp_path}/") for a in shlex.split(command)]  # not into the checkout
        proc = subprocess.run([sys.executable, "-m", "workbench.cli", *argv], cwd=ROOT, capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == status, f"{command}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"

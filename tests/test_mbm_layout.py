"""MotionBenchMaker's MoveIt layout as it ships: family folders of sceneNNNN.yaml + requestNNNN.yaml, folders of
families, and the problems.tar.bz2 archive; written here from problems of the shared set."""

from __future__ import annotations

import shutil
import tarfile
from pathlib import Path

import numpy as np
import pytest

from workbench.bench.runner import expand_problems
from workbench.cli import main
from workbench.errors import SceneError
from workbench.problem import load_problem
from workbench.scene import mbm_layout

DATA = Path(__file__).resolve().parent / "data" / "mbm"


def _family(root: Path, name: str = "box_panda", indices=(1, 2)) -> Path:
    """A family folder in MotionBenchMaker's layout, from the shared box problems (box_scene000N.yaml)."""
    folder = root / name
    folder.mkdir(parents=True)
    for i in indices:
        shutil.copy(DATA / "moveit" / f"box_scene{i:04d}.yaml", folder / f"scene{i:04d}.yaml")
        shutil.copy(DATA / "moveit" / f"box_request{i:04d}.yaml", folder / f"request{i:04d}.yaml")
    return folder


def _archive(tmp_path: Path) -> Path:
    _family(tmp_path / "src" / "problems")
    archive = tmp_path / "problems.tar.bz2"
    with tarfile.open(archive, "w:bz2") as tar:
        tar.add(tmp_path / "src" / "problems", arcname="problems")
    return archive


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("WORKBENCH_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.mark.parametrize("name, other", [("scene0007.yaml", "request0007.yaml"), ("request12.yml", "scene12.yml"),
                                         ("box_scene0001.yaml", "box_request0001.yaml"),
                                         ("cage_request3.yaml", "cage_scene3.yaml"),
                                         ("my_scene.yaml", "my_request.yaml")])
def test_counterpart_names(name: str, other: str) -> None:
    assert mbm_layout.counterpart(Path("/x") / name) == Path("/x") / other


def test_scene_file_of_the_layout_finds_its_request(tmp_path: Path) -> None:
    folder = _family(tmp_path)
    a = load_problem(folder / "scene0002.yaml")
    b = load_problem(folder / "request0002.yaml")
    c = load_problem(f"{DATA / 'box.json'}#box/2")  # the same problem of the shared set
    for p in (a, b):
        assert np.allclose(p.q_start, c.q_start) and np.allclose(p.q_goal, c.q_goal)
        assert sorted(o.name for o in p.scene.obstacles) == sorted(o.name for o in c.scene.obstacles)


def test_folder_hash_index_is_one_problem(tmp_path: Path) -> None:
    folder = _family(tmp_path)
    p = load_problem(f"{folder}#2")
    assert p.scene.name == "box_panda#2" and p.scene.source == f"{folder}#2"
    assert np.allclose(p.q_goal, load_problem(folder / "scene0002.yaml").q_goal)
    assert np.allclose(load_problem(f"{folder}#0001").q_goal, load_problem(folder / "scene0001.yaml").q_goal)


def test_a_family_folder_and_a_folder_of_families_are_problem_sets(tmp_path: Path) -> None:
    root = tmp_path / "problems"
    folder = _family(root)
    _family(root, "other_panda", indices=(2,))
    refs = expand_problems([str(folder)])
    assert [(r.family, r.index) for r in refs] == [("box_panda", "1"), ("box_panda", "2")]
    refs = expand_problems([str(root)], families=["other_panda"])
    assert [(r.family, r.index) for r in refs] == [("other_panda", "2")]
    assert load_problem(refs[0].spec).scene.name == "other_panda#2"
    (one,) = expand_problems([f"{folder}#2"])
    assert one.family == "box_panda" and load_problem(one.spec).scene.name == "box_panda#2"


def test_the_archive_is_a_problem_set(tmp_path: Path, cache: Path) -> None:
    archive = _archive(tmp_path)
    refs = expand_problems([str(archive)])
    assert [(r.family, r.index) for r in refs] == [("box_panda", "1"), ("box_panda", "2")]
    p = load_problem(f"{archive}#box_panda/2")
    assert np.allclose(p.q_goal, load_problem(f"{DATA / 'box.json'}#box/2").q_goal)
    assert len(list((cache / "problems").iterdir())) == 1  # unpacked once, keyed by content (the robot caches beside)


def test_unpack_command_writes_the_families(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    archive = _archive(tmp_path)
    out = tmp_path / "unpacked"
    assert main(["unpack", str(archive), "--out", str(out)]) == 0
    assert "box_panda: 2 problems" in capsys.readouterr().out
    assert sorted(p.name for p in (out / "problems" / "box_panda").iterdir()) == [
        "request0001.yaml", "request0002.yaml", "scene0001.yaml", "scene0002.yaml"]
    assert main(["check", f"{out / 'problems' / 'box_panda'}#1"]) == 0
    # a second unpack into the same folder is refused and changes nothing
    assert main(["unpack", str(archive), "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err


def test_not_an_archive_is_one_line_and_nothing_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "problems.tar.bz2"
    bad.write_bytes(b"not a tar file at all")
    out = tmp_path / "out"
    assert main(["unpack", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not a readable problem archive" in err and str(bad) in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["problems.tar.bz2"]


@pytest.mark.parametrize("case, message", [
    ("missing_request", "the MotionPlanRequest of this problem is missing"),
    ("no_index", "has no problem 9"),
    ("bad_index", "INDEX must be the problem's number"),
    ("empty", "holds no MoveIt problem"),
    ("no_fragment", "pick one problem with #INDEX"),
])
def test_layout_errors_name_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str,
                                     message: str) -> None:
    folder = _family(tmp_path)
    spec = f"{folder}#1"
    if case == "missing_request":
        (folder / "request0002.yaml").unlink()
    elif case == "no_index":
        spec = f"{folder}#9"
    elif case == "bad_index":
        spec = f"{folder}#one"
    elif case == "empty":
        spec = f"{tmp_path / 'nothing'}#1"
        (tmp_path / "nothing").mkdir()
    elif case == "no_fragment":
        spec = str(folder)
    assert main(["check", spec]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    with pytest.raises(SceneError):
        load_problem(spec)


def test_an_archive_with_its_pairs_at_the_top_is_one_family_named_after_it(tmp_path: Path, cache: Path,
                                                                            capsys: pytest.CaptureFixture[str]) -> None:
    folder = _family(tmp_path / "src")
    archive = tmp_path / "boxes.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        for f in sorted(folder.iterdir()):
            tar.add(f, arcname=f.name)
    refs = expand_problems([str(archive)])
    assert [(r.family, r.index) for r in refs] == [("boxes", "1"), ("boxes", "2")]
    (one,) = expand_problems([f"{archive}#2"])  # ARCHIVE#INDEX: its one family
    assert one.family == "boxes" and load_problem(one.spec).scene.name == "boxes#2"
    out = tmp_path / "unpacked"
    assert main(["unpack", str(archive), "--out", str(out)]) == 0
    assert "unpacked: 2 problems" in capsys.readouterr().out
    assert oct((out).stat().st_mode & 0o777) != oct(0o700)


def test_unpack_onto_a_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    archive = _archive(tmp_path)
    target = tmp_path / "a_file"
    target.write_text("x")
    assert main(["unpack", str(archive), "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip()
    assert "exists and is not a folder" in err and str(target) in err and len(err.splitlines()) == 1


def test_two_files_of_one_number_name_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = _family(tmp_path)
    shutil.copy(folder / "scene0001.yaml", folder / "scene1.yaml")
    assert main(["check", f"{folder}#1"]) == 2
    err = capsys.readouterr().err
    assert "scene1.yaml" in err and "same number as scene0001.yaml" in err

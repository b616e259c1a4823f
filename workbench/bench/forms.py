"""The forms a benchmark runs each problem in (``--forms``): ``primitive``, the problem as given, and ``cloud``,
its obstacles' surfaces sampled into one point cloud (``workbench.scene.cloud_form``).

The clouds are written once per problem, before the tasks, into OUT/clouds/<family>-<index>.npy; the tasks name
the file and every worker models it the same way (with ``--cluster``, OUT must be on the file system the workers
share, as the problem files are). A problem's sampling seed derives from ``--seed``, as its RRTConnect seed does.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import IO, Any, Sequence

from workbench.bench.runner import ProblemRef, task_seed
from workbench.errors import WorkbenchError
from workbench.scene.cloud_form import CloudForm

CLOUDS_DIR = "clouds"


def cloud_file_name(ref: ProblemRef, taken: set[str]) -> str:
    """``<family>-<index>.npy``, made safe as a file name and unique among ``taken`` (which it joins)."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{ref.family}-{ref.index}").strip("._") or "problem"
    name, k = f"{stem}.npy", 1
    while name in taken:
        k += 1
        name = f"{stem}-{k}.npy"
    taken.add(name)
    return name


def write_clouds(refs: Sequence[ProblemRef], folder: Path, *, density_per_m2: float, resolution_m: float,
                 seed: int = 1, robot_files: Any = None, log: IO[str] | None = None) -> dict[str, CloudForm]:
    """Each problem's cloud form into ``folder``: {spec: CloudForm}. A problem that does not load or has nothing
    to sample gets a CloudForm with the reason (its cloud-form rows say it), not an error of the run."""
    from workbench.problem import load_scene
    from workbench.scene.cloud_form import write_cloud

    clouds: dict[str, CloudForm] = {}
    taken: set[str] = set()
    for ref in refs:
        path = Path(folder) / cloud_file_name(ref, taken)
        try:
            scene = load_scene(ref.spec, robot_files=robot_files)
            clouds[ref.spec] = write_cloud(scene, density_per_m2=density_per_m2, resolution_m=resolution_m,
                                           cloud_path=path, seed=task_seed(seed, ref.family, ref.index))
        except Exception as exc:  # noqa: BLE001  (one problem's failure is its rows' reason, as in run_task)
            first = (str(exc).strip().splitlines() or [""])[0]
            if not (isinstance(exc, WorkbenchError) and first):
                text = f"{type(exc).__name__}: {first}" if first else type(exc).__name__
            else:
                text = first
            clouds[ref.spec] = CloudForm("", resolution_m, density_per_m2, 0, error=text)
            if log is not None:
                print(f"workbench bench: no cloud form of {ref.family}/{ref.index}: {text}", file=log, flush=True)
    return clouds

"""`workbench cloud PROBLEM --out DIR`: the cloud form of a problem, its obstacles' surfaces sampled into one point
cloud (``workbench.scene.cloud_form``), as DIR/cloud.npy and DIR/scene.toml (`workbench check DIR/scene.toml`).

DIR is written whole or not at all (an existing, non-empty DIR is refused). The robot, payload, start, goal and
parameters are the problem's; its obstacles become one point-cloud obstacle at the identity pose.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from workbench.commands import _robot_files
from workbench.errors import EXIT_OK

if TYPE_CHECKING:
    from workbench.scene.model import Scene

CLOUD_FILE = "cloud.npy"
SCENE_FILE = "scene.toml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from workbench.scene.model import DEFAULT_CLOUD_RESOLUTION_M

    parser.add_argument("problem", metavar="PROBLEM",
                        help="a scene file (.toml, MoveIt scene .yaml) or PATH#FAMILY/INDEX of a MotionBenchMaker "
                             ".json file")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to create (must not hold files)")
    parser.add_argument("--density", type=float, default=None, metavar="PER_M2",
                        help="samples per m^2 of obstacle surface (default 40000: 5 mm spacing, half the voxel edge)")
    parser.add_argument("--resolution", type=float, default=DEFAULT_CLOUD_RESOLUTION_M, metavar="M",
                        help=f"voxel edge of the cloud's collision model, m (default {DEFAULT_CLOUD_RESOLUTION_M:g})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampling (default 0)")
    _robot_files.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from workbench.problem import load_scene
    from workbench.scene.cloud_form import DEFAULT_CLOUD_DENSITY_PER_M2, check_density, check_resolution

    density = check_density(DEFAULT_CLOUD_DENSITY_PER_M2 if args.density is None else args.density, "--density")
    resolution = check_resolution(args.resolution, "--resolution")
    out = Path(args.out)
    _require_empty(out)
    scene = load_scene(args.problem, robot_files=_robot_files.from_args(args))
    _require_expressible(scene, str(args.problem))
    points, area_m2 = write_cloud_folder(scene, out, density_per_m2=density, resolution_m=resolution, seed=args.seed)
    print(f"{out / CLOUD_FILE}  {points:,} points: {area_m2:.3f} m^2 of surface of {len(scene.obstacles)} "
          f"obstacle(s) at {density:g} per m^2 (mean spacing {1e3 / density ** 0.5:.1f} mm), seed {args.seed}")
    print(f"{out / SCENE_FILE}  the cloud form of {scene.name}: one point-cloud obstacle, voxel edge {resolution:g} m")
    if density * resolution ** 2 < 1.0:  # fewer samples than one a voxel face (workbench.scene.cloud_form)
        print(f"note: the mean spacing {1e3 / density ** 0.5:.1f} mm exceeds the voxel edge {resolution * 1e3:g} mm: "
              f"the modelled surface has holes (at {4.0 / resolution ** 2:g} per m^2, 4 samples a voxel face, about "
              "2 % of it stays empty)")
    return EXIT_OK


def _require_empty(out: Path) -> None:
    from workbench.errors import SceneError

    if out.exists() and not out.is_dir():
        raise SceneError(out, "", "exists and is not a folder")
    if out.exists() and any(out.iterdir()):
        raise SceneError(out, "", "the output folder exists and is not empty")


def _require_expressible(scene: Scene, spec: str) -> None:
    """What a scene file cannot say: a MoveIt problem's arm of any robot (its group, locked joints and collision
    matrix), a payload mesh outside assets/."""
    from workbench.errors import SceneError
    from workbench.paths import ASSETS_DIR

    r = scene.robot
    if r.arm_joints is not None or r.joint_values or r.collision_matrix or r.package_dirs:
        raise SceneError(spec, "", f"the cloud form of a MoveIt problem of {r.name!r} cannot be written as a scene "
                         "file (its group, locked joints and collision matrix have no .toml form); "
                         "`workbench bench --forms cloud` runs it")
    p = scene.payload
    if p is not None and p.shape.kind == "mesh" and not Path(str(p.shape.mesh)).resolve().is_relative_to(
            ASSETS_DIR.resolve()):
        raise SceneError(spec, "payload.mesh", "a payload mesh outside assets/ cannot be named from another folder",
                         p.shape.mesh)


def write_cloud_folder(scene: Scene, out: Path, *, density_per_m2: float, resolution_m: float,
                       seed: int = 0) -> tuple[int, float]:
    """DIR/cloud.npy and DIR/scene.toml, written into a temporary folder next to ``out`` and renamed (whole or
    not at all); the scene file is read back before. Returns (points, sampled area m^2)."""
    from workbench.atomic import folder_atomic, write_atomic
    from workbench.paths import ASSETS_DIR
    from workbench.scene.cloud_form import total_area_m2, with_cloud, write_cloud
    from workbench.scene.toml_format import dump_scene_toml, load_scene_toml

    with folder_atomic(out) as tmp:
        cloud = write_cloud(scene, density_per_m2=density_per_m2, resolution_m=resolution_m,
                            cloud_path=tmp / CLOUD_FILE, seed=seed)
        write_atomic(tmp / SCENE_FILE, dump_scene_toml(with_cloud(scene, cloud), base_dir=tmp))
        load_scene_toml(tmp / SCENE_FILE, assets_root=ASSETS_DIR)  # what `workbench check DIR/scene.toml` reads
    return cloud.points, total_area_m2(scene.obstacles)

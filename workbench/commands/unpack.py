"""`workbench unpack ARCHIVE --out DIR`: write the MoveIt problems of a MotionBenchMaker archive
(``problems.tar.bz2``) into DIR, one folder per family, and list them.

The folder is written whole or not at all (an existing, non-empty DIR is refused). Each family folder is then a
problem set (`workbench bench DIR/box_panda`, `workbench check DIR/box_panda#7`); the archive itself can also be
given directly, as ARCHIVE#FAMILY/INDEX."""

from __future__ import annotations

import argparse
from pathlib import Path

from workbench.errors import EXIT_OK


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("archive", help="a MotionBenchMaker problem archive (.tar.bz2, .tar.gz, .tgz, .tar)")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to create (must not hold files)")


def run(args: argparse.Namespace) -> int:
    from workbench.errors import SceneError
    from workbench.scene import mbm_layout

    archive = Path(args.archive)
    if not archive.is_file():
        raise SceneError(archive, "", "file does not exist")
    if not mbm_layout.is_archive(archive):
        raise SceneError(archive, "", f"not a problem archive (expected {', '.join(mbm_layout.ARCHIVE_SUFFIXES)})")
    out = Path(args.out)
    mbm_layout.unpack(archive, out)
    for name, pairs in mbm_layout.families(out).items():
        folder = pairs[0].scene.parent
        print(f"{folder}: {len(pairs)} problems ({name}#{pairs[0].index} ... {name}#{pairs[-1].index})")
    return EXIT_OK

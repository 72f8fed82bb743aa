"""``delta-pin urdf``: the URDFs generated from the parameters, written or checked."""

from __future__ import annotations

import argparse
import sys

from .command import Command
from .options import folder


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="urdf", help="folder of the URDF files")
    p.add_argument("--check", action="store_true",
                   help="exit 1 when the files differ from the generator's output")


def _run(args: argparse.Namespace) -> int:
    from ..robot.urdf_writer import stale_urdfs, write_urdfs

    folder("--out", args.out)
    if args.check:
        stale = stale_urdfs(args.out)
        for path in stale:
            print(f"{path} differs from the generator's output", file=sys.stderr)
        return 1 if stale else 0
    for path in write_urdfs(args.out):
        print(f"wrote {path}")
    return 0


COMMAND = Command(
    "urdf", "write (or check) the URDFs generated from the parameters",
    "Write urdf/delta.urdf and urdf/delta_lumped.urdf from the Table II parameters, or with "
    "--check report stale files.", _arguments, _run)

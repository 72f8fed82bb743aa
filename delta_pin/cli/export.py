"""``delta-pin export``: a controller as C99 for a robot's own loop, with a replay tool."""

from __future__ import annotations

import argparse

from .command import Command
from .options import folder


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", required=True, metavar="LABEL",
                   help="the controller: a label of the study, or without --config one of "
                        "the named controllers (virtual_sensor, pd_only, ...)")
    p.add_argument("--config", help="the study whose gains and sample period to export "
                                    "(default: the paper's scenario)")
    p.add_argument("--out", default="out/export", help="the folder to write into")


def _run(args: argparse.Namespace) -> int:
    from ..export import export_study_controller
    from ..study import load_config

    config = load_config(args.config) if args.config else None
    done = export_study_controller(args.controller, folder("--out", args.out), config)
    print(f"wrote {len(done.files)} files to {args.out}: {done.name}.h/.c (the controller "
          f"and its parameters), dp_controllers.h/.c, replay.c, Makefile")
    print(f"build and run: make -C {args.out} && {args.out}/replay IN.csv OUT.csv")
    return 0


COMMAND = Command(
    "export", "a controller as C99 for a robot's own loop",
    "Write a controller (its gains and sample period from a study, or the paper's) as C99: "
    "<label>.h/.c with its parameters and _init, _reset and _step functions, the "
    "controllers' source dp_controllers.h/.c (the same the compiled loop runs), replay.c "
    "(IN.csv of measured angles and references in, OUT.csv of torques out) and a Makefile "
    "whose default target builds replay. No allocation after init, no global state, only "
    "<math.h>.", _arguments, _run)

"""``delta-pin model-check``: the model against independent formulas and identities."""

from __future__ import annotations

import argparse
import sys

from .command import Command
from .options import NATURAL_INT, POSITIVE_INT, folder


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--samples", "-n", type=POSITIVE_INT, default=1000,
                   help="number of random states")
    p.add_argument("--seed", type=NATURAL_INT, default=0, help="random seed")
    p.add_argument("--out", default="out/model-check", help="output folder")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")


def _run(args: argparse.Namespace) -> int:
    from ..reports.robot_figures import write_model_figures
    from ..robot.model import DeltaModel
    from ..robot.model_check import run_model_check, write_model_check
    from ..robot.urdf_writer import urdf_text

    out = folder("--out", args.out)
    report = run_model_check(args.samples, args.seed)
    print(report.to_markdown())
    for path in write_model_check(report, out):
        print(f"wrote {path}")
    if not args.no_plots:
        for path in write_model_figures(DeltaModel.from_parameters(), urdf_text(), out):
            print(f"wrote {path}")
    if not report.passed:
        names = ", ".join(c.name for c in report.failures())
        print(f"FAILED checks: {names}", file=sys.stderr)
        return 1
    print("all required checks passed")
    return 0


COMMAND = Command(
    "model-check", "check the Pinocchio model against independent formulas and identities",
    "Check the reduced Pinocchio dynamics against the paper's closed-form model, "
    "pin.constraintDynamics and physical identities over random reachable states; exit 1 on "
    "failure.", _arguments, _run)

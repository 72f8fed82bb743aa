"""``delta-pin bench``: speed side by side, and work-precision diagrams."""

from __future__ import annotations

import argparse

from ..exceptions import ParameterError
from .command import Command
from .options import POSITIVE_INT


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", help="also write the figures to this JSON file")
    p.add_argument("--rounds", type=POSITIVE_INT, default=5, help="interleaved repetitions")
    p.add_argument("--full", action="store_true", help="add reproduce and the quick study")
    p.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo figures")
    p.add_argument("--precision", action="store_true",
                   help="work-precision diagrams instead: every engine's error against its "
                        "cost over a ladder of settings, MuJoCo's settings searched (open "
                        "loops 1 s, closed loop 5 s; 13 minutes here with the search); needs "
                        "--json")
    p.add_argument("--no-drake", action="store_true", help="with --precision: skip Drake")
    p.add_argument("--no-search", action="store_true",
                   help="with --precision: MuJoCo's expert ladder only, no search over its "
                        "settings")


def _run(args: argparse.Namespace) -> int:
    if args.precision:
        from ..bench.precision import precision_markdown, run_precision, targets, write_precision

        if not args.json:
            raise ParameterError("--precision", "without --json",
                                 "--json FILE for the points (the plot and tables go beside)")
        result = run_precision(rounds=args.rounds, mujoco=not args.no_mujoco,
                               drake=not args.no_drake, search_mujoco=not args.no_search)
        print(precision_markdown(result))
        for what, met, figure in targets(result):
            print(f"{'met' if met else 'NOT MET'}: {what}: {figure}")
        for path in write_precision(result, args.json):
            print(f"wrote {path}")
        return 0
    from ..bench.run import print_bench, run_bench, write_json

    result = run_bench(rounds=args.rounds, full=args.full, mujoco=not args.no_mujoco)
    print_bench(result)
    if args.json:
        print(f"wrote {write_json(result, args.json)}")
    return 0


COMMAND = Command(
    "bench", "speed against pin.constraintDynamics and MuJoCo",
    "Measure, side by side in one process: one plant evaluation against raw "
    "pin.constraintDynamics, DeltaModel.dynamics(), the 5 s paper scenario on the exact plant "
    "and on MuJoCo (real-time factors, closure violations), an open-loop cross-check and the "
    "peak memory of one run; --full adds a whole reproduce and the quick study on 1 and 2 "
    "workers.", _arguments, _run)

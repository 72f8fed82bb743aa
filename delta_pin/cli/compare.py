"""``delta-pin compare``: a comparison study under parameter mismatch."""

from __future__ import annotations

import argparse
import functools

from ..study.runner import CONFIRM_ABOVE
from .command import Command
from .options import NON_NEGATIVE, POSITIVE_INT, command_line, folder


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, help="the study's TOML file")
    p.add_argument("--out", default="out/compare", help="output folder")
    p.add_argument("--workers", type=POSITIVE_INT, default=1, help="local worker processes")
    p.add_argument("--scheduler", help="address of a Dask scheduler to run on instead")
    p.add_argument("--yes", action="store_true",
                   help=f"run a plan of more than {CONFIRM_ABOVE} runs")
    p.add_argument("--overwrite", action="store_true",
                   help="run in a folder that holds another study, replacing its records")
    p.add_argument("--run-timeout", type=NON_NEGATIVE, metavar="S",
                   help="stop a run past S seconds and record it as timed out (0: no "
                        "limit; default: ten times a run's estimate, at least 60 s, stated "
                        "in the plan line)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--report-only", action="store_true",
                   help="write the report from the runs already stored, running none")
    p.add_argument("--animate", metavar="RUN_ID",
                   help="also show this run (an id of results.csv) in 3D in report.html, "
                        "simulated again")
    p.add_argument("--tune-first", action="store_true",
                   help="tune every controller at the nominal point with the same budget "
                        "(delta-pin tune), then run the study with the tuned gains")
    p.add_argument("--trials", type=POSITIVE_INT, default=30,
                   help="with --tune-first: trials per controller")
    p.add_argument("--seeds", type=POSITIVE_INT, default=3,
                   help="with --tune-first: noise seeds per trial")
    p.add_argument("--repeats", type=POSITIVE_INT, default=1,
                   help="with --tune-first: sampler seeds per tuning (the best is kept, the "
                        "spread reported)")


def _run(args: argparse.Namespace) -> int:
    from ..study import load_config
    from ..study.compare import compare_study
    from ..study.report import ranking_summary
    from ..tuning import tune_all

    config = load_config(args.config)
    out = folder("--out", args.out)
    command = command_line(args)
    tune_first = (functools.partial(tune_all, out=out, trials=args.trials, seeds=args.seeds,
                                    repeats=args.repeats, workers=args.workers,
                                    progress=not args.quiet,
                                    command=command) if args.tune_first else None)
    done = compare_study(config, out, workers=args.workers, scheduler=args.scheduler,
                         progress=not args.quiet, confirm=args.yes, overwrite=args.overwrite,
                         report_only=args.report_only, animate=args.animate,
                         tune_first=tune_first, command=command,
                         run_timeout=args.run_timeout)
    failed = sum(r["error"] is not None for r in done.records)
    print(f"{len(done.records)} runs ({failed} stopped early); wrote {len(done.paths)} files "
          f"to {out}")
    for line in ranking_summary(done.records, done.config, top=5):
        print(line)
    print(f"report: {out / 'report.md'} (and report.html)")
    return 0


COMMAND = Command(
    "compare", "run a comparison study under parameter mismatch",
    "Run the grid of a study file (studies/*.toml): every controller at every sweep level and "
    "Monte Carlo draw, each run stored as it finishes (an interrupted study resumes; SIGINT or "
    "SIGTERM stop it cleanly); then write results.csv, the figures and report.md/html.",
    _arguments, _run)

"""``delta-pin tune``: one controller of a study tuned with Optuna on an equal budget."""

from __future__ import annotations

import argparse

from ..exceptions import ParameterError
from .command import Command
from .options import NATURAL_INT, POSITIVE_INT, command_line, folder


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, help="the study's TOML file")
    p.add_argument("--controller", required=True, help="the label of the controller to tune")
    p.add_argument("--out", default="out/tune", help="output folder")
    p.add_argument("--trials", type=POSITIVE_INT, default=30, help="trials in all")
    p.add_argument("--seeds", type=POSITIVE_INT, default=3, help="noise seeds per trial")
    p.add_argument("--workers", type=POSITIVE_INT, default=1,
                   help="local processes working on the storage")
    p.add_argument("--storage", help="an Optuna storage URL shared by several processes or "
                                     "machines (default: sqlite in OUT)")
    p.add_argument("--objective", default="error",
                   help="error, error,torque or error,chattering")
    p.add_argument("--params", help="comma-separated parameters to tune (default: the "
                                    "kind's tunable ones)")
    p.add_argument("--range", action="append", metavar="NAME=LOW:HIGH",
                   help="a search range inside the parameter's declared one (repeatable)")
    p.add_argument("--seed", type=NATURAL_INT, help="the sampler's seed (default: the study's)")
    p.add_argument("--repeats", type=POSITIVE_INT, default=1,
                   help="repeat the tuning under this many sampler seeds (SEED, SEED+1, ...) "
                        "and report the spread of the tuned score; the best repeat is kept")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def parse_ranges(text: list[str] | None) -> dict[str, tuple[float, float]]:
    """``--range NAME=LOW:HIGH`` (repeated) as ``{name: (low, high)}``."""
    out = {}
    for item in text or []:
        name, _, span = item.partition("=")
        lo, _, hi = span.partition(":")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ParameterError("--range", item, "NAME=LOW:HIGH, numbers") from None
    return out


def _run(args: argparse.Namespace) -> int:
    from ..study import load_config
    from ..tuning import tune_repeated, write_tuning

    config = load_config(args.config)
    out = folder("--out", args.out)
    params = tuple(p.strip() for p in args.params.split(",")) if args.params else None
    repeated = tune_repeated(config, args.controller, out, args.repeats, trials=args.trials,
                             seeds=args.seeds, workers=args.workers, storage=args.storage,
                             objective=args.objective, params=params,
                             ranges=parse_ranges(args.range), seed=args.seed,
                             progress=not args.quiet)
    paths = write_tuning(repeated, out, command_line(args))
    result = repeated.best
    if args.repeats > 1:
        spread = repeated.spread()
        print(f"{args.controller}: tuned error over {args.repeats} sampler seeds "
              f"{spread['mean']:.3f} ± {spread['sd']:.3f} mm (mean ± SD; "
              f"{spread['min']:.3f} to {spread['max']:.3f}); the best is kept")
    best, half = result.best_error_ci()
    print(f"{args.controller}: {len(result.trials)} trials; last-second error {best:.3f} "
          f"± {half:.3f} mm tuned; with its own parameters {result.hand_rule_text()}")
    print("  " + ", ".join(f"{k} = {v:.4g}" for k, v in result.best_params.items()))
    print(f"wrote {len(paths)} files to {out} (fragment: {out / 'tuned.toml'})")
    return 0


COMMAND = Command(
    "tune", "tune one controller of a study with Optuna, on an equal budget",
    "Tune a controller at the study's nominal point: last-second platform-error RMS averaged "
    "over K noise seeds shared by every trial (common random numbers), Optuna's seeded TPE "
    "sampler, the hand rule as the first trial. Trials are stored in an Optuna storage (a "
    "SQLite file in OUT by default), so an interrupted tuning resumes and --trials counts the "
    "total. Writes tuned.toml (a [controllers.<label>] fragment a study can include), "
    "trials.csv, figures and report.md/html.", _arguments, _run)

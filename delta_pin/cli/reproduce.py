"""``delta-pin reproduce``: the paper's scenario, Figs. 4-9 and the report."""

from __future__ import annotations

import argparse
import time

from ..reproduction.scenario import MIN_DURATION_S
from ..simulation.settings import SCHEMES
from .command import Command
from .options import NATURAL_INT, NON_NEGATIVE, command_line, folder, number


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="out/reproduce", help="output folder")
    p.add_argument("--duration", type=number(float, lambda v: v >= MIN_DURATION_S,
                                             f"a duration >= {MIN_DURATION_S:g} s (the "
                                             "figures' 20 ms averages need it)"),
                   default=5.0, help="simulated time [s]")
    p.add_argument("--seed", type=NATURAL_INT, default=0, help="noise seed")
    p.add_argument("--noise", type=NON_NEGATIVE, default=1e-3,
                   help="noise variance on the measured angles [rad^2]")
    p.add_argument("--scheme", choices=SCHEMES, default="multirate",
                   help="the plant's integration scheme")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def _run(args: argparse.Namespace) -> int:
    from ..reproduction import run_reproduction, write_reproduction

    out = folder("--out", args.out)
    start = time.perf_counter()
    rep = run_reproduction(duration=args.duration, seed=args.seed, noise_variance=args.noise,
                           progress=not args.quiet, scheme=args.scheme)
    paths = write_reproduction(rep, out, command=command_line(args))
    print(f"wrote {len(paths)} files to {out} in {time.perf_counter() - start:.1f} s "
          f"(report: {out / 'report.md'})")
    for name, rec in rep.runs.items():
        met = rec.metrics
        summary = "no samples" if met is None else (
            f"platform error RMS {met.ee_error_rms_mm:7.2f} mm, last second "
            f"{met.ee_error_rms_last_second_mm:7.2f} mm")
        flag = f"  STOPPED: {rec.error}" if rec.error else ""
        print(f"  {name:<36} {summary}{flag}")
    return 0


COMMAND = Command(
    "reproduce", "run the paper's scenario and write Figs. 4-9 and the report",
    "Run the paper's scenario on the exact plant: PD, the virtual sensor (both z2 forms, with "
    "and without noise, adaptive gain, k = 1, high kt) and computed torque; write fig4..fig9 "
    "(PNG, PDF), metrics.json, report.md, report.html and every run's data.", _arguments, _run)

"""The ``delta-pin`` command line; each subcommand is a thin layer over the library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .exceptions import DeltaPinError


def _cmd_model_check(args: argparse.Namespace) -> int:
    from .model import DeltaModel
    from .model_check import run_model_check, write_model_check
    from .plotting.robot import draw_poses, draw_workspace
    from .urdf_writer import urdf_text

    report = run_model_check(args.samples, args.seed)
    print(report.to_markdown())
    out = Path(args.out)
    for path in write_model_check(report, out):
        print(f"wrote {path}")
    if not args.no_plots:
        model = DeltaModel.from_parameters()
        poses = [(0.0, 0.0, 0.0), (0.6, 0.1, -0.3), (-0.2, 0.9, 0.4)]
        print(f"wrote {draw_poses(model, urdf_text(), poses, out / 'robot_poses.png')}")
        print(f"wrote {draw_workspace(model, out / 'workspace.png')}")
    if not report.passed:
        names = ", ".join(c.name for c in report.failures())
        print(f"FAILED checks: {names}", file=sys.stderr)
        return 1
    print("all required checks passed")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import time

    from .reproduction import run_reproduction, write_reproduction

    start = time.perf_counter()
    rep = run_reproduction(duration=args.duration, seed=args.seed, noise_variance=args.noise,
                           progress=not args.quiet)
    paths = write_reproduction(rep, args.out)
    print(f"wrote {len(paths)} files to {args.out} in {time.perf_counter() - start:.1f} s")
    for name, rec in rep.runs.items():
        met = rec.metrics
        summary = "no samples" if met is None else (
            f"platform error RMS {met.ee_error_rms_mm:7.2f} mm, last second "
            f"{met.ee_error_rms_last_second_mm:7.2f} mm")
        flag = f"  STOPPED: {rec.error}" if rec.error else ""
        print(f"  {name:<36} {summary}{flag}")
    return 0


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .urdf_writer import stale_urdfs, write_urdfs

    if args.check:
        stale = stale_urdfs(args.out)
        for path in stale:
            print(f"{path} differs from the generator's output", file=sys.stderr)
        return 1 if stale else 0
    for path in write_urdfs(args.out):
        print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``delta-pin``."""
    parser = argparse.ArgumentParser(
        prog="delta-pin",
        description="Exact Delta robot dynamics through Pinocchio, and controller studies.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("model-check", help="check the Pinocchio model against independent "
                                           "formulas and identities",
                       description="Check the reduced Pinocchio dynamics against the paper's "
                                   "closed-form model, pin.constraintDynamics and physical "
                                   "identities over random reachable states; exit 1 on failure.")
    p.add_argument("--samples", "-n", type=int, default=1000,
                   help="number of random states (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--out", default="out/model-check", help="output folder")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=_cmd_model_check)

    p = sub.add_parser("reproduce", help="run the paper's scenario and write Figs. 4-9 and "
                                         "the report",
                       description="Run the paper's scenario on the exact plant: PD, the "
                                   "virtual sensor (both z2 forms, with and without noise, "
                                   "adaptive gain, k = 1, high kt) and computed torque; write "
                                   "fig4..fig9 (PNG, PDF), metrics.json, report.md, "
                                   "report.html and every run's data.")
    p.add_argument("--out", default="out/reproduce", help="output folder")
    p.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (5)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (0)")
    p.add_argument("--noise", type=float, default=1e-3,
                   help="noise variance on the measured angles [rad^2] (1e-3)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("urdf", help="write (or check) the URDFs generated from the parameters",
                       description="Write urdf/delta.urdf and urdf/delta_lumped.urdf from the "
                                   "Table II parameters, or with --check report stale files.")
    p.add_argument("--out", default="urdf", help="folder of the URDF files (default urdf)")
    p.add_argument("--check", action="store_true",
                   help="exit 1 when the files differ from the generator's output")
    p.set_defaults(func=_cmd_urdf)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``delta-pin``; return the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except DeltaPinError as exc:
        print(f"delta-pin: error: {exc}", file=sys.stderr)
        return 2

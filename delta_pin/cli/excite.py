"""``delta-pin excite``: a periodic excitation for identification, and its simulated log."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..exceptions import ParameterError
from .command import Command
from .options import NATURAL_INT, NON_NEGATIVE, POSITIVE, number


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="out/excitation.csv", help="the trajectory CSV")
    p.add_argument("--model", default="distributed",
                   help="distributed, lumped, a Delta URDF or a robot TOML")
    p.add_argument("--duration", type=POSITIVE, default=20.0, help="length [s]")
    p.add_argument("--period", type=POSITIVE, default=2.0, help="fundamental period [s]")
    p.add_argument("--harmonics", type=number(int, lambda v: v >= 2, "an integer >= 2"),
                   default=5, help="harmonics per joint")
    p.add_argument("--iterations", type=NATURAL_INT, default=300,
                   help="local-search evaluations")
    p.add_argument("--sample-period", type=POSITIVE, default=1e-3, help="[s]")
    p.add_argument("--seed", type=NATURAL_INT, default=0, help="random seed")
    p.add_argument("--simulate", metavar="LOG", help="also run it on the exact plant and "
                                                     "write the log here (CSV)")
    p.add_argument("--payload", type=NON_NEGATIVE, default=0.0,
                   help="with --simulate: the plant's payload [kg]")
    p.add_argument("--friction-scale", type=NON_NEGATIVE, default=1.0,
                   help="with --simulate: the plant's friction levels times this")
    p.add_argument("--noise", type=NON_NEGATIVE, default=0.0,
                   help="with --simulate: noise variance of the logged angles [rad^2]")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--with-rates", action="store_true",
                   help="with --simulate: also log the true rates and accelerations")


def _run(args: argparse.Namespace) -> int:
    from ..identification.excitation import ExcitationSettings, simulate_excitation
    from ..identification.workflow import write_excitation
    from ..robot.loading import MASS_MODELS, closed_chain_model
    from ..robot.model import DeltaModel
    from ..robot.parameters import DeltaParameters

    settings = ExcitationSettings(period=args.period, harmonics=args.harmonics,
                                  iterations=args.iterations, seed=args.seed)
    if args.simulate and Path(args.simulate).is_dir():
        raise ParameterError("--simulate", args.simulate, "a log file to write (a folder)")
    if args.simulate and args.payload and args.model not in MASS_MODELS:
        raise ParameterError("--payload", args.payload, "a model given by parameters "
                                                        "(distributed or lumped)")
    model, friction = closed_chain_model(args.model)
    done = write_excitation(model, friction, settings, args.duration, args.sample_period,
                            args.out)
    design = done.design
    print(f"wrote {done.trajectory_csv} and {done.design_json}: condition number of the base "
          f"regressor {design.condition_number:.4g} (the paper's circle: "
          f"{done.circle_condition:.3g}); peak velocity {design.peak_velocity.max():.3g} "
          f"rad/s, peak torque {design.peak_torque.max():.3g} N m")
    if args.simulate:
        plant = (DeltaModel.from_parameters(DeltaParameters().replace(payload_mass=args.payload),
                                            mass_model=args.model)
                 if args.model in MASS_MODELS else model)
        result = simulate_excitation(design.trajectory, plant,
                                     friction.scaled(args.friction_scale), args.duration,
                                     args.noise, args.seed, args.sample_period,
                                     progress=not args.quiet)
        log = result.write_joint_log(args.simulate, measured=not args.with_rates)
        print(f"wrote {log}: the excitation on the exact plant (payload {args.payload:g} kg, "
              f"friction x {args.friction_scale:g}, angle noise {args.noise:g} rad^2)")
    return 0


COMMAND = Command(
    "excite", "design a periodic excitation for identification",
    "Design a finite Fourier series per joint that starts at rest and minimises the condition "
    "number of the base regressor, within the joints' position limits, the motors' velocity "
    "and effort limits and the closures; write it as a CSV trajectory (and its design as "
    "JSON). --simulate also runs it on the exact plant and writes the log.", _arguments, _run)

"""``delta-pin identify``: a Delta's inertial and friction parameters from its log."""

from __future__ import annotations

import argparse

from ..exceptions import ParameterError
from ..identification.filtering import ANGLE_FACTOR, NOISY_ENCODER_VARIANCE, RATE_FACTOR_NOISY
from ..identification.fit import METHODS
from ..identification.payload import PAYLOAD_METHODS
from .command import Command
from .options import AT_LEAST_ONE, POSITIVE, POSITIVE_INT, command_line, folder, number

#: The friction shape's exponents a user may fix, and how many values each takes.
SHAPE_NAMES = ("gamma2", "gamma3", "gamma5")

#: How rates and accelerations come from the logged angles, by ``--filter``'s name.
FILTERS = {
    "butterworth": "Gautier's zero-phase Butterworth, the same filter in parallel on the "
                   "torques and every regressor column, decimation (its own, replacing "
                   "--decimate)",
    "savitzky-golay": "the validator's centred Savitzky-Golay differentiator, the torques "
                      "smoothed by its kernel, every --decimate-th sample",
}

#: What a fit may change, by the name ``--parameters`` takes, with what it means.
PARAMETERISATIONS = {
    "base": "every base parameter of the model and the friction levels (a designed "
            "excitation: delta-pin excite)",
    "payload,friction": "the payload on the platform and the friction levels, the rest of "
                        "the robot kept at its file's values (any log that moves the robot, "
                        "a production cycle included)",
}


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="the log (CSV or NPZ: t, theta_i, tau_i)")
    p.add_argument("--out", default="out/identify", help="output folder")
    p.add_argument("--model", default="distributed",
                   help="the nominal model: distributed, lumped, a Delta URDF or robot TOML")
    p.add_argument("--friction-shape", help="the fixed shape, e.g. 'gamma5=50,100,10' "
                                            "(default: the model's friction)")
    p.add_argument("--decimate", type=POSITIVE_INT, default=5,
                   help="fit every n-th sample")
    p.add_argument("--holdout", type=number(float, lambda v: 0 <= v < 0.9,
                                            "a fraction from 0 to 0.9"),
                   default=0.2, help="fraction held out at the log's end")
    p.add_argument("--max-rel-std", type=POSITIVE, default=0.1,
                   help="largest relative standard deviation of an identified parameter")
    p.add_argument("--keep-nominal", action="store_true",
                   help="keep poorly identified base parameters at their nominal values "
                        "(reported) instead of refusing the log")
    p.add_argument("--bounded", action="store_true",
                   help="bounded least squares: masses, armatures, friction levels >= 0")
    p.add_argument("--time-unit", choices=("s", "ms", "us", "ns"), default=None,
                   help="the unit of the log's t column")
    p.add_argument("--parameters", choices=tuple(PARAMETERISATIONS), default="base",
                   help="what the fit changes: " + "; ".join(
                       f"{k}: {v}" for k, v in PARAMETERISATIONS.items()))
    p.add_argument("--method", choices=tuple(dict.fromkeys([*METHODS, *PAYLOAD_METHODS])),
                   default="wls",
                   help="how the fit solves; base: " + "; ".join(
                       f"{k}: {v}" for k, v in METHODS.items())
                   + ". payload,friction: " + "; ".join(
                       f"{k}: {v}" for k, v in PAYLOAD_METHODS.items()))
    p.add_argument("--loop", default=None,
                   help="--method iv: the study TOML whose robot, controller gains, path and "
                        "period made the log (its nominal point, noise off)")
    p.add_argument("--controller", default=None,
                   help="--method iv: the study's controller that ran the log (default: the "
                        "study's only one)")
    p.add_argument("--filter", choices=tuple(FILTERS), default=None,
                   help="how rates come from the angles when the log has none (default: "
                        "butterworth for payload,friction, savitzky-golay for base): "
                        + "; ".join(f"{k}: {v}" for k, v in FILTERS.items()))
    p.add_argument("--cutoff", type=POSITIVE, default=None,
                   help="butterworth: the parallel filter's cut-off [Hz] (default: 5x the "
                        "motion's bandwidth, reported)")
    p.add_argument("--rate-factor", type=AT_LEAST_ONE, default=None,
                   help="butterworth: difference the rates from angles filtered at this "
                        "multiple of the parallel cut-off (default: the rule, the angles' "
                        f"own filter at {ANGLE_FACTOR:g}x, or {RATE_FACTOR_NOISY:g}x where "
                        f"the log's encoder noise reads above {NOISY_ENCODER_VARIANCE:g} "
                        "rad^2)")
    p.add_argument("--torques-sampled", action="store_true",
                   help="butterworth: the torques were sampled as measured, not commands "
                        "held over the next period")


def friction_shape(text: str | None, base):
    """``--friction-shape 'gamma5=50,100,10; gamma2=...'`` over the model's own ``base``."""
    from ..identification import FrictionShape

    if text is None:
        return base
    values = {}
    for item in text.split(";"):
        name, _, numbers = item.partition("=")
        name = name.strip()
        if name not in SHAPE_NAMES:
            raise ParameterError("--friction-shape", text, "gamma2=..., gamma3=... or "
                                                           "gamma5=... (three values each)")
        try:
            values[name] = tuple(float(x) for x in numbers.split(","))
        except ValueError:
            raise ParameterError("--friction-shape", text, "comma-separated numbers after "
                                                           f"{name}=") from None
    return FrictionShape(*(values.get(n, getattr(base, n)) for n in SHAPE_NAMES))


def _run(args: argparse.Namespace) -> int:
    from ..console import interactive
    from ..identification import FrictionShape
    from ..identification.fit import IdentificationSettings, identify
    from ..identification.outputs import write_identification
    from ..io.logs import read_log
    from ..robot.loading import closed_chain_model

    out = folder("--out", args.out)
    model, friction = closed_chain_model(args.model)
    shape = friction_shape(args.friction_shape, FrictionShape.of(friction))
    if args.parameters == "payload,friction":
        return _run_payload(args, out, model, friction, shape)
    if args.method not in METHODS:
        raise ParameterError("--method", args.method,
                             f"one of {tuple(METHODS)} with --parameters base ("
                             f"{', '.join(sorted(set(PAYLOAD_METHODS) - set(METHODS)))} "
                             "fits --parameters payload,friction: its instruments simulate "
                             "a whole robot, which base parameters alone do not define)")
    settings = IdentificationSettings(decimate=args.decimate, holdout=args.holdout,
                                      max_relative_std=args.max_rel_std,
                                      keep_nominal=args.keep_nominal, bounded=args.bounded,
                                      filtering=_filtering(args), method=args.method)
    log = read_log(args.log, 3, args.time_unit)
    result = identify(log, model, friction, shape, settings,  # every check before a file
                      progress=interactive())
    paths = write_identification(result, model, out, command_line(args))
    hold = ", ".join(f"{x:.3g}" for x in result.rms("holdout"))
    print(f"{result.base.rank} base parameters ({len(result.kept_nominal)} kept nominal); "
          f"held-out torque RMS error [{hold}] N m; condition number "
          f"{result.condition_number:.4g}")
    f = result.friction
    print("Coulomb " + ", ".join(f"{x:.4g}" for x in f.gamma4) + " N m; viscous "
          + ", ".join(f"{x:.4g}" for x in f.gamma6) + " N m s/rad")
    print(f"wrote {len(paths)} files to {out} (robot: {out / 'robot.toml'})")
    return 0


def _filtering(args: argparse.Namespace):
    """The filtering options (--filter, --cutoff, --rate-factor, ...) as a ParallelFilter."""
    from ..identification.filtering import ParallelFilter

    chosen = args.filter or ("butterworth" if args.parameters == "payload,friction"
                             else "savitzky-golay")
    if chosen != "butterworth":
        for option, value in (("--cutoff", args.cutoff), ("--rate-factor", args.rate_factor)):
            if value is not None:
                raise ParameterError(option, value, "--filter butterworth with it (the "
                                                    f"{chosen} differentiator has no cut-off)")
        return None
    return ParallelFilter(cutoff_hz=args.cutoff, rate_factor=args.rate_factor,
                          zero_order_hold=not args.torques_sampled)


def _run_payload(args: argparse.Namespace, out, model, friction, shape) -> int:
    from ..console import interactive
    from ..identification.payload import (
        PayloadSettings,
        cutoff_sensitivity,
        identify_payload,
        identify_payload_iv,
    )
    from ..identification.payload_outputs import payload_lines, write_payload_identification
    from ..io.logs import read_log

    if args.filter not in (None, "butterworth"):
        raise ParameterError("--filter", args.filter, "butterworth with --parameters "
                                                      "payload,friction (its filtering is "
                                                      "Gautier's)")
    if args.method not in PAYLOAD_METHODS:
        raise ParameterError("--method", args.method,
                             f"one of {tuple(PAYLOAD_METHODS)} with --parameters "
                             "payload,friction")
    settings = PayloadSettings(filtering=_filtering(args), holdout=args.holdout,
                               bounded=args.bounded)
    log = read_log(args.log, 3, args.time_unit)
    show = interactive()
    if args.method == "iv":
        loop = _study_loop(args, log)
        fit = identify_payload_iv(log, model, friction, loop, shape, settings, progress=show)
    else:
        fit = identify_payload(log, model, friction, shape, settings, progress=show)
    sweep = cutoff_sensitivity(log, model, friction, fit, shape, settings, progress=show)
    paths = write_payload_identification(fit, model, out, command_line(args), sweep)
    for line in payload_lines(fit):
        print(line)
    print(f"wrote {len(paths)} files to {out} (robot: {out / 'identified.toml'})")
    return 0


def _study_loop(args: argparse.Namespace, log):
    """The log's closed loop from --loop and --controller, checked against the log."""
    from ..study.closed_loop import StudyLoop
    from ..study.config import load_config

    if args.loop is None:
        raise ParameterError("--loop", None, "the study TOML that made the log, with "
                                             "--method iv (or --method wls, which needs none)")
    config = load_config(args.loop)
    label = args.controller
    if label is None:
        if len(config.controllers) != 1:
            raise ParameterError("--controller", None, f"one of the study's controllers "
                                                       f"{list(config.controllers)}")
        label = config.controllers[0]
    loop = StudyLoop(config, label, len(log.t), tuple(float(x) for x in log.theta[0]))
    loop.check_instants(log.t)
    return loop


COMMAND = Command(
    "identify", "identify a Delta's inertial and friction parameters from a log",
    "With --parameters base (the default), fit the base parameters of the closed-chain "
    "regressor (and the friction levels) to a "
    "joint log by weighted least squares, with their standard deviations and a held-out "
    "cross-validation; write the identified robot (identified.urdf, friction.json, robot.toml "
    "for compare and validate --model), base_parameters.csv, summary.json, residuals.png, "
    "report.md/html. With --parameters payload,friction, fit a known robot's payload and "
    "friction (Butterworth zero-phase filtering, parallel filtering and decimation; "
    "autocorrelation-consistent intervals; a sweep over the filter's cut-off; --method iv "
    "for instrumental variables from the log's closed loop, --loop STUDY.toml) and write "
    "identified.toml, summary.json, residuals.png, report.md/html.", _arguments, _run)

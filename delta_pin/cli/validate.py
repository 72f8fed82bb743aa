"""``delta-pin validate``: the true zeta along a joint log, and the log's estimate against it."""

from __future__ import annotations

import argparse

from ..exceptions import ParameterError
from ..io.logs import TIME_UNITS
from .command import Command
from .options import NON_NEGATIVE, POSITIVE, add_gain_options, add_model_options, folder


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="the log: CSV, NPZ, or a ROS 2 bag (a rosbag2 folder, .mcap "
                               "or .db3)")
    p.add_argument("--out", default="out/validate", help="output folder")
    add_model_options(p)
    p.add_argument("--after", type=NON_NEGATIVE, default=0.5,
                   help="zeta_hat error statistics from this time on [s]")
    p.add_argument("--rho", type=POSITIVE, default=100.0, help="the assumed rho of Eq. (8)")
    p.add_argument("--time-unit", choices=tuple(TIME_UNITS), default=None,
                   help="the unit of the log's t column; needed when its spacing is outside "
                        "the plausible range for joint logs (10 us to 50 ms in seconds)")
    p.add_argument("--topic", help="bags: the sensor_msgs/JointState topic (default "
                                   "/joint_states)")
    p.add_argument("--joint-names", help="bags: comma-separated joint names, in the model's "
                                         "order (default: the model's actuated joints)")
    p.add_argument("--estimate-topic", help="bags: a std_msgs/Float64MultiArray topic of "
                                            "zeta_hat")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--resample", action="store_true",
                   help="bags: put irregular stamps on a uniform grid (linear interpolation "
                        "at the median step) instead of refusing them")
    add_gain_options(p)


def read_joint_log(args: argparse.Namespace, model: object) -> object:
    """The log of ``validate``: a ROS 2 bag with its topic options, or a CSV/NPZ file."""
    from ..io.bags import JOINT_TOPIC, is_bag, read_bag
    from ..io.logs import read_log

    n_joints = int(model.known_inertia.shape[0])  # type: ignore[attr-defined]
    bag_options = {"--topic": args.topic, "--joint-names": args.joint_names,
                   "--estimate-topic": args.estimate_topic,
                   "--resample": args.resample or None}
    if not is_bag(args.log):
        given = [name for name, value in bag_options.items() if value is not None]
        if given:
            raise ParameterError(given[0], bag_options[given[0]],
                                 f"nothing for {args.log}: the bag options are for ROS 2 "
                                 "bags (a rosbag2 folder, .mcap or .db3)")
        return read_log(args.log, n_joints, args.time_unit)
    if args.time_unit is not None:
        raise ParameterError("--time-unit", args.time_unit,
                             "nothing for a ROS 2 bag (its stamps are in nanoseconds)")
    names = None if args.joint_names is None else [
        n.strip() for n in args.joint_names.split(",")]
    return read_bag(args.log, n_joints, args.topic or JOINT_TOPIC, joint_names=names,
                    default_names=getattr(model, "actuated_names", ()),
                    estimate_topic=args.estimate_topic, resample=args.resample)


def _run(args: argparse.Namespace) -> int:
    from ..analysis.validation import ValidationSettings, validate, write_validation
    from ..robot.loading import load_friction, load_model

    out = folder("--out", args.out)
    model = load_model(args.model, args.joints, args.inertia)
    friction = load_friction(args.friction, int(model.known_inertia.shape[0]), args.model)
    settings = ValidationSettings(after=args.after, rho_assumed=args.rho,
                                  lambda1=args.lambda1, lambda2=args.lambda2,
                                  time_unit=args.time_unit)
    log = read_joint_log(args, model)
    result = validate(log, model, friction, settings,  # all checks before any file
                      progress=not args.quiet)
    for note in log.notes:
        print(note)
    for path in write_validation(result, out):
        print(f"wrote {path}")
    s = result.summary
    print(f"rho measured {s['rho_measured']:.4g} rad/s^2 (Eq. (8) with rho = {args.rho:g}: "
          f"{'holds' if s['eq8_holds'] else 'does not hold'}); condition (15) at the measured "
          f"rho: {'holds' if s['condition_15_holds'] else 'does not hold'}")
    residual = max(s["inverse_dynamics_residual_max"])
    print(f"inverse-dynamics residual of the log: max {residual:.3g} N m")
    if s["zeta_error_rms"] is not None:
        rms = ", ".join(f"{x:.4g}" for x in s["zeta_error_rms"])
        print(f"zeta_hat error RMS after {args.after:g} s: [{rms}] N m")
    return 0


COMMAND = Command(
    "validate", "true zeta along a joint log, and how far the log's zeta_hat is from it",
    "Compute the true lumped disturbance zeta = -(M~ theta_ddot + C theta_dot + G + tau_F) "
    "along a log (CSV with a header or NPZ: t, theta_i, tau_i, optional theta_dot_i, "
    "theta_ddot_i, zeta_hat_i), the log's inverse-dynamics residual, rho of Eq. (8) and the "
    "gain conditions; write summary.json, zeta.csv and zeta.png.", _arguments, _run)

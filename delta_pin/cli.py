"""The ``delta-pin`` command line; each subcommand is a thin layer over the library.

Every error a user can cause ends in one line on stderr, ``delta-pin: error: ...``, that
names the bad value and what was expected, with exit status 2; a study stopped by SIGINT
or SIGTERM exits 130 or 143 after saying how many runs are stored. No traceback reaches
the user for a bad input: a traceback means a bug in delta-pin.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path

from .exceptions import DeltaPinError, ParameterError, StudyInterrupted

# --- argument types: each names the bad value and what was expected --------------------


def _number(kind: type, test, expected: str):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {expected}") from None
        if kind is float and not math.isfinite(value) or not test(value):
            raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected {expected}")
        return value

    parse.__name__ = expected  # argparse shows it in "invalid <name> value"
    return parse


POSITIVE_INT = _number(int, lambda v: v >= 1, "an integer >= 1")
NATURAL_INT = _number(int, lambda v: v >= 0, "an integer >= 0")
POSITIVE = _number(float, lambda v: v > 0, "a number > 0")
NON_NEGATIVE = _number(float, lambda v: v >= 0, "a number >= 0")


def _folder(option: str, path: str) -> Path:
    """``path`` as an output folder, refused up front when it is a file."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ParameterError(option, path, "a folder to write into (this is a file)")
    return out


def _command_line(args: argparse.Namespace) -> str:
    """The command that produced a report, from the arguments ``main`` was given."""
    return "delta-pin " + " ".join(shlex.quote(a) for a in args.argv)


# --- subcommands ------------------------------------------------------------------------


def _cmd_model_check(args: argparse.Namespace) -> int:
    from .reports.robot_figures import draw_poses, draw_workspace
    from .robot.model import DeltaModel
    from .robot.model_check import run_model_check, write_model_check
    from .robot.urdf_writer import urdf_text

    out = _folder("--out", args.out)
    report = run_model_check(args.samples, args.seed)
    print(report.to_markdown())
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

    out = _folder("--out", args.out)
    start = time.perf_counter()
    rep = run_reproduction(duration=args.duration, seed=args.seed, noise_variance=args.noise,
                           progress=not args.quiet, scheme=args.scheme)
    paths = write_reproduction(rep, out, command=_command_line(args))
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


def _load_model(spec: str, joints: str | None, inertia: str | None) -> object:
    from .robot.model import DeltaModel
    from .robot.serial import SerialModel
    from .robot.urdf_writer import urdf_text

    known = None
    if inertia is not None:
        try:
            known = [float(x) for x in inertia.split(",")]
        except ValueError:
            raise ParameterError("--inertia", inertia, "one number or a comma-separated "
                                                       "number per joint [kg m^2]") from None
        if not all(math.isfinite(x) and x > 0 for x in known):
            raise ParameterError("--inertia", inertia, "positive inertias [kg m^2]")
    if spec.endswith(".toml"):  # a [robot] table (as `delta-pin identify` writes)
        return _robot_file(spec).nominal_model
    if spec in ("distributed", "lumped"):
        if joints:
            raise ParameterError("--joints", joints, "nothing for the Delta models")
        model = DeltaModel.from_parameters(mass_model=spec)
        if known is not None:
            model = DeltaModel(urdf_text(mass_model=spec), source=f"generated:{spec}",
                               known_inertia=known[0] if len(known) == 1 else known,
                               mass_model=spec)
        return model
    path = Path(spec)
    if not path.is_file():
        raise ParameterError("--model", spec, "distributed, lumped or the path of a URDF file")
    from .robot.urdf_extensions import read_text

    if "<loop_joint" in read_text(path, "--model"):
        kw = {} if known is None else {"known_inertia": known[0] if len(known) == 1 else known}
        return DeltaModel.from_urdf(path, **kw)
    names = None if joints is None else [j.strip() for j in joints.split(",")]
    return SerialModel(path, joints=names, known_inertia=known)


def _load_friction(spec: str | None, n_joints: int, model_spec: str = "") -> object:
    import json

    from .robot.parameters import FrictionParameters

    if spec is None:  # the robot file's own friction, else Table I
        if model_spec.endswith(".toml"):
            return _robot_file(model_spec).friction_parameters
        spec = "default"
    if spec == "none":
        return FrictionParameters.none(n_joints)
    if spec == "default":
        if n_joints != 3:
            raise ParameterError("--friction", spec, f"none or a JSON file for a "
                                                     f"{n_joints}-joint robot (Table I has 3)")
        return FrictionParameters()
    path = Path(spec)
    if not path.is_file():
        raise ParameterError("--friction", spec, "default, none or a JSON file of gamma1..6")
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError("--friction", spec, f"a JSON file of gamma1..6 ({exc})") from None
    if not isinstance(data, dict):
        raise ParameterError("--friction", spec, "a JSON object with keys gamma1..gamma6")
    return FrictionParameters.from_dict(data)


def _read_joint_log(args: argparse.Namespace, model: object) -> object:
    """The log of ``validate``: a ROS 2 bag with its topic options, or a CSV/NPZ file."""
    from .io.bags import JOINT_TOPIC, is_bag, read_bag
    from .io.logs import read_log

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


def _cmd_validate(args: argparse.Namespace) -> int:
    from .analysis.validation import ValidationSettings, validate, write_validation

    out = _folder("--out", args.out)
    model = _load_model(args.model, args.joints, args.inertia)
    friction = _load_friction(args.friction, int(model.known_inertia.shape[0]), args.model)
    settings = ValidationSettings(after=args.after, rho_assumed=args.rho,
                                  lambda1=args.lambda1, lambda2=args.lambda2,
                                  time_unit=args.time_unit)
    log = _read_joint_log(args, model)
    result = validate(log, model, friction, settings)  # all checks before any file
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


def _cmd_gains(args: argparse.Namespace) -> int:
    from .observers.gain_conditions import assess_gains, levant_2003_setting

    if args.log is not None:
        from .analysis.validation import ValidationSettings, validate

        model = _load_model(args.model, args.joints, args.inertia)
        friction = _load_friction(args.friction, int(model.known_inertia.shape[0]), args.model)
        # rho needs no convergence window: a log shorter than validate's default is fine.
        rho = validate(args.log, model, friction,
                       ValidationSettings(after=0.0)).summary["rho_measured"]
        origin = f"measured on {args.log}"
    elif args.simulate:
        from .analysis.metrics import compute_metrics
        from .reproduction.scenario import run_reproduction

        rep = run_reproduction(duration=args.duration, progress=False, only=["virtual_sensor"])
        rho = compute_metrics(rep.runs["virtual_sensor"].result).rho_measured
        origin = f"measured on the paper's scenario ({args.duration:g} s, virtual sensor)"
    else:
        rho = args.rho
        origin = "given"
    print(f"rho = {rho:.6g} rad/s^2 ({origin}); gains l1 = {args.lambda1:g}, "
          f"l2 = {args.lambda2:g}")
    l1_rec, l2_rec = levant_2003_setting(rho)
    print(f"Levant's setting for this rho (Levant 2003; Seeber and Horn 2017): "
          f"l1 = {l1_rec:.4g}, l2 = {l2_rec:.4g}\n")
    print(f"{'condition':<14}{'holds':>7}{'rho_max':>12}{'margin':>9}"
          f"{'min l2 at l1':>15}{'min l1 at l2':>15}  source")
    for a in assess_gains(args.lambda1, args.lambda2, rho):
        def fmt(x: float | None) -> str:
            return "none" if x is None else f"{x:.4g}"

        print(f"{a.condition:<14}{'yes' if a.holds else 'no':>7}{a.rho_max:>12.4g}"
              f"{a.margin:>9.3g}{fmt(a.min_lambda2_for_lambda1):>15}"
              f"{fmt(a.min_lambda1_for_lambda2):>15}  {a.source}")
    print("\nmargin = rho_max / rho; each condition assumes |zeta / I| <= rho (Eq. (8)).")
    return 0


def _tune_first(config, out: Path, args: argparse.Namespace):
    """Tune every controller of ``config`` with one budget; the study with the tuned gains.

    Each tuning goes to ``OUT/tuning/<label>/`` and its fragment to ``OUT/tuned/<label>.toml``
    (a study file takes them with ``include = ["tuned/*.toml"]``). A controller none of whose
    trials succeeds keeps its own parameters, and says so.
    """
    import tomllib

    from .study import parse_config
    from .tuning import TuningError, tune, write_tuning

    tables = {}
    for label in config.controllers:
        folder = out / "tuning" / label
        try:
            result = tune(config, label, folder, trials=args.trials, seeds=args.seeds,
                          workers=args.workers, progress=not args.quiet)
        except TuningError as exc:  # this one keeps its own gains; the others go on
            print(f"not tuned {label}: {exc}; it runs with its own parameters")
            continue
        write_tuning(result, folder, _command_line(args))
        fragment = out / "tuned" / f"{label}.toml"
        fragment.parent.mkdir(parents=True, exist_ok=True)
        fragment.write_text((folder / "tuned.toml").read_text())
        tables.update(tomllib.loads(fragment.read_text())["controllers"])
        best, half = result.best_error_ci()
        print(f"tuned {label}: {best:.3f} ± {half:.3f} mm (hand rule {result.hand_rule_text()})")
    data = dict(config.raw)
    data["controllers"] = {**data.get("controllers", {}), **tables}
    return parse_config(data, config.source)


def _cmd_compare(args: argparse.Namespace) -> int:
    from .study import load_config, run_study, write_study_report
    from .study.records import check_folder_study, stored_records
    from .study.report import ranking_summary
    from .study.tasks import count_tasks

    config = load_config(args.config)
    out = _folder("--out", args.out)
    if args.animate is not None:  # a wrong id is refused before any run
        from .study.tasks import find_task

        find_task(config, args.animate)
    if args.tune_first:
        config = _tune_first(config, out, args)
    if args.report_only:
        check_folder_study(config, out)
        records = stored_records(config, out)
        if not records:
            raise ParameterError("--out", args.out, "a folder holding this study's runs")
    else:
        records = run_study(config, out, workers=args.workers, scheduler=args.scheduler,
                            progress=not args.quiet, confirm=args.yes,
                            overwrite=args.overwrite)
    view = None
    if args.animate is not None:
        from .reports.animation import write_animation
        from .study.replay import replay

        result, model = replay(config, args.animate)
        page = write_animation(result, model, out / f"animation_{args.animate}.html",
                               label=f"{args.animate} (study {config.name})")
        view = (page.name, args.animate)
    paths = write_study_report(records, config, out, _command_line(args),
                               planned=count_tasks(config), view=view)
    failed = sum(r["error"] is not None for r in records)
    print(f"{len(records)} runs ({failed} stopped early); wrote {len(paths)} files to {out}")
    for line in ranking_summary(records, config, top=5):
        print(line)
    print(f"report: {out / 'report.md'} (and report.html)")
    return 0


def _parse_ranges(text: list[str] | None) -> dict[str, tuple[float, float]]:
    out = {}
    for item in text or []:
        name, _, span = item.partition("=")
        lo, _, hi = span.partition(":")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ParameterError("--range", item, "NAME=LOW:HIGH, numbers") from None
    return out


def _run_to_show(run: str, model_spec: str | None):
    """``(result, model, label)`` of ``delta-pin animate``'s RUN.

    RUN is a run's saved data, or a study's record (simulated again from the study's
    ``study.json``).
    """
    import json

    from .simulation.result import SimulationResult

    path = Path(run)
    npz, meta = path.with_suffix(".npz"), path.with_suffix(".json")
    if npz.is_file() and meta.is_file():
        result = SimulationResult.load(path)
        model = (result.plant_model() if model_spec is None
                 else _load_model(model_spec, None, None))
        return result, model, str(result.config.get("label", path.stem))
    if not meta.is_file():
        raise ParameterError("RUN", run, "a run's .npz/.json (reproduce's runs/) or a study "
                                         "record (compare's runs/<id>.json)")
    try:
        record = json.loads(meta.read_text())
        run_id = record["run_id"]
        record["task"]
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError):
        raise ParameterError("RUN", run, "a run's .npz/.json or a study record with run_id "
                                         "and task") from None
    if model_spec is not None:
        raise ParameterError("--model", model_spec, "nothing for a study's run (its robot "
                                                    "comes from the study)")
    from .study.replay import replay, stored_study

    config = stored_study(meta.parent.parent)
    result, model = replay(config, run_id)
    return result, model, f"{run_id} (study {config.name})"


def _cmd_animate(args: argparse.Namespace) -> int:
    from .reports.animation import AnimationSettings, write_animation

    out = Path(args.out)
    if out.is_dir():
        raise ParameterError("--out", args.out, "an HTML file to write (this is a folder)")
    settings = AnimationSettings(fps=args.fps)  # checked before the run is read
    result, model, label = _run_to_show(args.run, args.model)
    path = write_animation(result, model, out, settings, label)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, self-contained; open it in a "
          "browser)")
    if args.screenshot:
        from .io.browser import screenshot

        errors = screenshot(path, args.screenshot)
        print(f"wrote {args.screenshot} (headless Chromium)")
        for line in errors:
            print(f"the page reported: {line}", file=sys.stderr)
        return 1 if errors else 0
    return 0


def _identification_model(spec: str):
    """``(model, friction)`` for excite/identify.

    From distributed, lumped, a Delta URDF or a robot TOML (``[robot]``, as identify
    writes).
    """
    from .robot.parameters import FrictionParameters

    if spec.endswith(".toml"):
        robot = _robot_file(spec)
        return robot.nominal_model, robot.friction_parameters
    model = _load_model(spec, None, None)
    if not getattr(model, "closures", None):
        raise ParameterError("--model", spec, "a closed chain (a Delta URDF with loop_joint "
                                              "closures); identification here is for "
                                              "closed chains")
    return model, FrictionParameters()


def _robot_file(spec: str):
    """The RobotSpec of a TOML file's ``[robot]`` table.

    Its model is built when first asked for, so reading only its friction builds none.
    """
    import tomllib

    from .robot.robot_file import parse_robot

    path = Path(spec)
    if not path.is_file():
        raise ParameterError("--model", spec, "an existing robot TOML file")
    try:
        data = tomllib.loads(path.read_text())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError("--model", spec, f"a TOML file with a [robot] table ({exc})"
                             ) from None
    if "robot" not in data:
        raise ParameterError("--model", spec, "a TOML file with a [robot] table")
    return parse_robot(data["robot"], path.parent)


def _friction_shape(text: str | None, friction):
    from .identification import FrictionShape

    if text is None:
        return FrictionShape.of(friction)
    values = {}
    for item in text.split(";"):
        name, _, numbers = item.partition("=")
        name = name.strip()
        if name not in ("gamma2", "gamma3", "gamma5"):
            raise ParameterError("--friction-shape", text, "gamma2=..., gamma3=... or "
                                                           "gamma5=... (three values each)")
        try:
            values[name] = tuple(float(x) for x in numbers.split(","))
        except ValueError:
            raise ParameterError("--friction-shape", text, "comma-separated numbers after "
                                                           f"{name}=") from None
    base = FrictionShape.of(friction)
    return FrictionShape(values.get("gamma2", base.gamma2), values.get("gamma3", base.gamma3),
                         values.get("gamma5", base.gamma5))


def _cmd_excite(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from .identification import ClosedChainRegressor
    from .identification.excitation import (
        ExcitationSettings,
        design_excitation,
        regressor_condition,
        simulate_excitation,
        write_trajectory,
    )
    from .identification.fit import structure
    from .trajectories import Circle, joint_reference

    settings = ExcitationSettings(period=args.period, harmonics=args.harmonics,
                                  iterations=args.iterations, seed=args.seed)
    if args.simulate and Path(args.simulate).is_dir():
        raise ParameterError("--simulate", args.simulate, "a log file to write (a folder)")
    model, friction = _identification_model(args.model)
    regressor = ClosedChainRegressor(model, _friction_shape(None, friction))
    base = structure(regressor)
    design = design_excitation(regressor, base, friction, settings)
    path = write_trajectory(design.trajectory, args.duration, args.sample_period, args.out)
    t = (np.arange(settings.samples) * 2.0 / settings.samples)
    circle = joint_reference(Circle(), model.geometry, t)
    circle_cond = regressor_condition(regressor, base, circle.theta, circle.theta_dot,
                                      circle.theta_ddot)
    info = {"trajectory": design.trajectory.as_dict(), "duration_s": args.duration,
            "condition_number": design.condition_number,
            "condition_number_paper_circle": circle_cond,
            "base_parameters": base.rank,
            "peak_velocity_rad_s": design.peak_velocity.tolist(),
            "peak_torque_n_m": design.peak_torque.tolist(),
            "position_range_rad": design.position_range.tolist(), "limits": design.limits,
            "evaluations": design.evaluations}
    meta = path.with_suffix(".json")
    meta.write_text(json.dumps(info, indent=2) + "\n")
    print(f"wrote {path} and {meta}: condition number of the base regressor "
          f"{design.condition_number:.4g} (the paper's circle: {circle_cond:.3g}); peak "
          f"velocity {design.peak_velocity.max():.3g} rad/s, peak torque "
          f"{design.peak_torque.max():.3g} N m")
    if args.simulate:
        from .robot.model import DeltaModel
        from .robot.parameters import DeltaParameters

        if args.model in ("distributed", "lumped"):
            plant = DeltaModel.from_parameters(
                DeltaParameters().replace(payload_mass=args.payload), mass_model=args.model)
        elif args.payload:
            raise ParameterError("--payload", args.payload, "a model given by parameters "
                                                            "(distributed or lumped)")
        else:
            plant = model
        true_friction = friction.scaled(args.friction_scale)
        result = simulate_excitation(design.trajectory, plant, true_friction, args.duration,
                                     args.noise, args.seed, args.sample_period)
        log = result.write_joint_log(args.simulate, measured=not args.with_rates)
        print(f"wrote {log}: the excitation on the exact plant (payload {args.payload:g} kg, "
              f"friction x {args.friction_scale:g}, angle noise {args.noise:g} rad^2)")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from .identification.fit import IdentificationSettings, identify
    from .identification.outputs import write_identification
    from .io.logs import read_log

    out = _folder("--out", args.out)
    model, friction = _identification_model(args.model)
    shape = _friction_shape(args.friction_shape, friction)
    settings = IdentificationSettings(decimate=args.decimate, holdout=args.holdout,
                                      max_relative_std=args.max_rel_std,
                                      keep_nominal=args.keep_nominal, bounded=args.bounded)
    log = read_log(args.log, 3, args.time_unit)
    result = identify(log, model, friction, shape, settings)  # every check before a file
    paths = write_identification(result, model, out, _command_line(args))
    hold = ", ".join(f"{x:.3g}" for x in result.rms("holdout"))
    print(f"{result.base.rank} base parameters ({len(result.kept_nominal)} kept nominal); "
          f"held-out torque RMS error [{hold}] N m; condition number "
          f"{result.condition_number:.4g}")
    f = result.friction
    print("Coulomb " + ", ".join(f"{x:.4g}" for x in f.gamma4) + " N m; viscous "
          + ", ".join(f"{x:.4g}" for x in f.gamma6) + " N m s/rad")
    print(f"wrote {len(paths)} files to {out} (robot: {out / 'robot.toml'})")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from .study import load_config
    from .tuning import tune, write_tuning

    config = load_config(args.config)
    out = _folder("--out", args.out)
    params = tuple(p.strip() for p in args.params.split(",")) if args.params else None
    result = tune(config, args.controller, out, trials=args.trials, seeds=args.seeds,
                  workers=args.workers, storage=args.storage, objective=args.objective,
                  params=params, ranges=_parse_ranges(args.range), seed=args.seed,
                  progress=not args.quiet)
    paths = write_tuning(result, out, _command_line(args))
    best, half = result.best_error_ci()
    print(f"{args.controller}: {len(result.trials)} trials; last-second error {best:.3f} "
          f"± {half:.3f} mm tuned; with its own parameters {result.hand_rule_text()}")
    print("  " + ", ".join(f"{k} = {v:.4g}" for k, v in result.best_params.items()))
    print(f"wrote {len(paths)} files to {out} (fragment: {out / 'tuned.toml'})")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench.run import print_bench, run_bench, write_json

    if args.precision:
        from .bench.precision import precision_markdown, run_precision, targets, write_precision

        if not args.json:
            raise ParameterError("--precision", "without --json",
                                 "--json FILE for the points (the plot and tables go beside)")
        result = run_precision(rounds=args.rounds, mujoco=not args.no_mujoco,
                               drake=not args.no_drake)
        print(precision_markdown(result))
        for what, met, figure in targets(result):
            print(f"{'met' if met else 'NOT MET'}: {what}: {figure}")
        for path in write_precision(result, args.json):
            print(f"wrote {path}")
        return 0
    result = run_bench(rounds=args.rounds, full=args.full, mujoco=not args.no_mujoco)
    print_bench(result)
    if args.json:
        print(f"wrote {write_json(result, args.json)}")
    return 0


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .robot.urdf_writer import stale_urdfs, write_urdfs

    _folder("--out", args.out)
    if args.check:
        stale = stale_urdfs(args.out)
        for path in stale:
            print(f"{path} differs from the generator's output", file=sys.stderr)
        return 1 if stale else 0
    for path in write_urdfs(args.out):
        print(f"wrote {path}")
    return 0


def _cmd_kernel(args: argparse.Namespace) -> int:
    from .kernel.build import check_kernel, kernel_path

    ok, what = check_kernel()
    if ok:
        print(f"plant kernel ready: {what}")
        return 0
    print(f"delta-pin: the plant kernel is unavailable: {what}\n(expected at {kernel_path()}; "
          "runs will use the Python plant, 4-5x slower)", file=sys.stderr)
    return 1


# --- the parser -------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors that point at ``--help``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


class _Help(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help that shows every option's default."""


def _add_model_options(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """The options that choose the model, its known I and its friction."""
    p.add_argument("--model", default="distributed",
                   help=prefix + "distributed, lumped, a URDF (with loop_joint closures for "
                                 "a Delta; a serial arm otherwise) or a robot TOML ([robot], "
                                 "as identify writes)")
    p.add_argument("--joints", help=prefix + "comma-separated joint names of a serial URDF")
    p.add_argument("--inertia", help=prefix + "the known I: one value or one per joint "
                                              "[kg m^2]")
    p.add_argument("--friction", default=None,
                   help=prefix + "default (Table I), none, or a JSON file with gamma1..gamma6 "
                                 "(by default: a robot TOML's friction, else Table I)")


def _add_gain_options(p: argparse.ArgumentParser) -> None:
    """The observer gains whose conditions are checked."""
    p.add_argument("--lambda1", type=POSITIVE, default=50.0, help="observer gain l1")
    p.add_argument("--lambda2", type=POSITIVE, default=5000.0, help="observer gain l2")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``delta-pin``."""
    from . import __version__
    from .analysis.validation import TIME_UNITS
    from .reproduction.scenario import MIN_DURATION_S
    from .simulation.settings import SCHEMES
    from .study.runner import CONFIRM_ABOVE

    parser = _Parser(
        prog="delta-pin", formatter_class=_Help,
        description="Exact Delta robot dynamics through Pinocchio, and controller studies.")
    parser.add_argument("--version", action="version", version=f"delta-pin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def command(name: str, help: str, description: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=description, formatter_class=_Help)

    p = command("model-check", "check the Pinocchio model against independent formulas and "
                               "identities",
                "Check the reduced Pinocchio dynamics against the paper's closed-form model, "
                "pin.constraintDynamics and physical identities over random reachable "
                "states; exit 1 on failure.")
    p.add_argument("--samples", "-n", type=POSITIVE_INT, default=1000,
                   help="number of random states")
    p.add_argument("--seed", type=NATURAL_INT, default=0, help="random seed")
    p.add_argument("--out", default="out/model-check", help="output folder")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=_cmd_model_check)

    p = command("reproduce", "run the paper's scenario and write Figs. 4-9 and the report",
                "Run the paper's scenario on the exact plant: PD, the virtual sensor (both z2 "
                "forms, with and without noise, adaptive gain, k = 1, high kt) and computed "
                "torque; write fig4..fig9 (PNG, PDF), metrics.json, report.md, report.html "
                "and every run's data.")
    p.add_argument("--out", default="out/reproduce", help="output folder")
    p.add_argument("--duration", type=_number(float, lambda v: v >= MIN_DURATION_S,
                                              f"a duration >= {MIN_DURATION_S:g} s (the "
                                              "figures' 20 ms averages need it)"),
                   default=5.0, help="simulated time [s]")
    p.add_argument("--seed", type=NATURAL_INT, default=0, help="noise seed")
    p.add_argument("--noise", type=NON_NEGATIVE, default=1e-3,
                   help="noise variance on the measured angles [rad^2]")
    p.add_argument("--scheme", choices=SCHEMES, default="multirate",
                   help="the plant's integration scheme")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_reproduce)

    p = command("validate", "true zeta along a joint log, and how far the log's zeta_hat is "
                            "from it",
                "Compute the true lumped disturbance zeta = -(M~ theta_ddot + C theta_dot + G "
                "+ tau_F) along a log (CSV with a header or NPZ: t, theta_i, tau_i, optional "
                "theta_dot_i, theta_ddot_i, zeta_hat_i), the log's inverse-dynamics residual, "
                "rho of Eq. (8) and the gain conditions; write summary.json, zeta.csv and "
                "zeta.png.")
    p.add_argument("log", help="the log: CSV, NPZ, or a ROS 2 bag (a rosbag2 folder, .mcap "
                               "or .db3)")
    p.add_argument("--out", default="out/validate", help="output folder")
    _add_model_options(p)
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
    p.add_argument("--resample", action="store_true",
                   help="bags: put irregular stamps on a uniform grid (linear interpolation "
                        "at the median step) instead of refusing them")
    _add_gain_options(p)
    p.set_defaults(func=_cmd_validate)

    p = command("gains", "super-twisting gains against the paper's condition (15) and the "
                         "literature's",
                "For a disturbance bound rho (given, measured on a log, or on a simulated "
                "run), check a gain pair against Eq. (15), Levant (1998) and "
                "Davila-Fridman-Levant (2005), with the largest rho each tolerates, and the "
                "smallest gains that would do.")
    p.add_argument("--rho", type=POSITIVE, default=100.0, help="disturbance bound [rad/s^2]")
    p.add_argument("--log", help="measure rho on this log instead (see validate)")
    p.add_argument("--simulate", action="store_true",
                   help="measure rho on the paper's scenario instead")
    p.add_argument("--duration", type=_number(float, lambda v: v >= MIN_DURATION_S,
                                              f"a duration >= {MIN_DURATION_S:g} s"),
                   default=5.0, help="with --simulate [s]")
    _add_model_options(p, "with --log: ")
    _add_gain_options(p)
    p.set_defaults(func=_cmd_gains)

    p = command("compare", "run a comparison study under parameter mismatch",
                "Run the grid of a study file (studies/*.toml): every controller at every "
                "sweep level and Monte Carlo draw, each run stored as it finishes (an "
                "interrupted study resumes; SIGINT or SIGTERM stop it cleanly); then write "
                "results.csv, the figures and report.md/html.")
    p.add_argument("--config", required=True, help="the study's TOML file")
    p.add_argument("--out", default="out/compare", help="output folder")
    p.add_argument("--workers", type=POSITIVE_INT, default=1, help="local worker processes")
    p.add_argument("--scheduler", help="address of a Dask scheduler to run on instead")
    p.add_argument("--yes", action="store_true",
                   help=f"run a plan of more than {CONFIRM_ABOVE} runs")
    p.add_argument("--overwrite", action="store_true",
                   help="run in a folder that holds another study, replacing its records")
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
    p.set_defaults(func=_cmd_compare)

    p = command("animate", "a run as a 3D animation in one offline HTML page",
                "Write a self-contained HTML page (meshcat, no network) in which the robot's "
                "URDF visuals move through a run, with the reference path, the platform's "
                "path, play/pause and a time slider. RUN is a run's .npz/.json (reproduce's "
                "runs/) or a study's record (compare's runs/<id>.json: the run is simulated "
                "again from the folder's study.json).")
    p.add_argument("run", metavar="RUN", help="the run's .npz or .json (or its stem)")
    p.add_argument("--out", default="out/animation.html", help="the HTML file to write")
    p.add_argument("--fps", type=POSITIVE, default=50.0,
                   help="frames per second of simulated time [Hz]")
    p.add_argument("--model", help="the plant's model when the run's own cannot be rebuilt "
                                   "(distributed, lumped or a URDF)")
    p.add_argument("--screenshot", metavar="PNG",
                   help="also save a picture of the page's first frame (needs Chromium); "
                        "exit 1 if the page's scripts report an error")
    p.set_defaults(func=_cmd_animate)

    p = command("excite", "design a periodic excitation for identification",
                "Design a finite Fourier series per joint that starts at rest and minimises "
                "the condition number of the base regressor, within the joints' position "
                "limits, the motors' velocity and effort limits and the closures; write it "
                "as a CSV trajectory (and its design as JSON). --simulate also runs it on "
                "the exact plant and writes the log.")
    p.add_argument("--out", default="out/excitation.csv", help="the trajectory CSV")
    p.add_argument("--model", default="distributed",
                   help="distributed, lumped, a Delta URDF or a robot TOML")
    p.add_argument("--duration", type=POSITIVE, default=20.0, help="length [s]")
    p.add_argument("--period", type=POSITIVE, default=2.0, help="fundamental period [s]")
    p.add_argument("--harmonics", type=_number(int, lambda v: v >= 2, "an integer >= 2"),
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
    p.add_argument("--with-rates", action="store_true",
                   help="with --simulate: also log the true rates and accelerations")
    p.set_defaults(func=_cmd_excite)

    p = command("identify", "identify a Delta's inertial and friction parameters from a log",
                "Fit the base parameters of the closed-chain regressor (and the friction "
                "levels) to a joint log by weighted least squares, with their standard "
                "deviations and a held-out cross-validation; write the identified robot "
                "(identified.urdf, friction.json, robot.toml for compare and validate "
                "--model), base_parameters.csv, summary.json, residuals.png, report.md/html.")
    p.add_argument("log", help="the log (CSV or NPZ: t, theta_i, tau_i)")
    p.add_argument("--out", default="out/identify", help="output folder")
    p.add_argument("--model", default="distributed",
                   help="the nominal model: distributed, lumped, a Delta URDF or robot TOML")
    p.add_argument("--friction-shape", help="the fixed shape, e.g. 'gamma5=50,100,10' "
                                            "(default: the model's friction)")
    p.add_argument("--decimate", type=POSITIVE_INT, default=5,
                   help="fit every n-th sample")
    p.add_argument("--holdout", type=_number(float, lambda v: 0 <= v < 0.9,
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
    p.set_defaults(func=_cmd_identify)

    p = command("tune", "tune one controller of a study with Optuna, on an equal budget",
                "Tune a controller at the study's nominal point: last-second platform-error "
                "RMS averaged over K noise seeds shared by every trial (common random "
                "numbers), Optuna's seeded TPE sampler, the hand rule as the first trial. "
                "Trials are stored in an Optuna storage (a SQLite file in OUT by default), "
                "so an interrupted tuning resumes and --trials counts the total. Writes "
                "tuned.toml (a [controllers.<label>] fragment a study can include), "
                "trials.csv, figures and report.md/html.")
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
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_tune)

    p = command("bench", "speed against pin.constraintDynamics and MuJoCo",
                "Measure, side by side in one process: one plant evaluation against raw "
                "pin.constraintDynamics, DeltaModel.dynamics(), the 5 s paper scenario on the "
                "exact plant and on MuJoCo (real-time factors, closure violations), an "
                "open-loop cross-check and the peak memory of one run; --full adds a whole "
                "reproduce and the quick study on 1 and 2 workers.")
    p.add_argument("--json", help="also write the figures to this JSON file")
    p.add_argument("--rounds", type=POSITIVE_INT, default=5, help="interleaved repetitions")
    p.add_argument("--full", action="store_true", help="add reproduce and the quick study")
    p.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo figures")
    p.add_argument("--precision", action="store_true",
                   help="work-precision diagrams instead: every engine's error against its "
                        "cost over a ladder of settings (open loop 1 s, closed loop 5 s; "
                        "several minutes); needs --json")
    p.add_argument("--no-drake", action="store_true", help="with --precision: skip Drake")
    p.set_defaults(func=_cmd_bench)

    p = command("urdf", "write (or check) the URDFs generated from the parameters",
                "Write urdf/delta.urdf and urdf/delta_lumped.urdf from the Table II "
                "parameters, or with --check report stale files.")
    p.add_argument("--out", default="urdf", help="folder of the URDF files")
    p.add_argument("--check", action="store_true",
                   help="exit 1 when the files differ from the generator's output")
    p.set_defaults(func=_cmd_urdf)

    p = command("kernel", "build and check the compiled plant kernel ahead of time",
                "Build the C++ plant kernel if it is not cached (about a minute, once), verify "
                "the cached library's checksum and load it in a fresh process; exit 1 with "
                "the reason when it cannot be had (runs then use the Python plant). For "
                "images and CI.")
    p.set_defaults(func=_cmd_kernel)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``delta-pin`` with ``argv`` (``sys.argv[1:]`` when None); return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return int(exc.code or 0)
    args.argv = argv
    try:
        return int(args.func(args))
    except StudyInterrupted as exc:
        print(f"delta-pin: {exc}", file=sys.stderr)
        return exc.exit_status
    except DeltaPinError as exc:
        print(f"delta-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("delta-pin: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file that cannot be read or written: the user's to mend
        where = f" {exc.filename}" if exc.filename else ""
        print(f"delta-pin: error:{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2

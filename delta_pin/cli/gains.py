"""``delta-pin gains``: super-twisting gains against the paper's condition and the literature's."""

from __future__ import annotations

import argparse

from ..reproduction.scenario import MIN_DURATION_S
from .command import Command
from .options import POSITIVE, add_gain_options, add_model_options, number


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rho", type=POSITIVE, default=100.0, help="disturbance bound [rad/s^2]")
    p.add_argument("--log", help="measure rho on this log instead (see validate)")
    p.add_argument("--simulate", action="store_true",
                   help="measure rho on the paper's scenario instead")
    p.add_argument("--duration", type=number(float, lambda v: v >= MIN_DURATION_S,
                                             f"a duration >= {MIN_DURATION_S:g} s"),
                   default=5.0, help="with --simulate [s]")
    add_model_options(p, "with --log: ")
    add_gain_options(p)


def _rho(args: argparse.Namespace) -> tuple[float, str]:
    """Rho and where it came from: given, measured on a log, or on the paper's scenario."""
    if args.log is not None:
        from ..analysis.validation import measured_rho
        from ..robot.loading import load_friction, load_model

        model = load_model(args.model, args.joints, args.inertia)
        friction = load_friction(args.friction, int(model.known_inertia.shape[0]), args.model)
        return measured_rho(args.log, model, friction), f"measured on {args.log}"
    if args.simulate:
        from ..reproduction.scenario import scenario_rho

        return scenario_rho(args.duration), (f"measured on the paper's scenario "
                                             f"({args.duration:g} s, virtual sensor)")
    return args.rho, "given"


def _run(args: argparse.Namespace) -> int:
    from ..observers.gain_conditions import assess_gains, levant_2003_setting

    rho, origin = _rho(args)
    print(f"rho = {rho:.6g} rad/s^2 ({origin}); gains l1 = {args.lambda1:g}, "
          f"l2 = {args.lambda2:g}")
    l1_rec, l2_rec = levant_2003_setting(rho)
    print(f"Levant's setting for this rho (Levant 2003; Seeber and Horn 2017): "
          f"l1 = {l1_rec:.4g}, l2 = {l2_rec:.4g}\n")
    print(f"{'condition':<14}{'holds':>7}{'rho_max':>12}{'margin':>9}"
          f"{'min l2 at l1':>15}{'min l1 at l2':>15}  source")

    def fmt(x: float | None) -> str:
        return "none" if x is None else f"{x:.4g}"

    for a in assess_gains(args.lambda1, args.lambda2, rho):
        print(f"{a.condition:<14}{'yes' if a.holds else 'no':>7}{a.rho_max:>12.4g}"
              f"{a.margin:>9.3g}{fmt(a.min_lambda2_for_lambda1):>15}"
              f"{fmt(a.min_lambda1_for_lambda2):>15}  {a.source}")
    print("\nmargin = rho_max / rho; each condition assumes |zeta / I| <= rho (Eq. (8)).")
    return 0


COMMAND = Command(
    "gains", "super-twisting gains against the paper's condition (15) and the literature's",
    "For a disturbance bound rho (given, measured on a log, or on a simulated run), check a "
    "gain pair against Eq. (15), Levant (1998) and Davila-Fridman-Levant (2005), with the "
    "largest rho each tolerates, and the smallest gains that would do.", _arguments, _run)

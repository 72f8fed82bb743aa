"""Monte Carlo over seeds of the known-robot fit (``--parameters payload,friction``).

In the spirit of BIRDy (Leboutet et al. 2021): for each log kind (a designed excitation
under computed torque, a pick-and-place cycle under PD), noise variance and log length,
the same robot (0.3 kg on the platform, friction 1.5 x Table I) is logged under several
noise seeds and identified against the nominal robot, by weighted least squares (wls)
and by instrumental variables (iv: the identified robot simulated in the log's own
closed loop). Printed per cell: the payload's
and friction levels' errors (median and worst over seeds), the fit's own standard
deviation beside the seed-to-seed spread, and how often the 95% intervals cover the truth.

    python benchmarks/identification_payload.py [--seeds 40] [--kinds excitation,pick_and_place]
        [--noise 0,1e-8,1e-6] [--durations 20] [--methods wls,iv] [--angle-factors 4]
        [--json out.json]

``--angles true`` logs the plant's own angles while the controller still sees the noisy
ones (what the noise does in the loop, without what it does in the log).
``--angle-factors 2,4,6,8`` fits every log with the angles' filter at each of these
multiples of the parallel cut-off (the rule's ANGLE_FACTOR is 4): the sweep that chose it.
``--rate-factors 2,none`` fits every log with the rates differenced from angles filtered
at each multiple (``ParallelFilter.rate_factor``; none: the angles' own filter).
    python benchmarks/identification_payload.py --table out.json [more.json ...]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from delta_pin import DeltaModel, DeltaParameters, FrictionParameters
from delta_pin.identification.filtering import ANGLE_FACTOR, ParallelFilter
from delta_pin.identification.payload import (
    PayloadSettings,
    identify_payload,
    identify_payload_iv,
)
from delta_pin.identification.production import simulate_production
from delta_pin.io.logs import JointLog

PAYLOAD = 0.3
FRICTION = FrictionParameters().scaled(1.5)


def _excitation_logger(truth):
    from delta_pin.identification.excitation import ExcitationSettings, simulate_excitation
    from delta_pin.identification.workflow import designed_excitation

    _, _, design = designed_excitation(DeltaModel.from_parameters(), FrictionParameters(),
                                       ExcitationSettings())

    def log(duration: float, noise: float, seed: int, robot=truth, friction=FRICTION,
            true_angles: bool = False) -> JointLog:
        run = simulate_excitation(design.trajectory, robot, friction, duration, noise, seed)
        return JointLog(run.t, run.theta if true_angles else run.theta_measured, run.tau)

    return log


def _robot(payload: float) -> DeltaModel:
    return DeltaModel.from_parameters(DeltaParameters().replace(payload_mass=max(payload, 0)))


def _cell(fits: list) -> dict:
    payload = np.array([f.payload_mass for f in fits])
    err = (payload / PAYLOAD - 1) * 100
    coul = np.array([(np.array(f.friction.gamma4) / np.array(FRICTION.gamma4) - 1) * 100
                     for f in fits])
    visc = np.array([(np.array(f.friction.gamma6) / np.array(FRICTION.gamma6) - 1) * 100
                     for f in fits])
    covered = [f.interval("payload_mass")[0] <= PAYLOAD <= f.interval("payload_mass")[1]
               for f in fits]
    covered_iid = [abs(f.payload_mass - PAYLOAD) <= 1.959964 * f.std_iid[0] for f in fits]
    return {"seeds": len(fits),
            "payload_error_pct_median": float(np.median(err)),
            "payload_error_pct_worst": float(err[np.argmax(np.abs(err))]),
            "coulomb_error_pct_worst": float(np.max(np.abs(coul))),
            "viscous_error_pct_worst": float(np.max(np.abs(visc))),
            "payload_std_fit_kg_median": float(np.median([f.std[0] for f in fits])),
            "payload_std_white_kg_median": float(np.median([f.std_iid[0] for f in fits])),
            "payload_spread_kg": float(np.std(payload, ddof=1)) if len(fits) > 1 else None,
            "rate_factor_used": float(np.median([f.plan.rate_cutoff_hz / f.plan.cutoff_hz
                                                 for f in fits])),
            "coverage_95": float(np.mean(covered)),
            "coverage_95_white": float(np.mean(covered_iid))}


def _rates(row: dict) -> str:
    """The rates' own cut-off, where they had one (set, or the rule's on a noisy log)."""
    used = row.get("rate_factor_used", row.get("rate_factor"))
    if used is None or used == row.get("angle_factor", 2.0):
        return ""
    return f" (rates {used:g} ×{', the rule' if row.get('rate_factor') is None else ''})"


def markdown(rows: list[dict]) -> str:
    """The cells as the docs' table."""
    lines = ["| log | method | angles' cut-off | noise [rad²] | seeds | payload error, median "
             "(worst) | Coulomb, viscous worst | payload σ: fit, white, seed spread [g] | "
             "95% coverage (white) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        spread = "-" if r["payload_spread_kg"] is None else f"{1e3 * r['payload_spread_kg']:.2g}"
        lines.append(
            f"| {r['kind'].replace('_', ' ')} {r['duration_s']:g} s"
            f"{', true angles' if r.get('angles') == 'true' else ''} | {r.get('method', 'wls')} | "
            f"{r.get('angle_factor', 2.0):g} ×{_rates(r)} | {r['noise_rad2']:g} | {r['seeds']} | "
            f"{r['payload_error_pct_median']:+.2f}% "
            f"({r['payload_error_pct_worst']:+.2f}%) | {r['coulomb_error_pct_worst']:.2g}%, "
            f"{r['viscous_error_pct_worst']:.2g}% | {1e3 * r['payload_std_fit_kg_median']:.2g}, "
            f"{1e3 * r['payload_std_white_kg_median']:.2g}, {spread} | "
            f"{100 * r['coverage_95']:.0f}% ({100 * r['coverage_95_white']:.0f}%) |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--kinds", default="excitation,pick_and_place")
    parser.add_argument("--noise", default="0,1e-8,1e-6")
    parser.add_argument("--durations", default="20")
    parser.add_argument("--methods", default="wls,iv")
    parser.add_argument("--angle-factors", default=str(ANGLE_FACTOR),
                        help="the angles' cut-off over the parallel one, one fit each")
    parser.add_argument("--rate-factors", default="none",
                        help="the rates' own cut-off over the parallel one (none: the "
                        "angles' filter), one fit each")
    parser.add_argument("--angles", choices=("measured", "true"), default="measured",
                        help="log the measured angles (a robot's log) or the plant's own "
                        "(a diagnostic: the controller still sees the noise)")
    parser.add_argument("--json", default=None)
    parser.add_argument("--table", nargs="+", default=None,
                        help="print the Markdown table of these JSON files and stop")
    args = parser.parse_args()
    if args.table:
        rows = [r for name in args.table for r in json.loads(open(name).read())]
        print(markdown(rows))
        return
    truth = DeltaModel.from_parameters(DeltaParameters().replace(payload_mass=PAYLOAD))
    nominal = DeltaModel.from_parameters()
    def production(duration, noise, seed, robot=truth, friction=FRICTION, true_angles=False):
        return simulate_production(robot, friction, duration, noise, seed,
                                   true_angles=true_angles)

    loggers = {"pick_and_place": production}
    kinds = args.kinds.split(",")
    if "excitation" in kinds:
        loggers["excitation"] = _excitation_logger(truth)
    factors = [float(x) for x in args.angle_factors.split(",")]
    rate_factors = [None if x == "none" else float(x) for x in args.rate_factors.split(",")]
    rows = []
    for kind in kinds:
        for duration in (float(x) for x in args.durations.split(",")):
            for noise in (float(x) for x in args.noise.split(",")):
                logger = loggers[kind]

                def loop(payload, friction, logger=logger, duration=duration):
                    return logger(duration, 0.0, 0, _robot(payload), friction)

                fitters = {
                    "wls": lambda log, s: identify_payload(log, nominal, FrictionParameters(),
                                                           settings=s),
                    "iv": lambda log, s, loop=loop: identify_payload_iv(
                        log, nominal, FrictionParameters(), loop, settings=s)}
                start = time.perf_counter()
                logs = [logger(duration, noise, seed, true_angles=args.angles == "true")
                        for seed in range(args.seeds)]
                logged = time.perf_counter() - start
                for method in args.methods.split(","):
                    for factor, rate in ((f, r) for f in factors for r in rate_factors):
                        start = time.perf_counter()
                        settings = PayloadSettings(filtering=ParallelFilter(
                            angle_factor=factor, rate_factor=rate))
                        fits = [fitters[method](log, settings) for log in logs]
                        cell = {"kind": kind, "method": method, "duration_s": duration,
                                "noise_rad2": noise, "angle_factor": factor,
                                "rate_factor": rate, "angles": args.angles, **_cell(fits),
                                "seconds": time.perf_counter() - start + logged}
                        rows.append(cell)
                        print(json.dumps(cell), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()

"""The worked example of identification, end to end, with its figures.

Its table is in docs/explanation/identification.md.

A Delta whose platform carries 0.3 kg and whose friction is 1.5 times Table I's is driven
along a designed excitation for 20 s at 1 kHz, its angles logged with noise of variance
1e-8 rad^2. The log is identified against the nominal Table II/I model, and the
validator's zeta along the run's true states is computed with the identified model and
with the nominal one, against the simulator's true zeta.

    python benchmarks/identification_example.py [--out DIR] [--noise VAR] [--seed N]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from delta_pin import DeltaModel, DeltaParameters, FrictionParameters
from delta_pin.analysis.validation import validate
from delta_pin.identification import ClosedChainRegressor, FrictionShape
from delta_pin.identification.excitation import (
    ExcitationSettings,
    design_excitation,
    regressor_condition,
    simulate_excitation,
)
from delta_pin.identification.fit import IdentificationSettings, identify, structure
from delta_pin.identification.outputs import write_identification
from delta_pin.identification.payload import identify_payload
from delta_pin.io.logs import JointLog
from delta_pin.trajectories import Circle, joint_reference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="out/identification_example")
    parser.add_argument("--noise", type=float, default=1e-8)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args()
    out = Path(args.out)
    start = time.perf_counter()
    nominal, friction = DeltaModel.from_parameters(), FrictionParameters()
    regressor = ClosedChainRegressor(nominal, FrictionShape.of(friction))
    base = structure(regressor)
    design = design_excitation(regressor, base, friction, ExcitationSettings())
    t = np.arange(60) * 2.0 / 60
    circle = joint_reference(Circle(), nominal.geometry, t)
    circle_cond = regressor_condition(regressor, base, circle.theta, circle.theta_dot,
                                      circle.theta_ddot)
    truth = DeltaModel.from_parameters(DeltaParameters().replace(payload_mass=0.3))
    true_friction = friction.scaled(1.5)
    run = simulate_excitation(design.trajectory, truth, true_friction, args.duration,
                              args.noise, args.seed)
    log = JointLog(run.t, run.theta_measured, run.tau)
    # The base set physically consistent (an identified URDF needs every body to exist),
    # and the payload from the known-robot fit (in the base set the platform's mass is
    # grouped with rod inertias).
    result = identify(log, nominal, friction, base=base,
                      settings=IdentificationSettings(method="consistent"))
    write_identification(result, nominal, out, "benchmarks/identification_example.py")
    known = identify_payload(log, nominal, friction)
    payload, payload_std = known.payload_mass, float(known.std[0])
    identified = DeltaModel.from_urdf(out / "identified.urdf")
    exact = JointLog(run.t, run.theta, run.tau, run.theta_dot, run.theta_ddot)
    errors = {}
    for name, model, fr in (("identified", identified, result.friction),
                            ("nominal", nominal, friction)):
        zeta = validate(exact, model, fr).zeta
        errors[name] = float(np.sqrt(np.mean((zeta - run.zeta) ** 2)))
    figures = {
        "condition_number_excitation": design.condition_number,
        "condition_number_paper_circle": circle_cond,
        "base_parameters": base.rank,
        "kept_nominal": len(result.kept_nominal),
        "payload_kg": payload, "payload_std_kg": payload_std,
        "payload_interval_95_kg": list(known.interval("payload_mass")),
        "coulomb_n_m": list(result.friction.gamma4), "coulomb_true_n_m": list(true_friction.gamma4),
        "viscous": list(result.friction.gamma6), "viscous_true": list(true_friction.gamma6),
        "torque_rms_fit_n_m": result.rms("fit").tolist(),
        "torque_rms_holdout_n_m": result.rms("holdout").tolist(),
        "zeta_rms_error_identified_n_m": errors["identified"],
        "zeta_rms_error_nominal_n_m": errors["nominal"],
        "seconds": time.perf_counter() - start,
    }
    (out / "example.json").write_text(json.dumps(figures, indent=2) + "\n")
    for key, value in figures.items():
        print(f"{key:32} {value}")


if __name__ == "__main__":
    main()

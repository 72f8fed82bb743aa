"""Cost of DeltaModel.dynamics() and forward_dynamics() beside raw pin.constraintDynamics.

All three are timed in the same process, interleaved over several rounds, so that the
printed ratios are robust to a noisy machine. Run: python benchmarks/bench_model.py
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np
import pinocchio as pin

from delta_pin import DeltaModel
from delta_pin.bench.run import per_call
from delta_pin.robot.model_check import random_states


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()

    model = DeltaModel.from_parameters()
    states = random_states(model.geometry, 50, np.random.default_rng(0))
    full = [model.full_state(t, w) for t, w, _ in states]
    tau_tree = [np.zeros(model.model.nv) for _ in states]
    for tt, (_, _, tau) in zip(tau_tree, states, strict=True):
        tt[model.idx_act] = tau
    raw_args = [(model.model, model.constraint_data_tree, s.q, s.v, tt, model.constraint_models,
                 model.constraint_datas, model.proximal_settings)
                for s, tt in zip(full, tau_tree, strict=True)]
    dyn_args = [(t, w) for t, w, _ in states]
    fd_args = [(t, w, tau) for t, w, tau in states]
    # Consecutive states are far apart, so every call pays a cold assembly solve; a
    # simulator's calls are warm-started. Time both.
    warm_args = [(states[0][0] + 1e-3 * k, states[0][1]) for k in range(50)]

    rows: dict[str, list[float]] = {"constraintDynamics": [], "dynamics_cold": [],
                                    "dynamics_warm": [], "forward_dynamics_cold": []}
    for _ in range(args.rounds):
        rows["constraintDynamics"].append(per_call(pin.constraintDynamics, raw_args, 40))
        rows["dynamics_cold"].append(per_call(model.dynamics, dyn_args, 2))
        rows["dynamics_warm"].append(per_call(model.dynamics, warm_args, 2))
        rows["forward_dynamics_cold"].append(per_call(model.forward_dynamics, fd_args, 2))
    med = {k: statistics.median(v) for k, v in rows.items()}
    floor = med["constraintDynamics"]
    print(f"{'call':<28}{'median [us]':>12}{'spread [us]':>13}{'ratio':>8}")
    for k, v in rows.items():
        print(f"{k:<28}{med[k] * 1e6:>12.1f}{(max(v) - min(v)) * 1e6:>13.1f}"
              f"{med[k] / floor:>8.1f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({k: {"median_s": med[k], "ratio_to_constraint_dynamics": med[k] / floor}
                       for k in rows}, fh, indent=2)


if __name__ == "__main__":
    main()

"""What MuJoCo's friction costs per step: in its compiled callback against from Python.

Run: python benchmarks/mujoco_friction_cost.py. Two MuJoCo plants at 0.25 ms (the precision
bench's cheapest setting that reaches 1e-4 rad), the same state and torques, 2 ms periods
timed through ``advance`` in interleaved rounds; prints microseconds per MuJoCo step and
the ratio. Needs the ``bench`` extra.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from delta_pin import DeltaModel
from delta_pin.bench.mujoco_plant import MujocoPlant


def main(rounds: int = 7, periods: int = 500) -> None:
    model = DeltaModel.from_parameters()
    state = model.full_state(np.array([0.1, 0.2, -0.1]), np.array([0.5, -0.3, 0.2]))
    tau = np.array([0.3, -0.2, 0.1])
    plants = {way: MujocoPlant(model, timestep=2.5e-4, friction_in=way)
              for way in ("compiled", "python")}
    steps = periods * 8
    per_step: dict[str, list[float]] = {way: [] for way in plants}
    for _ in range(rounds):
        for way, plant in plants.items():
            plant.set_state(state.q, state.v)
            q, v = state.q, state.v
            start = time.perf_counter()
            for _ in range(periods):
                out = plant.advance(q, v, tau, 2e-3)
                q, v = out.q, out.v
            per_step[way].append((time.perf_counter() - start) / steps)
    med = {way: statistics.median(t) for way, t in per_step.items()}
    for way, t in med.items():
        print(f"friction {way:<9} {t * 1e6:6.2f} us per MuJoCo step (its period's glue included)")
    print(f"python / compiled: {med['python'] / med['compiled']:.2f}x; "
          f"the Python friction adds {(med['python'] - med['compiled']) * 1e6:.2f} us a step")


if __name__ == "__main__":
    main()

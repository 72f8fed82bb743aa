"""Where a 2 ms period of the precision bench's open-loop replay goes, on our plant.

Run: python benchmarks/replay_parts.py. The replay's torques (1 s, 2 ms periods) fed
straight to the compiled plant by the multirate and the multistep scheme, in interleaved
rounds: microseconds per period inside the kernel (its own clock), around it in Python
(the ``advance_multirate`` call less the kernel's share), and the nodes a period; then the
simulator's closed-form singularity guard (``DeltaGeometry.check_conditioning``), which
runs every 20 samples. Prints medians over the rounds.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from delta_pin import DeltaModel
from delta_pin.bench.crosscheck import replay_torques
from delta_pin.simulation.native import NativePlant

PERIOD = 2e-3


def main(rounds: int = 7) -> None:
    model = DeltaModel.from_parameters()
    torques = replay_torques(model, 1.0, PERIOD)
    start = model.full_state(np.zeros(3))
    schemes = {"multirate": False, "multistep": True}
    rows: dict[str, list[tuple[float, float, float]]] = {name: [] for name in schemes}
    for _ in range(rounds):
        for name, extrapolate in schemes.items():
            plant = NativePlant(model)
            q, v = start.q, start.v
            t0 = time.perf_counter()
            for tau in torques:
                out = plant.advance_multirate(q, v, tau, PERIOD, 1, 4, 16, 3.0, 0.5, extrapolate)
                q, v = out.q, out.v
            wall = (time.perf_counter() - t0) / len(torques)
            kernel = plant.kernel_seconds / len(torques)
            rows[name].append((kernel, wall - kernel, plant.evaluations / len(torques)))
    for name, values in rows.items():
        kernel, python, nodes = (statistics.median(v[i] for v in values) for i in range(3))
        print(f"{name:<9}  kernel {kernel * 1e6:5.2f} us  Python around it {python * 1e6:5.2f} us"
              f"  nodes {nodes:.2f} a period")
    theta, geometry = np.array([0.1, 0.2, -0.1]), model.geometry  # as the simulator binds it
    platform = geometry.forward_kinematics(theta)
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(1000):
            geometry.check_conditioning(theta, platform)
        times.append((time.perf_counter() - t0) / 1000)
    print(f"check_conditioning  {statistics.median(times) * 1e6:5.1f} us a call "
          f"(every 20 samples)")


if __name__ == "__main__":
    main()

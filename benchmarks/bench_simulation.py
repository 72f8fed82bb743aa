"""Real-time factor of the 5 s paper scenario, beside the plant's raw constraintDynamics.

Run: python benchmarks/bench_simulation.py. Prints, measured in one process: the wall time
of the PD-only and virtual-sensor runs (default plant: the multirate scheme), of PD on the
RK4 scheme, their real-time factors, and the cost of one Python-plant RK4 step against raw
pin.constraintDynamics calls.
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import numpy as np
import pinocchio as pin

from delta_pin import DeltaModel
from delta_pin.controllers import PDController, VirtualSensorController
from delta_pin.simulation.plant import ClosedChainPlant
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate
from delta_pin.trajectories import Circle, joint_reference


def main(rounds: int = 3) -> None:
    model = DeltaModel.from_parameters()
    settings = SimulationSettings()
    ref = joint_reference(Circle(), model.geometry, settings.times())
    plant = ClosedChainPlant(model)
    state = model.full_state(np.array([0.1, 0.2, -0.1]), np.array([0.5, -0.3, 0.2]))
    tau = np.array([0.1, 0.2, 0.3])
    tau_tree = np.zeros(model.model.nv)
    coarse = dataclasses.replace(settings, scheme="rk4")
    rows: dict[str, list[float]] = {"pd_only": [], "virtual_sensor": [], "pd_only_rk4": [],
                                    "rk4_step": [], "constraintDynamics": []}
    for _ in range(rounds):
        def sensor():
            return VirtualSensorController(model.known_inertia)

        for name, make in (("pd_only", PDController), ("virtual_sensor", sensor)):
            start = time.perf_counter()
            simulate(model, make(), ref, settings)
            rows[name].append(time.perf_counter() - start)
        start = time.perf_counter()
        simulate(model, PDController(), ref, coarse)
        rows["pd_only_rk4"].append(time.perf_counter() - start)
        start = time.perf_counter()
        for _ in range(2000):
            plant.step(state.q, state.v, tau, 5e-4)
        rows["rk4_step"].append((time.perf_counter() - start) / 2000)
        start = time.perf_counter()
        for _ in range(8000):
            pin.constraintDynamics(model.model, model.constraint_data_tree, state.q, state.v,
                                   tau_tree, model.constraint_models, model.constraint_datas,
                                   model.proximal_settings)
        rows["constraintDynamics"].append((time.perf_counter() - start) / 8000)
    med = {k: statistics.median(v) for k, v in rows.items()}
    backend = simulate(model, PDController(), ref, settings).config["plant_backend"]
    print(f"plant backend: {backend}")
    for name in ("pd_only", "virtual_sensor", "pd_only_rk4"):
        print(f"{name:<16} {med[name]:6.2f} s for {settings.duration:g} s simulated: "
              f"real-time factor {settings.duration / med[name]:5.1f}")
    print(f"RK4 step {med['rk4_step'] * 1e6:6.1f} us = "
          f"{med['rk4_step'] / med['constraintDynamics']:.1f} x constraintDynamics "
          f"({med['constraintDynamics'] * 1e6:.1f} us)")


if __name__ == "__main__":
    main()

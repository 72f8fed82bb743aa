"""How far the standard-z2 virtual sensor's figures can be trusted across plant settings.

Run: python benchmarks/standard_z2_sensitivity.py
The standard z2 switches zeta_hat = +-I lambda2 on the sign of a noisy error every sample,
so the closed loop is discontinuous in the state. Prints, for the paper's 5 s noisy run
on six plant settings, the platform error RMS (whole run and last second) and theta(5 s)'s
distance from the finest plant (multirate, 8 intervals per sample).
"""

import dataclasses

import numpy as np

from delta_pin import DeltaModel
from delta_pin.analysis.metrics import compute_metrics
from delta_pin.controllers import VirtualSensorController
from delta_pin.observers import ObserverGains
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate
from delta_pin.trajectories import Circle, joint_reference

model = DeltaModel.from_parameters()
base = SimulationSettings()
ref = joint_reference(Circle(), model.geometry, base.times())
plants = {"multirate, 1 interval": base,
          "multirate, 2 intervals": dataclasses.replace(base, substeps=2),
          "multirate, 4 intervals": dataclasses.replace(base, substeps=4),
          "multirate, 8 intervals": dataclasses.replace(base, substeps=8),
          "rk4, 4 steps": dataclasses.replace(base, scheme="rk4"),
          "rk4, 16 steps": dataclasses.replace(base, scheme="rk4", substeps=16)}
results = {}
for name, settings in plants.items():
    controller = VirtualSensorController(model.known_inertia,
                                         observer=ObserverGains(z2_form="standard"))
    results[name] = simulate(model, controller, ref, settings)
finest = results["multirate, 8 intervals"].theta[-1]
for name, r in results.items():
    m = compute_metrics(r)
    print(f"{name:<24} platform error RMS {m.ee_error_rms_mm:6.2f} mm, last second "
          f"{m.ee_error_rms_last_second_mm:6.2f} mm, theta(5 s) off the finest by "
          f"{np.max(np.abs(r.theta[-1] - finest)):.1e} rad")

"""The default plant of each scheme against a fine RK4 reference, on the 5 s PD run.

Run: python benchmarks/against_fine_rk4.py [NOISE_VARIANCE]
(default 1e-3, the paper's). The reference is the rk4 scheme at 32 steps per 1 ms sample
(31.25 us), each step in the friction band redone as 4 (7.8 us). Prints how far theta(5 s)
of the default multirate and rk4 plants lies from it.
"""

import dataclasses
import sys

import numpy as np

from delta_pin import DeltaModel
from delta_pin.controllers import PDController
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate
from delta_pin.trajectories import Circle, joint_reference

noise = float(sys.argv[1]) if len(sys.argv) > 1 else 1e-3
model = DeltaModel.from_parameters()
base = SimulationSettings(noise_variance=noise)
ref = joint_reference(Circle(), model.geometry, base.times())
fine = dataclasses.replace(base, scheme="rk4", substeps=32, friction_refine=4)
gold = simulate(model, PDController(), ref, fine).theta[-1]
for scheme in ("multirate", "rk4"):
    r = simulate(model, PDController(), ref, dataclasses.replace(base, scheme=scheme))
    print(f"default {scheme:<9} plant: theta(5 s) within "
          f"{np.max(np.abs(r.theta[-1] - gold)):.2e} rad of RK4 at 7.8 us in the band")

"""Step-halving convergence of the plant on the 5 s PD-only paper scenario.

Run: python benchmarks/step_convergence.py [NOISE_VARIANCE]   (default 1e-3; 0 for none)
Prints, for 2, 4, 8 and 16 RK4 steps per 1 ms sample (each refined 4-fold in the friction
band, so the refined step halves too), the largest closure residual before a projection
and the change of theta at the end against the previous (twice coarser) plant.
"""

import sys

import numpy as np

from delta_pin import DeltaModel
from delta_pin.controllers import PDController
from delta_pin.simulation.simulator import SimulationSettings, simulate
from delta_pin.trajectories import Circle, joint_reference

noise = float(sys.argv[1]) if len(sys.argv) > 1 else 1e-3
model = DeltaModel.from_parameters()
ref = joint_reference(Circle(), model.geometry, SimulationSettings().times())
previous = None
for substeps in (2, 4, 8, 16):
    r = simulate(model, PDController(), ref, SimulationSettings(substeps=substeps,
                                                                friction_refine=4,
                                                                noise_variance=noise))
    change = "-" if previous is None else f"{np.max(np.abs(r.theta[-1] - previous)):.2e} rad"
    print(f"substeps {substeps:2d} (h = {1e3 * 1e-3 / substeps:.4f} ms, refined "
          f"{1e3 * 1e-3 / substeps / 4:.4f} ms): closure residual "
          f"{np.max(r.closure_residual):.2e} m, change of final theta {change}")
    previous = r.theta[-1]

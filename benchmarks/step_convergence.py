"""Step-halving convergence of the plant on the 5 s PD-only paper scenario.

Run: python benchmarks/step_convergence.py [NOISE_VARIANCE] [SCHEME]
(defaults 1e-3 and multirate; NOISE_VARIANCE 0 for none, SCHEME rk4 for the other scheme).
Prints, for each plant step (multirate: 1, 2, 4 and 8 intervals per 1 ms sample, the fine
friction steps halving with them; rk4: 2, 4, 8 and 16 steps, each refined 4-fold in the
friction band), the largest closure residual the run logged, the dynamics evaluations
per sample (multirate: nodes; rk4: constraintDynamics calls), and the change of theta at
the end against the previous (twice coarser) plant.
"""

import dataclasses
import sys

import numpy as np

from delta_pin import DeltaModel, FrictionParameters
from delta_pin.controllers import PDController
from delta_pin.simulation.plants import make_plant
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate
from delta_pin.trajectories import Circle, joint_reference

noise = float(sys.argv[1]) if len(sys.argv) > 1 else 1e-3
scheme = sys.argv[2] if len(sys.argv) > 2 else "multirate"
model = DeltaModel.from_parameters()
base = SimulationSettings(noise_variance=noise, scheme=scheme)
ref = joint_reference(Circle(), model.geometry, base.times())
previous = None
for substeps in ((1, 2, 4, 8) if scheme == "multirate" else (2, 4, 8, 16)):
    settings = dataclasses.replace(base, substeps=substeps)
    plant, _ = make_plant(model, FrictionParameters(), settings.backend)
    r = simulate(model, PDController(), ref, settings, plant=plant)
    change = "-" if previous is None else f"{np.max(np.abs(r.theta[-1] - previous)):.2e} rad"
    per_sample = getattr(plant, "evaluations", 0) / r.n
    print(f"{scheme} substeps {substeps:2d} (h = {1e3 * 1e-3 / substeps:.4f} ms): closure "
          f"residual {np.max(r.closure_residual):.2e} m, {per_sample:.1f} dynamics "
          f"evaluations per sample, change of final theta {change}")
    previous = r.theta[-1]

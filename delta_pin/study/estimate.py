"""A study's first estimate of a run's cost, measured on this machine before any run.

Before a study has stored a run, its plan needs a run's cost to state how long it will
take and to set the run timeout. A fixed guess went stale as the loop got faster (a
study's "15x real time" was half the truth after the compiled loop landed); a short run
measured here does not: :data:`PROBE_DURATION_S` of the paper's scenario under PD on the
plant the study will use, timed once per process (the second of two runs: the first pays
for loading). Controllers that cost more than PD (computed torque in the Python loop)
take longer; the stored runs' median replaces the probe as soon as there is one.
"""

from __future__ import annotations

import functools
import time

#: The probe's simulated length [s].
PROBE_DURATION_S = 0.5


@functools.cache
def measured_real_time_factor(backend: str) -> float | None:
    """Simulated over wall seconds of the probe on ``backend`` ("native" or "python").

    None when the probe cannot run (the caller keeps its guess).
    """
    from ..controllers.pd import PDController
    from ..exceptions import DeltaPinError
    from ..robot.model import DeltaModel
    from ..robot.parameters import FrictionParameters
    from ..simulation.settings import SimulationSettings
    from ..simulation.simulator import simulate
    from ..trajectories import Circle, joint_reference

    try:
        plant = DeltaModel.from_parameters()
        settings = SimulationSettings(duration=PROBE_DURATION_S, seed=0,
                                      backend=backend)
        reference = joint_reference(Circle(), plant.geometry, settings.times())
        for _ in range(2):  # the first pays for loading and caches, not for the runs
            start = time.perf_counter()
            simulate(plant, PDController(), reference, settings, FrictionParameters())
            seconds = time.perf_counter() - start
        return PROBE_DURATION_S / max(seconds, 1e-9)
    except (DeltaPinError, TypeError, ValueError):
        return None

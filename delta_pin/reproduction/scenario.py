"""The paper's scenario on the exact plant: the runs behind Figs. 4-9 and the claims table.

Every run uses the distributed (ground-truth) plant with Table I friction, the circle of
docs/reading-the-paper.md, T = 1 ms and the Section 6 gains; they differ only in the controller
and the noise. A run that fails is recorded with its error and what it logged; the others
go on.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..analysis.metrics import RunMetrics, compute_metrics
from ..controllers import Controller, ControllerContext, named_spec
from ..controllers.catalogue import HIGH_KT
from ..exceptions import ParameterError, SimulationError
from ..observers import ObserverGains
from ..robot.model import DeltaModel
from ..robot.parameters import DeltaParameters, FrictionParameters
from ..simulation.result import SimulationResult
from ..simulation.settings import SimulationSettings
from ..simulation.simulator import simulate
from ..trajectories import Circle, joint_reference

#: The shortest scenario the figures can be drawn from [s]: Fig. 4's 20 ms moving average
#: and the transient windows need a few dozen samples.
MIN_DURATION_S = 0.05


@dataclass(frozen=True)
class RunSpec:
    """One run of the reproduction: its name, what it shows, its controller and its noise.

    ``controller`` is a label of :data:`delta_pin.controllers.NAMED`, the one source of the
    paper's controllers (a study names the same labels).
    """

    name: str
    description: str
    controller: str
    noisy: bool = True

    def build(self, context: ControllerContext) -> Controller:
        """The run's controller, built as a study would build its label."""
        return named_spec(self.controller).build(context)


#: The 3D animation of the virtual-sensor run, beside the report (and inside report.html).
ANIMATION_FILE = "virtual_sensor_animation.html"


def paper_runs() -> list[RunSpec]:
    """The runs of the reproduction, in the order they are reported."""
    return [
        RunSpec("pd_only", "PD alone (Fig. 6)", "pd_only"),
        RunSpec("virtual_sensor", "virtual sensor as printed: z2 as printed, adaptive gain "
                "kt = 0.1 (Figs. 4, 5, 7, 8)", "virtual_sensor"),
        RunSpec("virtual_sensor_standard", "virtual sensor with the standard z2 = lambda2 "
                "sign(x1~), adaptive gain", "virtual_sensor_standard"),
        RunSpec("virtual_sensor_k1", "virtual sensor as printed, k = 1 (no adaptive gain)",
                "virtual_sensor_k1"),
        RunSpec("virtual_sensor_high_kt", f"virtual sensor as printed, kt = {HIGH_KT} (Fig. 9)",
                "virtual_sensor_high_kt"),
        RunSpec("computed_torque_exact", "computed torque with the exact plant model and "
                "friction (best case)", "computed_torque_exact"),
        RunSpec("pd_only_noiseless", "PD alone, no noise", "pd_only", noisy=False),
        RunSpec("virtual_sensor_noiseless", "virtual sensor as printed, no noise",
                "virtual_sensor", noisy=False),
        RunSpec("virtual_sensor_standard_noiseless", "virtual sensor, standard z2, no noise",
                "virtual_sensor_standard", noisy=False),
        RunSpec("computed_torque_exact_noiseless", "computed torque, exact model, no noise",
                "computed_torque_exact", noisy=False),
    ]


@dataclass
class RunRecord:
    """A run's result (possibly partial), metrics and error."""

    spec: RunSpec
    result: SimulationResult
    metrics: RunMetrics | None
    error: str | None = None


@dataclass
class Reproduction:
    """Everything the report and figures read."""

    runs: dict[str, RunRecord]
    settings: SimulationSettings
    params: DeltaParameters
    observer: ObserverGains

    def metrics_json(self) -> dict:
        """``metrics.json``: each run's name to its metrics, configuration and error."""
        out = {}
        for name, rec in self.runs.items():
            entry = rec.metrics.to_dict() if rec.metrics else {}
            entry["config"] = rec.result.config
            entry["error"] = rec.error
            entry["description"] = rec.spec.description
            entry["plant_backend"] = rec.result.config.get("plant_backend")
            entry["loop"] = rec.result.config.get("loop")
            out[name] = entry
        return out


def run_reproduction(duration: float = 5.0, seed: int = 0, noise_variance: float = 1e-3,
                     progress: bool = True, only: list[str] | None = None,
                     scheme: str = "multirate") -> Reproduction:
    """Run the paper's scenario (every run of :func:`paper_runs`, or those in ``only``).

    ``scheme`` is the plant's integration scheme (``SimulationSettings.scheme``).

    Raises:
        ParameterError: before any run, for a duration below :data:`MIN_DURATION_S`, a
            negative seed or noise variance, or an unknown run name in ``only``.

    """
    if not (isinstance(duration, int | float) and duration >= MIN_DURATION_S):
        raise ParameterError("duration", duration, f"at least {MIN_DURATION_S:g} s (the "
                             "figures' 20 ms averages need a few dozen samples)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError("seed", seed, "an integer >= 0")
    if not (isinstance(noise_variance, int | float) and noise_variance >= 0):
        raise ParameterError("noise_variance", noise_variance, "a variance >= 0 [rad^2]")
    names = [spec.name for spec in paper_runs()]
    for name in only or ():
        if name not in names:
            raise ParameterError("only", name, f"one of {names}")
    params = DeltaParameters()
    plant = DeltaModel.from_parameters(params, "distributed")
    friction = FrictionParameters()
    noisy = SimulationSettings(duration=duration, seed=seed, noise_variance=noise_variance,
                               scheme=scheme)
    quiet = dataclasses.replace(noisy, noise_variance=0.0)
    reference = joint_reference(Circle(), plant.geometry, noisy.times())
    # What the paper's controllers may know: the plant's own model, friction and I.
    context = ControllerContext(known_inertia=plant.known_inertia, belief_parameters=params,
                                friction=friction, plant_model=plant, plant_friction=friction)
    runs = {}
    for spec in paper_runs():
        if only is not None and spec.name not in only:
            continue
        settings = noisy if spec.noisy else quiet
        controller = spec.build(context)
        try:
            result = simulate(plant, controller, reference, settings, friction,
                              progress=progress, label=spec.name)
            error = None
        except SimulationError as exc:
            result, error = exc.partial, str(exc)
        metrics = compute_metrics(result) if result is not None and result.n > 1 else None
        runs[spec.name] = RunRecord(spec, result, metrics, error)
    return Reproduction(runs, noisy, params, ObserverGains())


def scenario_rho(duration: float = 5.0) -> float:
    """Sup |zeta / I| of the paper's scenario run by the virtual sensor [rad/s^2]."""
    rep = run_reproduction(duration=duration, progress=False, only=["virtual_sensor"])
    return compute_metrics(rep.runs["virtual_sensor"].result).rho_measured

"""The paper's scenario on the exact plant: the runs behind Figs. 4-9 and the claims table.

Every run uses the distributed (ground-truth) plant with Table I friction, the circle of
docs/reading-the-paper.md, T = 1 ms and the Section 6 gains; they differ only in the controller
and the noise. A run that fails is recorded with its error and what it logged; the others
go on.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .controllers import ComputedTorqueController, PDController, VirtualSensorController
from .controllers.base import Controller
from .exceptions import ParameterError, SimulationError
from .metrics import RunMetrics, compute_metrics
from .model import DeltaModel
from .observers import AdaptiveGain, ObserverGains
from .parameters import DeltaParameters, FrictionParameters
from .simulation.result import SimulationResult, json_default
from .simulation.simulator import SimulationSettings, simulate
from .trajectories import Circle, joint_reference

#: kt of the Fig. 9 run ("high kt", docs/reading-the-paper.md).
HIGH_KT = 0.9
#: The shortest scenario the figures can be drawn from [s]: Fig. 4's 20 ms moving average
#: and the transient windows need a few dozen samples.
MIN_DURATION_S = 0.05


@dataclass(frozen=True)
class RunSpec:
    """One run of the reproduction: a name, a controller factory and its noise."""

    name: str
    description: str
    make: Callable[[DeltaModel, FrictionParameters], Controller]
    noisy: bool = True


#: The 3D animation of the virtual-sensor run, beside the report (and inside report.html).
ANIMATION_FILE = "virtual_sensor_animation.html"


def paper_runs() -> list[RunSpec]:
    """The runs of the reproduction, in the order they are reported."""
    def vs(form: str, adaptive: AdaptiveGain | None = None):
        return lambda m, f: VirtualSensorController(
            m.known_inertia, observer=ObserverGains(z2_form=form), adaptive=adaptive)

    def ct(m: DeltaModel, f: FrictionParameters) -> Controller:
        return ComputedTorqueController(m, f)

    return [
        RunSpec("pd_only", "PD alone (Fig. 6)", lambda m, f: PDController()),
        RunSpec("virtual_sensor", "virtual sensor as printed: z2 as printed, adaptive gain "
                "kt = 0.1 (Figs. 4, 5, 7, 8)", vs("as_printed")),
        RunSpec("virtual_sensor_standard", "virtual sensor with the standard z2 = lambda2 "
                "sign(x1~), adaptive gain", vs("standard")),
        RunSpec("virtual_sensor_k1", "virtual sensor as printed, k = 1 (no adaptive gain)",
                vs("as_printed", AdaptiveGain(enabled=False))),
        RunSpec("virtual_sensor_high_kt", f"virtual sensor as printed, kt = {HIGH_KT} (Fig. 9)",
                vs("as_printed", AdaptiveGain(kt=HIGH_KT))),
        RunSpec("computed_torque_exact", "computed torque with the exact plant model and "
                "friction (best case)", ct),
        RunSpec("pd_only_noiseless", "PD alone, no noise", lambda m, f: PDController(),
                noisy=False),
        RunSpec("virtual_sensor_noiseless", "virtual sensor as printed, no noise",
                vs("as_printed"), noisy=False),
        RunSpec("virtual_sensor_standard_noiseless", "virtual sensor, standard z2, no noise",
                vs("standard"), noisy=False),
        RunSpec("computed_torque_exact_noiseless", "computed torque, exact model, no noise",
                ct, noisy=False),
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
    runs = {}
    for spec in paper_runs():
        if only is not None and spec.name not in only:
            continue
        settings = noisy if spec.noisy else quiet
        controller = spec.make(plant, friction)
        try:
            result = simulate(plant, controller, reference, settings, friction,
                              progress=progress, label=spec.name)
            error = None
        except SimulationError as exc:
            result, error = exc.partial, str(exc)
        metrics = compute_metrics(result) if result is not None and result.n > 1 else None
        runs[spec.name] = RunRecord(spec, result, metrics, error)
    return Reproduction(runs, noisy, params, ObserverGains())


def write_reproduction(rep: Reproduction, out: str | Path,
                       command: str = "delta-pin reproduce") -> list[Path]:
    """Figures, ``metrics.json``, ``report.md``, ``report.html`` and the runs' data.

    ``command`` is the command line the report names as its origin.

    Raises:
        ParameterError: when ``out`` is a file, before anything is written.

    """
    from .plotting.paper_figures import write_paper_figures
    from .reproduction_report import write_reports

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError("out", str(out), "a folder to write into (this is a file)")
    out.mkdir(parents=True, exist_ok=True)
    paths = write_paper_figures(rep, out)
    metrics = out / "metrics.json"
    metrics.write_text(json.dumps(rep.metrics_json(), indent=2, default=json_default) + "\n")
    paths.append(metrics)
    for name, rec in rep.runs.items():
        paths += list(rec.result.save(out / "runs" / name))
    view = None
    if "virtual_sensor" in rep.runs:  # example inputs for `delta-pin validate`, and a view
        from .animation import write_animation

        result = rep.runs["virtual_sensor"].result
        model = result.plant_model()
        paths.append(result.write_joint_log(out / "runs" / "virtual_sensor_log.csv"))
        paths.append(result.write_joint_bag(out / "runs" / "virtual_sensor_log.mcap",
                                            model.actuated_names))
        view = write_animation(result, model, out / ANIMATION_FILE,
                               label="virtual sensor, the paper's scenario")
        paths.append(view)
    paths += write_reports(rep, out, command, view=None if view is None else view.name)
    return paths


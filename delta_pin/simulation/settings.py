"""How a run is sampled, measured, integrated and guarded: its settings, declared once.

The settings a study can set in ``[nominal]`` and vary as a factor are declared here with
their unit and range (:func:`delta_pin.declarations.param`); the study's factors take them
from these declarations (:mod:`delta_pin.study.sweeps`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..declarations import param
from ..exceptions import ParameterError
from .chain import (
    ACTUATOR_BANDWIDTH_RANGE,
    ENCODER_COUNTS_RANGE,
    MEASUREMENT_DELAY_RANGE,
    TORQUE_LIMIT_RANGE,
    check_chain,
)
from .multirate import (
    FRICTION_BAND,
    FRICTION_REFINE,
    FRICTION_RESOLUTION,
    FRICTION_STEPS,
    MULTISTEP_REFINE,
)

BACKENDS = ("auto", "native", "python")
#: Where the sampled loop runs (see SimulationSettings.loop).
LOOPS = ("auto", "native", "python")


@dataclass(frozen=True)
class Scheme:
    """One way of integrating the plant over a sample, declared once in :data:`SCHEME_TABLE`.

    Attributes:
        name: the name ``SimulationSettings.scheme`` takes.
        method: the plant's period method: ``advance_multirate`` or ``advance``.
        max_step: when ``substeps`` is None, the plant step is at most this [s], whatever
            the sampling.
        friction_refine: the default of ``SimulationSettings.friction_refine``.
        extrapolate: the multistep variant of the multirate scheme (one node an interval).
        summary: one line for the docs and the CLI's help.

    """

    name: str
    method: str
    max_step: float
    friction_refine: int
    extrapolate: bool
    summary: str


SCHEME_TABLE = {s.name: s for s in (
    Scheme("multirate", "advance_multirate", 1e-3, FRICTION_REFINE, False,
           "the slow terms exact at three nodes an interval; the default, and the reference"),
    Scheme("multistep", "advance_multirate", 1e-3, MULTISTEP_REFINE, True,
           "the slow terms extrapolated from the exact nodes of the last three interval "
           "starts, one node an interval: about half the cost, for smooth torques"),
    Scheme("rk4", "advance", 2.5e-4, 4, False,
           "RK4 on the whole tree, projected onto the closures after every step"),
)}
SCHEMES = tuple(SCHEME_TABLE)


def schemes_markdown() -> str:
    """The documentation's table of the integration schemes (from SCHEME_TABLE, tested)."""
    lines = ["| scheme | plant step when `substeps` is unset | friction refinement | what |",
             "|---|---|---|---|"]
    lines += [f"| `{s.name}` | {s.max_step * 1e3:g} ms | up to {s.friction_refine} | "
              f"{s.summary} |" for s in SCHEME_TABLE.values()]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class SimulationSettings:
    """How a run is sampled, measured and guarded (Section 6 defaults).

    Attributes:
        duration: simulated time [s] (docs/reading-the-paper.md: 5 s).
        sample_period: T, the controller's period [s] (Section 6: 1 ms).
        scheme: how the plant is integrated over a sample: ``multirate`` (the default; the
            slow terms exact at three nodes per interval, the friction at every fine stage,
            the passive joints assembled on the closures; :mod:`.multirate`),
            ``multistep`` (the same with the slow terms extrapolated from the last three
            interval starts' exact nodes: one node an interval) or ``rk4`` (RK4 on the
            whole tree with a projection after every step; :mod:`.plant`). All converge to
            the same motion; halving ``substeps`` is the test
            (docs/explanation/simulator.md; the declared table is :data:`SCHEME_TABLE`).
        substeps: multirate: intervals per sample, three node evaluations (the
            constrained dynamics' slow terms) each (multistep: one); rk4: steps per
            sample, each followed by the projection onto the closures.
            None: as many as keep the step at most 1 ms (multirate; 1 at T = 1 ms) or
            0.25 ms (rk4; 4 at T = 1 ms). Slower sampling does not coarsen the plant: at
            T = 5 ms the rk4 scheme with 4 steps breaks the 1e-8 m closure guard.
        friction_steps: multirate: fine RK4 steps on the reduced state per interval (4:
            250 us); an even number.
        friction_refine: rk4: a step whose rates touch the friction's sharp band is redone
            as this many steps (None: 4, 62.5 us); multirate: as up to this many, enough
            that each moves g5 w by about ``friction_resolution`` (None: 16, down to
            15.6 us; multistep: 8, matched to its extrapolation's error). 1 turns the
            refinement off.
        friction_band: the band is |w| < friction_band / g5 (3: where tanh is 0.995).
        friction_resolution: multirate: a refined step moves g5 w by about this at most
            (0.5), within the cap ``friction_refine``.
        backend: ``auto`` (the compiled kernel when it can be built, else Python),
            ``native`` or ``python``; both run the same scheme.
        loop: where the sampled loop (sensor chain, controller, actuator chain, plant,
            guards, logging) runs: ``auto`` (compiled, :mod:`.compiled`, where the
            controller has a C form and the plant is the kernel's; else Python),
            ``native`` (compiled, or an error saying why not) or ``python``. Both give the
            same records; the run's ``config["loop"]`` says which ran.
        noise_variance: variance of the Gaussian noise on each measured angle [rad^2]
            (Section 6: 0.001; 0 for none).
        seed: seed of the noise generator.
        initial_theta: the robot's angles at t = 0, at rest [rad]; None for all zeros.
        closure_bound: stop when the residual before projection exceeds this [m].
        max_joint_angle: stop when any |theta_i| exceeds this (left the workspace) [rad].
        check_every: check the closed-form conditioning every this many samples.
        encoder_counts: the sensor chain: counts per joint revolution of the angle
            encoders; the measured angle is the true one rounded to a whole multiple of
            2 pi / counts, then the noise is added. None: ideal (no quantisation).
        measurement_delay: whole samples between an angle's measurement and its reaching
            the controller (0: none; before the run the robot rests at its initial angles).
        torque_limit: the actuator chain: the largest torque each motor applies [N m], one
            value or one per joint; the command is clipped to it. None: unlimited.
        actuator_bandwidth: the applied torque follows the (clipped) command through a
            first-order lag of this bandwidth [Hz] (a current loop), integrated exactly
            inside the plant's step; it starts at zero. None: ideal (the command itself).

    The four chain settings at their defaults give exactly the run without a chain
    (:mod:`delta_pin.simulation.chain`).

    """

    duration: float = 5.0
    sample_period: float = param(1e-3, "s", (1e-4, 2e-2), "control period")  # Section 6
    scheme: str = param("multirate", "-", SCHEMES, "the plant's integration scheme")
    substeps: int | None = None
    friction_steps: int = FRICTION_STEPS
    friction_refine: int | None = None
    friction_band: float = FRICTION_BAND
    friction_resolution: float = FRICTION_RESOLUTION
    backend: str = "auto"
    loop: str = param("auto", "-", LOOPS, "where the sampled loop runs: compiled where it "
                      "can (auto), native or python")
    noise_variance: float = param(1e-3, "rad^2", (0.0, 1e-2),
                                  "variance of the angle noise")  # Section 6
    seed: int = 0
    initial_theta: tuple[float, ...] | None = None
    closure_bound: float = 1e-8
    max_joint_angle: float = 1.5
    check_every: int = 20
    encoder_counts: int | None = param(None, "counts/rev", ENCODER_COUNTS_RANGE,
                                       "encoder counts per joint revolution (none: ideal)")
    measurement_delay: int = param(0, "samples", MEASUREMENT_DELAY_RANGE,
                                   "samples between an angle's measurement and the controller")
    torque_limit: float | tuple[float, ...] | None = param(
        None, "N m", TORQUE_LIMIT_RANGE, "the largest torque a motor applies (none: unlimited)")
    actuator_bandwidth: float | None = param(
        None, "Hz", ACTUATOR_BANDWIDTH_RANGE,
        "bandwidth of the lag from torque command to applied torque (none: ideal)")

    def __post_init__(self) -> None:
        for name in ("duration", "sample_period", "closure_bound", "max_joint_angle"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(name, value, "a positive finite number")
        if self.scheme not in SCHEMES:
            raise ParameterError("scheme", self.scheme, f"one of {SCHEMES}")
        for name in ("substeps", "friction_steps", "friction_refine", "check_every"):
            value = getattr(self, name)
            if value is None and name in ("substeps", "friction_refine"):
                continue
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ParameterError(name, value, "an integer >= 1")
        if self.friction_steps % 2:
            raise ParameterError("friction_steps", self.friction_steps,
                                 "an even number (the middle node splits each interval)")
        if not (math.isfinite(self.friction_resolution) and self.friction_resolution > 0):
            raise ParameterError("friction_resolution", self.friction_resolution,
                                 "a positive number")
        if not (math.isfinite(self.friction_band) and self.friction_band >= 0):
            raise ParameterError("friction_band", self.friction_band, "a non-negative number")
        if self.backend not in BACKENDS:
            raise ParameterError("backend", self.backend, f"one of {BACKENDS}")
        if self.loop not in LOOPS:
            raise ParameterError("loop", self.loop, f"one of {LOOPS}")
        if not (math.isfinite(self.noise_variance) and self.noise_variance >= 0):
            raise ParameterError("noise_variance", self.noise_variance,
                                 "a non-negative variance in rad^2")
        if self.initial_theta is not None:
            object.__setattr__(self, "initial_theta",
                               tuple(float(x) for x in self.initial_theta))
        check_chain(self)

    def integration(self, scheme: str | None = None) -> dict:
        """The scheme and step counts a run uses; None counts take the scheme's defaults.

        ``scheme`` overrides ``self.scheme`` (the simulator passes ``rk4`` for a plant that
        has only that scheme, such as the serial arm's).
        """
        declared = SCHEME_TABLE[scheme or self.scheme]
        # When substeps is None, the plant step is at most max_step, whatever the sampling.
        substeps = self.substeps or max(1, math.ceil(self.sample_period / declared.max_step
                                                     - 1e-9))
        return {"scheme": declared.name,
                "substeps": substeps,
                "friction_steps": self.friction_steps,
                "friction_refine": self.friction_refine or declared.friction_refine,
                "friction_band": self.friction_band,
                "friction_resolution": self.friction_resolution}

    @property
    def samples(self) -> int:
        """Number of control samples in the run."""
        return int(round(self.duration / self.sample_period))

    def times(self) -> np.ndarray:
        """Sample times t_k = k T [s]."""
        return np.arange(self.samples) * self.sample_period



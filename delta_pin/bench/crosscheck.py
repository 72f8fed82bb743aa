"""The same torque sequence, open loop, on the exact plant and on MuJoCo.

The sequence holds the robot against gravity at theta = 0 and adds 0.05 N m sines of
different frequencies per joint, so that it moves through the workspace without leaving it;
noise is off, friction (Table I) is on in both plants.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..controllers.base import Controller
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from ..simulation.settings import SimulationSettings
from ..simulation.simulator import simulate

#: Agreement stated for the open-loop replay at MuJoCo's 1 ms step: its soft closures and
#: its first-order integrator leave it within this of the exact plant over 1 s [rad]
#: (2.6e-3 rad measured; it shrinks with the step, to 2.8e-5 rad at 0.25 ms).
OPEN_LOOP_AGREEMENT_RAD = 1e-2


class TorqueReplay(Controller):
    """Plays back a torque sequence, one row per sample, whatever it measures."""

    name = "torque_replay"

    def __init__(self, torques: np.ndarray) -> None:
        super().__init__()
        self.torques = np.asarray(torques, dtype=float)
        self._k = 0

    def reset(self, sample_period: float) -> None:
        self._k = 0

    def update(self, t, theta, theta_d, theta_dot_d, theta_ddot_d):
        tau = self.torques[self._k]
        self._k += 1
        return tau


def replay_torques(model: DeltaModel, duration: float = 1.0, period: float = 1e-3
                   ) -> np.ndarray:
    """Gravity hold at theta = 0 plus 0.05 N m sines (2, 3, 5 Hz) [N m], one row a sample."""
    t = np.arange(int(round(duration / period))) * period
    hold = model.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3))
    return hold + 0.05 * np.sin(2 * np.pi * np.outer(t, [2.0, 3.0, 5.0]))


@dataclass(frozen=True)
class CrossCheck:
    """Open-loop agreement of MuJoCo with the exact plant."""

    duration: float
    mujoco_timestep: float
    max_joint_difference_rad: float
    final_joint_difference_rad: float
    closure_violation_ours_m: float
    closure_violation_mujoco_m: float

    @property
    def agrees(self) -> bool:
        """Within :data:`OPEN_LOOP_AGREEMENT_RAD`."""
        return self.max_joint_difference_rad < OPEN_LOOP_AGREEMENT_RAD


def cross_check(duration: float = 1.0, mujoco_timestep: float = 1e-3,
                setup=None) -> CrossCheck:
    """Replay :func:`replay_torques` on both plants and compare the joint trajectories.

    ``setup`` is MuJoCo's (:class:`~delta_pin.bench.mjcf.MujocoSetup`; its default when
    None).
    """
    from .mjcf import DEFAULT_SETUP
    from .mujoco_plant import MujocoPlant

    model = DeltaModel.from_parameters()
    friction = FrictionParameters()
    settings = SimulationSettings(duration=duration, noise_variance=0.0)
    torques = replay_torques(model, duration, settings.sample_period)
    ours = simulate(model, TorqueReplay(torques), None, settings, friction)
    loose = dataclasses.replace(settings, closure_bound=0.1)
    theirs = simulate(model, TorqueReplay(torques), None, loose, friction,
                      plant=MujocoPlant(model, friction, timestep=mujoco_timestep,
                                        setup=setup or DEFAULT_SETUP))
    diff = np.abs(ours.theta - theirs.theta)
    return CrossCheck(duration, mujoco_timestep, float(diff.max()), float(diff[-1].max()),
                      float(np.max(ours.closure_residual)),
                      float(np.max(theirs.closure_residual)))

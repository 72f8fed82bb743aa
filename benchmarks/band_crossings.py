"""What the friction band costs the multistep scheme under the paper's noise, and why.

Run: python benchmarks/band_crossings.py [SECONDS]   (default 0.5; about a minute)

Part 1 replays the paper scenario (virtual sensor, Circle, the paper's noise, 1 ms) on the
Python reference of the multistep scheme and, for every corrector step that touches the
friction's sharp band, integrates the same step again in 200 RK4 substeps. It prints how
far sharp_i * w_i really travels in that step (its "turn", which sets the refinement),
the fraction of the fine path on which some joint is inside its band, and how often the
step starts in the band. A turn far above the refinement's resolution means fast
crossings: the band must be resolved in time, and a step that is only stable at larger
sizes (an implicit one) cannot take it in one.

Part 2 runs 5 s in the compiled loop, for the virtual sensor and PD at three noise
levels, on both multirate schemes with the refinement capped at 16, 8 and 4 steps, and
prints theta's largest error against the multirate scheme at 8 intervals a sample. Part 3
prints the compiled loop's real-time factor on the noisy paper scenario at caps 16 to 2
(the best of 3). Part 4 takes the band steps of the multistep reference by ROS3, a
linearly implicit method (its order checked by halving first), once whole and once refined
by the same travel rule, over 2 s against the same truth. Parts 2 to 4 need the kernel
(``delta-pin kernel``).
"""

import dataclasses
import math
import sys
import time

import numpy as np

from delta_pin import DeltaModel, FrictionParameters
from delta_pin.controllers import PDController, VirtualSensorController
from delta_pin.kernel import kernel_status
from delta_pin.simulation.chain import applied_torque
from delta_pin.simulation.multirate import FRICTION_BAND, FRICTION_RESOLUTION
from delta_pin.simulation.plant import ClosedChainPlant
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate
from delta_pin.trajectories import Circle, joint_reference

FINE = 200  # substeps of the path a band step is compared with


class RecordingPlant(ClosedChainPlant):
    """The Python reference plant, recording each band-touching corrector step."""

    def __init__(self, model, friction):
        super().__init__(model, friction)
        self.steps = []  # (RK4's turn, the fine path's turn, in-band fraction, starts in)

    def _fine_pass(self, slow, tau, h, sa, sb, steps, y, refinement=None):
        if refinement is not None:
            self._record(slow, tau, h, sa, sb, steps, y, refinement[1])
        return super()._fine_pass(slow, tau, h, sa, sb, steps, y, refinement)

    def _record(self, slow, tau, h, sa, sb, steps, y, band):
        n = max(1, round(steps * (sb - sa)))
        ds = (sb - sa) / n
        sharp = self._sharp
        for i in range(n):
            s0 = sa + i * ds
            y1, w = self._rk4(slow, tau, h, s0, ds, y)
            touches, turn = self._touches(w, band)
            if touches:
                z, path = y.copy(), [y[3:6].copy()]
                for r in range(FINE):
                    z, _ = self._rk4(slow, tau, h, s0 + r * ds / FINE, ds / FINE, z)
                    path.append(z[3:6].copy())
                path = np.array(path) * sharp
                inside = np.any((np.abs(path) < band) & (sharp > 0), axis=1)
                self.steps.append((turn, float(np.max(path.max(0) - path.min(0))),
                                   float(inside.mean()), bool(inside[0])))
            y = y1


def crossings(seconds: float) -> None:
    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    settings = SimulationSettings(duration=seconds, scheme="multistep", backend="python",
                                  loop="python")
    ref = joint_reference(Circle(), model.geometry, settings.times())
    plant = RecordingPlant(model, friction)
    simulate(model, VirtualSensorController(model.known_inertia), ref, settings, friction,
             plant=plant)
    rec = np.array(plant.steps, dtype=float)
    n = settings.samples
    print(f"Part 1: {len(rec)} band steps in {n} samples ({len(rec) / n:.2f} a sample), "
          f"band |g5 w| < {FRICTION_BAND}, resolution {FRICTION_RESOLUTION}")
    for name, column in (("turn, RK4's stages", 0), ("turn, the fine path", 1),
                         ("fraction of the fine path in the band", 2)):
        q = np.percentile(rec[:, column], [10, 50, 90])
        print(f"  {name}: median {q[1]:.3g} (10% {q[0]:.3g}, 90% {q[2]:.3g})")
    print(f"  steps that start in the band: {rec[:, 3].mean():.0%}")
    needed = np.ceil(rec[:, 1] / FRICTION_RESOLUTION)
    print(f"  substeps the fine path's turn asks for at that resolution: median "
          f"{np.median(needed):.0f}; above the cap of 16: {np.mean(needed > 16):.0%}")


ROWS = (("virtual sensor, the paper's noise", "vs", 1e-3), ("PD, the paper's noise", "pd", 1e-3),
        ("virtual sensor, 1e-6 rad^2", "vs", 1e-6), ("PD, 1e-6 rad^2", "pd", 1e-6),
        ("virtual sensor, no noise", "vs", 0.0), ("PD, no noise", "pd", 0.0))
CAPS = (16, 8, 4)


def caps() -> None:
    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    ref = joint_reference(Circle(), model.geometry, SimulationSettings().times())

    def controller(kind):
        return VirtualSensorController(model.known_inertia) if kind == "vs" else PDController()

    def run(kind, settings):
        return simulate(model, controller(kind), ref, settings, friction)

    print("Part 2: 5 s in the compiled loop; theta's largest error [rad] against the "
          "multirate scheme at 8 intervals a sample")
    caps_label = " / ".join(str(c) for c in CAPS)
    print(f"| run | multirate, cap {caps_label} | multistep, cap {caps_label} |")
    print("|---|---|---|")
    for label, kind, noise in ROWS:
        base = SimulationSettings(loop="native", noise_variance=noise)
        truth = run(kind, dataclasses.replace(base, substeps=8))
        cells = []
        for scheme in ("multirate", "multistep"):
            errors = (np.max(np.abs(run(kind, dataclasses.replace(
                base, scheme=scheme, friction_refine=cap)).theta - truth.theta))
                for cap in CAPS)
            cells.append(" / ".join(f"{e:.1e}" for e in errors))
        print(f"| {label} | {cells[0]} | {cells[1]} |")

    base = SimulationSettings(loop="native")
    print("Part 3: the compiled loop's real-time factor on the noisy paper scenario "
          "(virtual sensor, 5 s, the best of 3)")
    for label, changes in (("multirate (the default scheme), cap 16", {}),
                           *((f"multistep, cap {c}", {"scheme": "multistep",
                                                      "friction_refine": c})
                             for c in (16, 8, 4, 2))):
        settings = dataclasses.replace(base, **changes)
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            run("vs", settings)
            best = min(best, time.perf_counter() - start)
        print(f"  {label}: {base.duration / best:.1f}")


# ROS3 (Sandu, Verwer, Blom et al. 1997, "Benchmarking stiff ODE solvers for atmospheric
# chemistry problems II: Rosenbrock solvers"): three stages, order 3, L-stable, two rate
# evaluations a step; the coefficients as KPP's Ros3 lists them (gamma_i is the sum of row
# i of the method's Gamma matrix; the third stage reuses the second's rate). Part 4 checks
# the order by halving before it uses the step.
ROS3_GAMMA = (0.43586652150845899941601945119356, 0.24291996454816804366592249683314,
              2.1851380027664058511513169485832)
ROS3_ALPHA = 0.43586652150845899941601945119356
ROS3_C = (-1.0156171083877702091975600115545, 4.0759956452537699824805835358067,
          9.2076794298330791242156818474003)
ROS3_M = (1.0, 6.1697947043828245592553615689730, -0.42772256543218573326238373806514)


class Ros3BandPlant(ClosedChainPlant):
    """The reference plant with each band step taken by ROS3, linearly implicit in the
    friction: one step, or, with ``resolution`` set, as many equal steps (up to the
    refinement's cap) as move sharp_i w_i by about that much each."""

    def __init__(self, model, friction, resolution=None):
        super().__init__(model, friction)
        self.resolution, self.ros_steps = resolution, 0

    def _slow_terms(self, slow, s):
        k = dalpha = dk = 0.0
        for si, a, kk in slow:  # Lagrange's weights through the nodes and their slopes
            others = [sj for sj, _, _ in slow if sj != si]
            den = math.prod(si - sj for sj in others)
            w = math.prod(s - sj for sj in others) / den
            dw = sum(math.prod(s - sk for sk in others if sk != sj) for sj in others) / den
            k, dalpha, dk = k + w * kk, dalpha + dw * a, dk + dw * kk
        return k, dalpha, dk

    def ros3(self, slow, tau, h, s0, ds, y):
        """One ROS3 step; the Jacobian is exact: the rates depend on the state only through
        the friction (d theta_dd / d w = -K diag(f'(w))), on time through dF/dt."""
        g1, g2, g3 = ROS3_GAMMA
        c21, c31, c32 = ROS3_C
        dt = h * ds
        k, dalpha, dk = self._slow_terms(slow, s0)
        w = y[3:6]
        dapplied = np.zeros(3)  # d(applied torque)/ds
        if self._lag is not None:
            difference, rate = self._lag
            dapplied = (-rate * h * math.exp(-rate * (self._lag_t0 + s0 * h))) * difference
        applied = (tau if self._lag is None
                   else applied_torque(tau, self._lag, self._lag_t0 + s0 * h))
        g = applied - self.friction_torque(w)
        d = slope(self.friction, w)
        ft = np.zeros(18)  # dF/dt
        ft[3:6] = (dalpha + dk @ g + k @ dapplied) / h
        ft[6:9] = dapplied / h
        ft[12:15] = (g + s0 * dapplied) / h
        c = 1.0 / (dt * g1)
        block = c * np.eye(3) + k * d[None, :]

        def solve(b):  # (c I - J) x = b; J is block-triangular
            x = np.empty(18)
            x[3:6] = np.linalg.solve(block, b[3:6])
            x[0:3] = (b[0:3] + x[3:6]) / c
            x[6:9] = (b[6:9] - d * x[3:6]) / c
            x[9:12] = (b[9:12] + x[6:9]) / c
            x[12:15] = (b[12:15] - s0 * d * x[3:6]) / c
            x[15:18] = (b[15:18] + x[12:15]) / c
            return x

        k1 = solve(self._rate(slow, tau, s0, y) + (g1 * dt) * ft)
        y2 = y + k1
        f2 = self._rate(slow, tau, s0 + ROS3_ALPHA * ds, y2)
        k2 = solve(f2 + (c21 / dt) * k1 + (g2 * dt) * ft)
        k3 = solve(f2 + (c31 / dt) * k1 + (c32 / dt) * k2 + (g3 * dt) * ft)
        return y + k1 + ROS3_M[1] * k2 + ROS3_M[2] * k3, np.array([y[3:6], y2[3:6]])

    def _band_step(self, slow, tau, h, s0, ds, y, refine):
        y1, w = self.ros3(slow, tau, h, s0, ds, y)
        w = np.vstack([w, y1[3:6]])
        n = 1
        if self.resolution is not None:
            turn = float(np.max(self._sharp * (w.max(axis=0) - w.min(axis=0))))
            n = max(1, min(refine, math.ceil(turn / self.resolution)))
        if n > 1:
            y1 = y
            for r in range(n):
                y1, _ = self.ros3(slow, tau, h, s0 + r * ds / n, ds / n, y1)
        self.ros_steps += n
        return y1

    def _fine_pass(self, slow, tau, h, sa, sb, steps, y, refinement=None):
        if refinement is None:
            return super()._fine_pass(slow, tau, h, sa, sb, steps, y)
        refine, band, resolution = refinement
        n = max(1, round(steps * (sb - sa)))
        ds = (sb - sa) / n
        for i in range(n):
            s0 = sa + i * ds
            if np.any((np.abs(y[3:6]) * self._sharp < band) & (self._sharp > 0)):
                y = self._band_step(slow, tau, h, s0, ds, y, refine)  # starts in the band
                continue
            y1, w = self._rk4(slow, tau, h, s0, ds, y)
            touches, turn = self._touches(w, band)
            if touches and min(refine, math.ceil(turn / resolution)) > 1:
                y1 = self._band_step(slow, tau, h, s0, ds, y, refine)
            y = y1
        return y, 0


def slope(friction, w):
    """d tau_F / d w of Table I's law without the Stribeck term [N m s/rad]."""
    g4, g5, g6 = (np.array(getattr(friction, f"gamma{k}")) for k in (4, 5, 6))
    return g4 * g5 * (1.0 - np.tanh(g5 * w) ** 2) + g6


def implicit(seconds: float) -> None:
    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    plant = Ros3BandPlant(model, friction)
    state = model.full_state(np.array([0.3, 0.4, 0.35]), np.array([0.002, -0.001, 0.01]))
    act = model.idx_act
    nodes = [plant.node(state.q + d, state.v) for d in (0.0, 1e-3, 2e-3)]
    slow = [(s, n.a[act], n.K[act]) for s, n in zip((0.0, 0.5, 1.0), nodes, strict=True)]
    tau, y0 = np.array([0.5, 0.3, -0.2]), np.concatenate([state.q[act], state.v[act],
                                                         np.zeros(12)])
    plant._lag, plant._lag_t0, plant._lag_h = (np.array([0.1, -0.2, 0.05]), 500.0), 0.0, 1e-3

    def march(step, n):
        y = y0.copy()
        for i in range(n):
            y, _ = step(slow, tau, 1e-3, i / n, 1 / n, y)
        return y

    truth = march(plant._rk4, 8192)
    errors = [np.max(np.abs(march(plant.ros3, n) - truth)) for n in (64, 128, 256)]
    print(f"Part 4: ROS3's order by halving, one 1 ms interval in the band with a lag: error "
          f"ratios {errors[0] / errors[1]:.2f}, {errors[1] / errors[2]:.2f} (order 3: 8)")
    settings = SimulationSettings(duration=seconds, loop="python")
    ref = joint_reference(Circle(), model.geometry, settings.times())
    truth = simulate(model, VirtualSensorController(model.known_inertia), ref,
                     dataclasses.replace(settings, substeps=8), friction)
    for resolution in (None, 1.0):
        plant = Ros3BandPlant(model, friction, resolution)
        run = simulate(model, VirtualSensorController(model.known_inertia), ref,
                       dataclasses.replace(settings, scheme="multistep", backend="python"),
                       friction, plant=plant)
        what = "one whole step" if resolution is None else f"refined to a travel of {resolution}"
        off = np.max(np.abs(run.theta - truth.theta))
        print(f"  multistep with ROS3 band steps, {what}: theta {off:.1e} rad off over "
              f"{seconds:g} s, {plant.ros_steps / run.n:.1f} ROS3 steps a sample")


if __name__ == "__main__":
    crossings(float(sys.argv[1]) if len(sys.argv) > 1 else 0.5)
    if kernel_status() == "available":
        caps()
        implicit(2.0)
    else:
        print("Parts 2 to 4 need the kernel: delta-pin kernel")

"""The sensor and actuator chain: encoders, latency, torque limits and the actuator's lag."""

import math

import numpy as np
import pytest

from delta_pin import DeltaModel, FrictionParameters, ParameterError
from delta_pin.controllers import Controller, PDController
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate

#: Rounding to the nearest count leaves at most half a count, up to the round-off of
#: theta / q and back at about 1 rad (a few ulp of the angle).
HALF_COUNT_SLACK = 1e-12


@pytest.fixture(scope="module")
def model():
    return DeltaModel.from_parameters()


class Recorder(Controller):
    """A PD that records every measurement it is given and can command a fixed torque."""

    name = "recorder"

    def __init__(self, torque=None):
        super().__init__()
        self.pd, self.torque = PDController(), torque

    def reset(self, sample_period):
        self.pd.reset(sample_period)
        self.seen = []

    def update(self, t, theta, theta_d, theta_dot_d, theta_ddot_d):
        self.seen.append(theta.copy())
        if self.torque is not None:
            return np.array(self.torque, dtype=float)
        return self.pd.update(t, theta, theta_d, theta_dot_d, theta_ddot_d)


@pytest.mark.parametrize("counts, delay", [(4096, 0), (2**12, 3), (None, 2)])
def test_measurements_are_whole_counts_of_the_angle_delay_samples_earlier(model, counts, delay):
    settings = SimulationSettings(duration=0.2, noise_variance=0.0, encoder_counts=counts,
                                  measurement_delay=delay)
    controller = Recorder()
    run = simulate(model, controller, settings=settings)
    seen = np.array(controller.seen)
    assert np.array_equal(seen, run.theta_measured)  # the log holds what the controller saw
    earlier = run.theta[np.maximum(np.arange(run.n) - delay, 0)]
    if counts is None:
        assert np.array_equal(seen, earlier)
        return
    quantum = 2 * math.pi / counts
    whole = seen / quantum
    assert np.max(np.abs(whole - np.round(whole))) < 1e-6
    assert np.max(np.abs(seen - earlier)) <= quantum / 2 + HALF_COUNT_SLACK
    # Quantisation is not a no-op: some samples differ from the true angle.
    assert np.max(np.abs(seen - earlier)) > quantum / 10


def test_the_noise_is_added_after_the_quantisation(model):
    base = dict(duration=0.05, encoder_counts=1024, seed=4)
    noisy = simulate(model, Recorder(torque=[0.0, 0.0, 0.0]),
                     settings=SimulationSettings(**base, noise_variance=1e-6))
    quiet = simulate(model, Recorder(torque=[0.0, 0.0, 0.0]),
                     settings=SimulationSettings(**base, noise_variance=0.0))
    noise = np.random.default_rng(4).normal(0.0, 1e-3, size=(50, 3))
    np.testing.assert_allclose(noisy.theta_measured - quiet.theta_measured, noise,
                               rtol=0, atol=1e-15)


def test_a_torque_limit_clips_what_the_plant_gets_and_counts_the_samples(model):
    settings = SimulationSettings(duration=0.3, torque_limit=1.5)
    run = simulate(model, PDController(), settings=settings)
    assert np.max(np.abs(run.tau)) <= 1.5
    over = np.any(np.abs(run.tau_command) > 1.5, axis=1)
    assert over.sum() > 10 and run.config["saturated_samples"] == over.sum()
    inside = ~over
    assert np.array_equal(run.tau[inside], run.tau_command[inside])
    np.testing.assert_array_equal(run.tau[over], np.clip(run.tau_command[over], -1.5, 1.5))
    # Per joint limits, and the logged truth uses what the plant received.
    run = simulate(model, PDController(), settings=SimulationSettings(
        duration=0.1, torque_limit=(1.0, 2.0, 3.0)))
    assert np.all(np.abs(run.tau) <= [1.0, 2.0, 3.0])
    np.testing.assert_allclose(run.zeta, np.diag(model.known_inertia) * run.theta_ddot - run.tau,
                               rtol=0, atol=0)


@pytest.mark.parametrize("bandwidth", [5.0, 20.0])
def test_a_torque_step_reaches_one_minus_one_over_e_after_one_time_constant(model, bandwidth):
    """A first-order lag's step response u (1 - exp(-t / tau)), tau = 1 / (2 pi f): at the
    samples it is exact, and its crossing of (1 - 1/e) u, found by interpolating between the
    samples, is within 1% of tau."""
    step = np.array([0.05, 0.0, 0.0])
    settings = SimulationSettings(duration=0.1, noise_variance=0.0,
                                  actuator_bandwidth=bandwidth)
    run = simulate(model, Recorder(torque=step), settings=settings)
    tau_c = 1.0 / (2 * math.pi * bandwidth)
    np.testing.assert_allclose(run.tau[:, 0], step[0] * (1 - np.exp(-run.t / tau_c)),
                               rtol=1e-12, atol=1e-15)
    assert np.array_equal(run.tau_command, np.tile(step, (run.n, 1)))
    target = (1 - 1 / math.e) * step[0]
    k = int(np.argmax(run.tau[:, 0] >= target))
    crossing = run.t[k - 1] + (target - run.tau[k - 1, 0]) / (
        run.tau[k, 0] - run.tau[k - 1, 0]) * (run.t[k] - run.t[k - 1])
    assert crossing == pytest.approx(tau_c, rel=0.01)


def test_the_lag_is_integrated_at_every_stage_of_the_plants_step(model, monkeypatch):
    """Inside a period the plant sees u + (tau_k - u) exp(-2 pi f s) at each RK4 stage's
    time s, not the sample's torque: every stage torque of the Python plant's rk4 scheme is
    checked against the formula, and the compiled plant follows the same motion."""
    from delta_pin.simulation.plant import ClosedChainPlant

    seen = []
    real = ClosedChainPlant.acceleration

    def recording(self, q, v, tau):
        seen.append(np.array(tau))
        return real(self, q, v, tau)

    monkeypatch.setattr(ClosedChainPlant, "acceleration", recording)
    step = np.array([0.04, -0.02, 0.01])
    settings = SimulationSettings(duration=0.003, noise_variance=0.0, actuator_bandwidth=50.0,
                                  scheme="rk4", backend="python", friction_refine=1)
    simulate(model, Recorder(torque=step), settings=settings)
    rate, h = 2 * math.pi * 50.0, 0.25e-3
    # One period: its start (t = 0), then four steps of stages at 0, h/2, h/2, h.
    start = np.zeros(3)
    expected = []
    for _ in range(3):
        diff = start - step
        expected.append(step + diff)
        for s in range(4):
            for x in (0.0, 0.5, 0.5, 1.0)[(1 if s == 0 else 0):]:
                expected.append(step + diff * math.exp(-rate * (s + x) * h))
        start = step + diff * math.exp(-rate * 1e-3)
    assert len(seen) == len(expected)
    for got, want in zip(seen, expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=1e-18)


@pytest.mark.parametrize("scheme", ["multirate", "rk4"])
def test_the_compiled_plant_follows_the_python_one_under_the_whole_chain(model, scheme):
    from delta_pin.kernel import kernel_status

    if kernel_status() != "available":
        pytest.skip("the kernel is not available")
    chain = dict(duration=0.2, encoder_counts=2**16, measurement_delay=1, torque_limit=1.2,
                 actuator_bandwidth=150.0, scheme=scheme)
    runs = [simulate(model, PDController(), settings=SimulationSettings(**chain, backend=b))
            for b in ("native", "python")]
    assert runs[0].config["plant_backend"] == "native"
    np.testing.assert_allclose(runs[0].theta, runs[1].theta, rtol=0, atol=1e-10)
    np.testing.assert_allclose(runs[0].tau, runs[1].tau, rtol=0, atol=1e-9)


def test_an_ideal_chain_is_no_chain(model):
    """The chain's defaults written out give the default run, bit for bit."""
    explicit = SimulationSettings(duration=0.1, encoder_counts=None, measurement_delay=0,
                                  torque_limit=None, actuator_bandwidth=None)
    a = simulate(model, PDController(), settings=explicit)
    b = simulate(model, PDController(), settings=SimulationSettings(duration=0.1))
    assert a.equals(b) and np.array_equal(a.tau, a.tau_command)
    assert "saturated_samples" not in a.config


@pytest.mark.parametrize("field, value, expected", [
    ("encoder_counts", -4096, "encoder_counts=-4096 is invalid: expected a whole number"),
    ("encoder_counts", 4096.5, "encoder_counts=4096.5 is invalid: expected a whole number"),
    ("encoder_counts", True, "encoder_counts=True is invalid"),
    ("measurement_delay", -1, "measurement_delay=-1 is invalid: expected a whole number from 0"),
    ("measurement_delay", 0.5, "measurement_delay=0.5 is invalid"),
    ("torque_limit", 0.0, "torque_limit=0.0 is invalid: expected a number from 1e-09 to 1e+06"),
    ("torque_limit", -3.0, "torque_limit=-3.0 is invalid"),
    ("torque_limit", (1.0, -1.0, 1.0), "torque_limit=-1.0 is invalid"),
    ("actuator_bandwidth", 0.01, "actuator_bandwidth=0.01 is invalid: expected a number from "
                                 "0.1 to 100000 Hz"),
    ("actuator_bandwidth", float("nan"), "actuator_bandwidth=nan is invalid"),
])
def test_bad_chain_settings_are_refused_naming_the_value(field, value, expected):
    with pytest.raises(ParameterError, match="^" + expected.replace("(", r"\(").replace(
            ")", r"\)").replace("+", r"\+")):
        SimulationSettings(**{field: value})


def test_a_plant_without_the_lag_refuses_a_bandwidth_and_per_joint_limits_must_fit(model):
    class HeldTorquePlant:
        def advance(self, q, v, tau, period, substeps=1, refine=1, band=3.0):
            raise AssertionError("not reached")

    with pytest.raises(ParameterError, match="actuator_bandwidth=100.0 is invalid: expected "
                                             "none for HeldTorquePlant's plant"):
        simulate(model, PDController(), settings=SimulationSettings(
            duration=0.01, actuator_bandwidth=100.0), plant=HeldTorquePlant())
    with pytest.raises(ParameterError, match=r"torque_limit=\(1.0, 2.0\) is invalid"):
        simulate(model, PDController(), settings=SimulationSettings(
            duration=0.01, torque_limit=(1.0, 2.0)))


def test_the_logs_carry_the_applied_torque(model, tmp_path):
    from delta_pin.io.logs import read_log

    run = simulate(model, PDController(), settings=SimulationSettings(
        duration=0.1, torque_limit=1.0, actuator_bandwidth=100.0))
    log = read_log(run.write_joint_log(tmp_path / "log.csv"), 3)
    np.testing.assert_allclose(log.tau, run.tau, rtol=1e-15)
    assert not np.allclose(log.tau, run.tau_command)


def test_the_chain_adds_little_work_to_a_sample(model):
    """Not a timing: the chain's per-sample work in the loop is a few array operations, so
    its cost is measured by the bench (delta-pin bench, chain_cost_ratio). Here only that a
    realistic chain runs the paper's scenario to the end on the compiled plant."""
    settings = SimulationSettings(duration=0.5, noise_variance=0.0, encoder_counts=13_107_200,
                                  measurement_delay=1, torque_limit=20.0,
                                  actuator_bandwidth=300.0)
    run = simulate(model, PDController(), settings=settings, friction=FrictionParameters())
    assert run.n == 500 and run.error is None

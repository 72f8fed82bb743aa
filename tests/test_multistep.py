"""The multirate scheme's multistep variant: one node an interval, the slow terms
extrapolated from the exact nodes of the last three interval starts."""

import dataclasses
import os

import numpy as np
import pytest

from delta_pin.controllers import PDController
from delta_pin.simulation.plant import ClosedChainPlant
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate

KERNEL_AGREES = 1e-13  # compiled kernel against the Python reference, relative to the
# largest entry (accelerations of 1e3 rad/s^2 differ by 1e-11 in round-off)
#: What the extrapolation moves one interval's end by, at the least, when the history is
#: wrong: the three-node and multistep intervals part by about 1e-9 rad here [rad].
SCHEMES_PART = 1e-11


def _kernel_plant(model):
    from delta_pin.kernel import kernel_status
    from delta_pin.simulation.native import NativePlant

    if os.environ.get("DELTA_PIN_NO_NATIVE"):
        pytest.skip("compiled kernel disabled by DELTA_PIN_NO_NATIVE")
    assert kernel_status() == "available", kernel_status()
    return NativePlant(model)


@pytest.fixture
def state(distributed):
    return distributed.full_state(np.array([0.1, 0.2, -0.1]), np.array([0.5, -0.004, 0.2]))


def _close(u, w):
    np.testing.assert_allclose(u, w, rtol=0, atol=KERNEL_AGREES * (1 + np.max(np.abs(u))))


def _periods(plant, q, v, torques, period, intervals):
    out = []
    for tau in torques:
        step = plant.advance_multirate(q, v, tau, period, intervals, 4, 16, 3.0, 0.5, True)
        q, v = step.q, step.v
        out.append(step)
    return out


@pytest.mark.parametrize("intervals", [1, 2])
def test_the_kernel_runs_the_python_variant_and_evaluates_one_node_an_interval(
        distributed, state, intervals):
    """Six periods under a torque that changes sign every period (so alpha's slope jumps):
    Python and C++ give the same states and refined steps; the nodes are counted by hand:
    the first start, three for each of the first two intervals (no history yet), then one
    for each interval after them."""
    plant_c, plant_py = _kernel_plant(distributed), ClosedChainPlant(distributed)
    torques = [np.array([3.0, -2.0, 1.0]) * (-1) ** k for k in range(6)]
    a = _periods(plant_py, state.q, state.v, torques, 2e-3, intervals)
    b = _periods(plant_c, state.q, state.v, torques, 2e-3, intervals)
    for x, y in zip(a, b, strict=True):
        for u, w in ((x.q, y.q), (x.v, y.v), (x.a_start, y.a_start), (x.platform, y.platform)):
            _close(u, w)
    assert plant_py.refined_steps == plant_c.refined_steps
    n = 6 * intervals
    assert plant_c.evaluations == 1 + 3 * 2 + (n - 2)
    # And it is not the three-node scheme: the same periods by that part from these.
    three = ClosedChainPlant(distributed)
    q, v = state.q, state.v
    for tau in torques:
        step = three.advance_multirate(q, v, tau, 2e-3, intervals, 4, 16, 3.0, 0.5)
        q, v = step.q, step.v
    assert np.max(np.abs(q - a[-1].q)) > SCHEMES_PART


def test_the_history_starts_again_where_the_state_or_the_interval_changes(distributed, state):
    """A period from a state the last one did not end at (another configuration, or the
    same at other rates), or at another interval, runs three-node intervals until two new
    starts are known, in both implementations; the three-node scheme never extrapolates."""
    plant_c, plant_py = _kernel_plant(distributed), ClosedChainPlant(distributed)
    tau = np.array([3.0, -2.0, 1.0])
    for plant in (plant_c, plant_py):
        _periods(plant, state.q, state.v, [tau] * 3, 2e-3, 1)
    count = plant_c.evaluations
    other = distributed.full_state(np.array([0.0, 0.1, 0.05]))
    a = _periods(plant_py, other.q, other.v, [tau] * 3, 2e-3, 1)
    b = _periods(plant_c, other.q, other.v, [tau] * 3, 2e-3, 1)
    # Its start (not cached), then 3, 3 and 1 nodes.
    assert plant_c.evaluations - count == 1 + 3 + 3 + 1
    count = plant_c.evaluations
    a += _periods(plant_py, a[-1].q, a[-1].v, [tau] * 2, 1e-3, 1)  # the same end, h halved
    b += _periods(plant_c, b[-1].q, b[-1].v, [tau] * 2, 1e-3, 1)
    assert plant_c.evaluations - count == 3 + 3  # the start node is the cached one
    # The same configuration at other rates is another state: the history starts again.
    v_other = a[-1].v * 0.9
    a += _periods(plant_py, a[-1].q, v_other, [tau] * 2, 1e-3, 1)
    b += _periods(plant_c, b[-1].q, v_other, [tau] * 2, 1e-3, 1)
    # And the three-node scheme after multistep periods does not extrapolate; multistep
    # periods after it (a cached node, no history) start their history again.
    for plant, runs in ((plant_py, a), (plant_c, b)):
        runs.append(plant.advance_multirate(runs[-1].q, runs[-1].v, tau, 1e-3))
        runs += _periods(plant, runs[-1].q, runs[-1].v, [tau] * 3, 1e-3, 1)
    for x, y in zip(a, b, strict=True):
        _close(x.q, y.q)


def test_a_pd_run_converges_at_second_order_and_a_smooth_replay_as_the_three_node_one(
        distributed):
    """Under a PD (its torque jumps every sample) the extrapolation's error is second order
    in the interval: alpha's slope jumps by a fixed amount once a sample, and the
    extrapolated alpha is off by that jump times the time since it, so each sample leaves
    a velocity error of order jump h^2 (module doc). Halving the interval then divides the
    error by about 4 (> 3 here). The reference is the three-node scheme at 8 intervals."""
    settings = SimulationSettings(duration=0.5, noise_variance=0.0)
    ref = simulate(distributed, PDController(), None,
                   dataclasses.replace(settings, substeps=8), None)
    errors = []
    for n in (1, 2, 4):
        run = simulate(distributed, PDController(), None,
                       dataclasses.replace(settings, scheme="multistep", substeps=n))
        assert run.config["integration"]["scheme"] == "multistep"
        assert np.max(run.closure_residual) < 1e-13
        errors.append(float(np.max(np.abs(run.theta - ref.theta))))
    assert errors[0] < 1e-6, errors
    assert errors[0] / errors[1] > 3 and errors[1] / errors[2] > 3, errors


#: How far the multistep interval's passive guess may sit from the assembled passive joints
#: at 1 ms [rad]: the tree terms taken linear through the last two starts leave an error of
#: third order in the interval, 0.8e-9 to 1.3e-9 here (as the three-node interval's own
#: prediction, 1.3e-9 to 2e-9). A guess extrapolated another way (another weight, another
#: past node) lands 3e-9 to 2e-5 off.
PASSIVE_GUESS_RAD = 2.5e-9


def test_the_passive_guess_is_third_order_in_the_interval(distributed, state):
    """The passive joints Newton starts from, against those it assembles, over the
    multistep intervals (the third on): within PASSIVE_GUESS_RAD at 1 ms, and at least six
    times closer at half the interval (a third-order error falls eightfold, a second-order
    one fourfold)."""
    pas = distributed.idx_pas
    worst = {}
    for period in (1e-3, 5e-4):
        plant = ClosedChainPlant(distributed)
        gaps = []
        assemble = plant.assemble

        def spy(q, v, assemble=assemble, gaps=gaps):
            out = assemble(q, v)
            gaps.append(float(np.max(np.abs(q[pas] - out[0][pas]))))
            return out

        plant.assemble = spy
        _periods(plant, state.q, state.v, [np.array([3.0, -2.0, 1.0])] * 6, period, 1)
        worst[period] = max(gaps[2:])
    assert worst[1e-3] < PASSIVE_GUESS_RAD
    assert worst[5e-4] < worst[1e-3] / 6


def test_the_multistep_cap_of_the_refinement_is_matched_to_its_own_error(distributed):
    """Under the paper's noise the band refinement's cap decides a sample's cost (module
    doc of the multistep's refinement cap in docs/explanation/simulator.md). Against the
    three-node scheme at 8 intervals, over 1 s of the noisy paper scenario: halving the
    cap from 16 to 8 multiplies the three-node scheme's error (2.4e-7 rad) by about 8, and
    leaves the multistep's (9.8e-6 rad, its extrapolation's) within 0.2%. So the multistep
    declares the cap its error allows; a change that made its extrapolation as accurate as
    the three-node scheme would fail here, and the cap would have to be measured again."""
    from delta_pin.controllers import VirtualSensorController
    from delta_pin.simulation.settings import SCHEME_TABLE
    from delta_pin.trajectories import Circle, joint_reference

    settings = SimulationSettings(duration=1.0)
    ref = joint_reference(Circle(), distributed.geometry, settings.times())

    def error(**changes):
        run = simulate(distributed, VirtualSensorController(distributed.known_inertia), ref,
                       dataclasses.replace(settings, **changes))
        return float(np.max(np.abs(run.theta - truth.theta)))

    truth = simulate(distributed, VirtualSensorController(distributed.known_inertia), ref,
                     dataclasses.replace(settings, substeps=8))
    cap = SCHEME_TABLE["multistep"].friction_refine
    assert cap < SCHEME_TABLE["multirate"].friction_refine
    three_node = error(friction_refine=16), error(friction_refine=cap)
    multistep = error(scheme="multistep", friction_refine=16), error(scheme="multistep")
    assert three_node[1] > 3 * three_node[0], three_node
    assert abs(multistep[1] / multistep[0] - 1) < 0.1, multistep
    assert multistep[0] > 10 * three_node[0], (multistep, three_node)

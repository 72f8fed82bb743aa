import json
import os

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from delta_pin import DeltaParameters, FrictionParameters, ModelError, ParameterError  # noqa: E402
from delta_pin.bench.crosscheck import OPEN_LOOP_AGREEMENT_RAD, cross_check  # noqa: E402
from delta_pin.bench.mjcf import mjcf_text  # noqa: E402
from delta_pin.bench.mujoco_plant import MujocoPlant  # noqa: E402


def test_mjcf_matches_the_urdf_model(distributed):
    mj = mujoco.MjModel.from_xml_string(mjcf_text())
    assert (mj.nq, mj.nv, mj.neq, mj.nu) == (12, 12, 3, 3)
    total = sum(mj.body_mass)
    urdf_total = sum(i.mass for i in distributed.model.inertias)
    assert total == pytest.approx(urdf_total, abs=1e-5)  # only the 1e-6 kg placeholders
    plant = MujocoPlant(distributed)
    state = distributed.full_state(np.array([0.2, -0.1, 0.3]))
    plant.set_state(state.q, state.v)
    assert plant.closure_violation() < 1e-12  # the assembled state closes in MuJoCo too
    np.testing.assert_allclose(plant.mj_data.xpos[plant._platform], state.platform_position,
                               atol=1e-12)


def test_mjcf_follows_the_parameters():
    heavy = mujoco.MjModel.from_xml_string(mjcf_text(DeltaParameters(payload_mass=1.0)))
    assert sum(heavy.body_mass) == pytest.approx(
        sum(mujoco.MjModel.from_xml_string(mjcf_text()).body_mass) + 1.0)


def test_open_loop_replay_agrees_and_converges():
    coarse = cross_check(duration=0.5, mujoco_timestep=1e-3)
    fine = cross_check(duration=0.5, mujoco_timestep=2.5e-4)
    assert coarse.agrees and coarse.max_joint_difference_rad < OPEN_LOOP_AGREEMENT_RAD
    # MuJoCo approaches the exact plant as its step shrinks (an independent engine).
    assert fine.max_joint_difference_rad < 0.2 * coarse.max_joint_difference_rad
    assert coarse.closure_violation_ours_m < 1e-10 < coarse.closure_violation_mujoco_m


def test_timestep_must_divide_the_period(distributed):
    plant = MujocoPlant(distributed, timestep=3e-4)
    state = distributed.full_state(np.zeros(3))
    with pytest.raises(ModelError, match="does not divide"):
        plant.advance(state.q, state.v, np.zeros(3), 1e-3)


@pytest.mark.slow
def test_bench_reports_the_required_keys(tmp_path):
    from delta_pin.cli import main

    out = tmp_path / "bench.json"
    assert main(["bench", "--rounds", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    in_kernel = ("plant_eval_over_constraint_dynamics", "multirate_node_over_constraint_dynamics")
    if data["kernel"] != "available":  # the figures timed inside the kernel are absent
        assert all(data.get(key) is None for key in in_kernel)
        in_kernel = ()
    for key in (*in_kernel, "rtf_ours", "rtf_mujoco", "closure_violation_ours_m",
                "closure_violation_mujoco_m", "plant_period_mujoco_over_ours",
                "mj_step_over_plant_period_ours", "chain_cost_ratio"):
        assert isinstance(data[key], float) and data[key] > 0, key
    assert data["closure_violation_ours_m"] < 1e-10
    figures = data["figures"]  # one round: the chain's cost is its run over the ideal one's
    assert data["chain_cost_ratio"] == pytest.approx(
        figures["paper_run_chain_s"]["median"] / figures["paper_run_ours_s"]["median"],
        rel=1e-12)
    if in_kernel:  # one round: the sample's cost is the run's over 5000 samples, in cd calls
        figures = data["figures"]
        assert data["paper_sample_over_constraint_dynamics"] == pytest.approx(
            figures["paper_run_ours_s"]["median"] / 5000
            / figures["constraint_dynamics_cpp_s"]["median"], rel=1e-12)


def test_a_mujoco_run_records_mujocos_integrator(distributed):
    import dataclasses

    from delta_pin.controllers import PDController
    from delta_pin.simulation.settings import SimulationSettings
    from delta_pin.simulation.simulator import simulate

    settings = dataclasses.replace(SimulationSettings(duration=0.05), closure_bound=0.1)
    r = simulate(distributed, PDController(), None, settings,
                 plant=MujocoPlant(distributed, timestep=5e-4))
    assert r.config["integration"]["scheme"] == "mujoco"
    assert r.config["integration"]["timestep"] == 5e-4


# --- MuJoCo's friction in a compiled callback ---------------------------------------------

STRIBECK = FrictionParameters(gamma1=(0.3, 0.2, 0.5), gamma2=(40.0, 10.0, 80.0),
                              gamma3=(5.0, 60.0, 10.0), gamma4=(0.6, 0.5, 0.4),
                              gamma5=(50.0, 100.0, 10.0), gamma6=(0.9, 0.9, 0.9))
SAME_FORCES_RAD = 1e-13  # the two friction paths differ only in the order of the sums


@pytest.mark.parametrize("friction", [FrictionParameters(), STRIBECK],
                         ids=["table_I", "live_stribeck"])
def test_the_compiled_friction_gives_the_python_forces(distributed, friction):
    """Euler holds every force over a step, so the compiled callback and the per-step
    Python friction (``FrictionParameters.torque``, the other implementation) give the same
    motion over 2 ms of 0.25 ms steps; with a live Stribeck term too."""
    state = distributed.full_state(np.array([0.1, 0.2, -0.1]), np.array([0.5, -0.3, 0.2]))
    tau = np.array([0.3, -0.2, 0.1])
    out = {}
    for way in ("compiled", "python"):
        plant = MujocoPlant(distributed, friction, timestep=2.5e-4, friction_in=way)
        assert plant.friction_in == way
        out[way] = plant.advance(state.q, state.v, tau, 2e-3)
    np.testing.assert_allclose(out["compiled"].q, out["python"].q, rtol=0, atol=SAME_FORCES_RAD)
    np.testing.assert_allclose(out["compiled"].v, out["python"].v, rtol=0, atol=1e-11)
    np.testing.assert_allclose(out["compiled"].a_start, out["python"].a_start, rtol=0,
                               atol=1e-9)
    # Without friction the motion is another: the forces are there.
    bare = MujocoPlant(distributed, FrictionParameters.none(), timestep=2.5e-4)
    moved = bare.advance(state.q, state.v, tau, 2e-3)
    assert np.max(np.abs(moved.v - out["compiled"].v)) > 1e-3


def test_the_callback_leaves_other_models_alone_and_forgets_a_collected_plant(distributed):
    import gc

    from delta_pin.bench.mujoco_friction import load_library

    lib = load_library()
    before = lib.dp_friction_registered()
    plant = MujocoPlant(distributed, timestep=5e-4)
    assert lib.dp_friction_registered() == before + 1
    state = distributed.full_state(np.zeros(3), np.array([0.5, -0.3, 0.2]))
    plant.advance(state.q, state.v, np.zeros(3), 1e-3)  # installs the callback
    other = mujoco.MjModel.from_xml_string(mjcf_text(timestep=5e-4))  # not registered
    runs = []
    for installed in (True, False):
        mujoco.set_mjcb_passive(lib.dp_friction_passive if installed else None)
        d = mujoco.MjData(other)
        d.qvel[:] = 0.4
        mujoco.mj_step(other, d, nstep=4)
        runs.append(d.qvel.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    del plant
    gc.collect()
    assert lib.dp_friction_registered() == before


def test_another_passive_callback_is_not_replaced(distributed):
    from delta_pin import ParameterError

    with pytest.raises(ParameterError, match="friction_in.*'ode'.*compiled"):
        MujocoPlant(distributed, friction_in="ode")
    plant = MujocoPlant(distributed)
    python = MujocoPlant(distributed, friction_in="python")
    state = distributed.full_state(np.zeros(3))
    calls = []
    mujoco.set_mjcb_passive(lambda m, d: calls.append(1))
    try:
        with pytest.raises(ModelError, match="mjcb_passive.*already set.*friction_in='python'"):
            plant.advance(state.q, state.v, np.zeros(3), 1e-3)
        python.advance(state.q, state.v, np.zeros(3), 1e-3)  # leaves it alone
        assert calls and mujoco.get_mjcb_passive() is not None
    finally:
        mujoco.set_mjcb_passive(None)


def test_without_a_c_compiler_the_friction_runs_in_python_and_says_so(tmp_path):
    """A fresh process with an empty cache and CC=/bin/false."""
    import subprocess
    import sys

    code = ("from delta_pin import DeltaModel; from delta_pin.bench.mujoco_plant import "
            "MujocoPlant; p = MujocoPlant(DeltaModel.from_parameters()); "
            "print(p.friction_in); print(p.integration_info()['friction'])")
    env = {**os.environ, "CC": "/bin/false", "DELTA_PIN_CACHE": str(tmp_path)}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    way, said = run.stdout.splitlines()
    assert way == "python" and "unavailable" in said and "compiling" in said
    assert "friction callback is unavailable" in run.stderr and "from Python" in run.stderr


# --- Drake as a third plant, and the work-precision comparison ---------------------------

import dataclasses  # noqa: E402

from delta_pin import DeltaModel  # noqa: E402

needs_drake = pytest.mark.skipif(__import__("importlib").util.find_spec("pydrake") is None,
                                 reason="Drake is not installed (pip install 'delta-pin[drake]')")


@pytest.mark.slow
@needs_drake
def test_drake_follows_the_exact_plant_open_loop_and_holds_its_closures():
    """The same torques for 1 s: at 0.25 ms Drake's SAP stays within 1e-4 rad of the exact
    plant (it converges towards it as its step shrinks) with ball-constraint gaps below
    1e-8 m; the reference has Drake's own transmissions' reflected inertia."""
    from delta_pin.bench.crosscheck import TorqueReplay, replay_torques
    from delta_pin.bench.drake_plant import DrakePlant
    from delta_pin.simulation.settings import SimulationSettings
    from delta_pin.simulation.simulator import simulate

    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    torques = replay_torques(model, 1.0)
    settings = SimulationSettings(duration=1.0, noise_variance=0.0)
    ours = simulate(model, TorqueReplay(torques), None, settings, friction)
    errors = []
    for step in (1e-3, 2.5e-4):
        plant = DrakePlant(model, friction, timestep=step)
        run = simulate(model, TorqueReplay(torques), None,
                       dataclasses.replace(settings, closure_bound=1e-3), friction, plant=plant)
        errors.append(np.max(np.abs(run.theta - ours.theta)))
        assert run.config["integration"]["solver"] == "SAP"
    assert errors[1] < 1e-4 and errors[1] < 0.1 * errors[0]
    assert np.max(run.closure_residual) < 1e-8


@pytest.mark.slow
@needs_drake
def test_the_precision_bench_records_points_and_diverged_runs(monkeypatch, tmp_path):
    import json

    from delta_pin.bench import precision

    monkeypatch.setattr(precision, "CASES", {"open_loop": 0.2})
    monkeypatch.setattr(precision, "DIVERGED_GAP", 1e-5)  # MuJoCo's 0.8 mm gap: "diverged"
    chosen = [precision.Setting("delta_pin", "multirate 1 substep", "multirate", 1),
              precision.Setting("mujoco", "Euler 1 ms", integrator="Euler", timestep=1e-3),
              precision.Setting("drake", "SAP 1 ms", timestep=1e-3)]
    result = precision.run_precision(rounds=1, settings=chosen)
    points = {p["engine"]: p for p in result["points"]}
    assert set(points) == {"delta_pin", "mujoco", "drake"}
    assert points["mujoco"]["diverged"] and points["mujoco"]["max_theta_error_rad"] is None
    assert not points["drake"]["diverged"]
    assert points["delta_pin"]["max_closure_m"] < 1e-12
    assert result["references"]["open_loop"]["halving_change_rad"] < precision.REFERENCE_TOL
    paths = precision.write_precision(result, tmp_path / "p.json")
    listed = json.loads(paths[0].read_text())
    assert {tuple(sorted(p)) for p in listed} == {(
        "case", "cost_s_per_sim_s", "diverged", "engine", "engine_cost_s_per_sim_s",
        "error_over_motion", "max_closure_m", "max_theta_error_rad", "motion_rad",
        "period_call_s_per_sim_s", "setting")}
    for p in listed:  # three costs a point (from different runs: no order between them)
        assert all(p[k] > 0 for k in ("engine_cost_s_per_sim_s", "period_call_s_per_sim_s",
                                      "cost_s_per_sim_s")), p
    # In one clocked run the clocks nest: the bare engine inside the period calls inside
    # the whole run, for every engine.
    prepared = precision._case("open_loop", DeltaModel.from_parameters())
    for setting in chosen:
        run = precision._run(setting, prepared, DeltaModel.from_parameters(),
                             FrictionParameters(), clocked=True)
        assert 0 < run.engine < run.period_calls < run.wall, (setting, run)
    costs = json.loads(paths[1].read_text())["costs"]
    assert {(r["case"], r["peer"]) for r in costs} == {("open_loop", "mujoco"),
                                                       ("open_loop", "drake")}
    assert all(p.exists() for p in paths)


@pytest.mark.slow
def test_a_missing_engine_is_named_and_the_rest_runs(monkeypatch, capsys):
    import importlib.util

    from delta_pin.bench import precision

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name in ("pydrake", "mujoco") else real(name, *a))
    monkeypatch.setattr(precision, "CASES", {"open_loop": 0.1})
    monkeypatch.setattr(precision, "ladder", lambda period, mujoco, drake, **kw: [
        precision.Setting("delta_pin", "multirate 1 substep", "multirate", 1)]
        + ([precision.Setting("drake", "SAP 1 ms", timestep=1e-3)] if drake else []))
    result = precision.run_precision(rounds=1)
    err = capsys.readouterr().err
    assert "pip install 'delta-pin[drake]'" in err and "pip install 'delta-pin[bench]'" in err
    assert [p["engine"] for p in result["points"]] == ["delta_pin"]


def test_the_engine_clock_counts_the_plants_own_time_and_nothing_else(distributed):
    """The kernel's own C++ clock is inside the engine clock, which is inside the run's
    wall time; the clock forwards what the simulator asks of the plant."""
    import time

    from delta_pin.bench import precision
    from delta_pin.simulation.native import NativePlant
    from delta_pin.simulation.settings import SimulationSettings
    from delta_pin.simulation.simulator import simulate

    if os.environ.get("DELTA_PIN_NO_NATIVE"):
        pytest.skip("compiled kernel disabled by DELTA_PIN_NO_NATIVE")
    plant = NativePlant(distributed)
    clock = precision.EngineClock(plant)
    assert hasattr(clock, "advance_multirate") and hasattr(clock, "advance")
    mj_clock = precision.EngineClock(MujocoPlant(distributed))
    assert not hasattr(mj_clock, "advance_multirate")  # MuJoCo keeps its one scheme
    settings = SimulationSettings(duration=0.2, noise_variance=0.0)
    start = time.perf_counter()
    run = simulate(distributed, precision.PDController(), None, settings, plant=clock)
    wall = time.perf_counter() - start
    assert run.error is None and run.config["integration"]["scheme"] == "multirate"
    assert 0 < plant.kernel_seconds <= clock.seconds < wall


@pytest.mark.slow
def test_the_memory_figure_is_the_childs_own_not_its_parents():
    """Linux's ru_maxrss survives execve: a child of a 400 MB process would say 400 MB.
    The figure must not move with the parent's size (it did, by the parent's whole size)."""
    from delta_pin.bench.run import peak_memory_of_one_run_mb

    alone = peak_memory_of_one_run_mb()
    ballast = np.ones(50_000_000)  # 400 MB, touched
    beside = peak_memory_of_one_run_mb()
    assert ballast.sum() == 50_000_000
    assert abs(beside - alone) < 0.2 * alone and beside < 350


def test_the_replay_harness_moves_every_engine_as_the_simulator_does(distributed, monkeypatch):
    """The open loop's harness calls each plant as the closed-loop simulator does: theta at
    every sample and the largest closure gap equal a run of the same torques through
    ``simulate`` (TorqueReplay as its controller) to the bit, for our schemes and for
    MuJoCo; a gap past the bound, an angle past the workspace, or a non-finite torque is a
    diverged run, not an error."""
    import dataclasses

    from delta_pin.bench import precision
    from delta_pin.simulation.simulator import simulate

    monkeypatch.setattr(precision, "CASES", {"open_loop": 0.2})
    make, reference, settings, torques = precision._case("open_loop", distributed)
    friction = FrictionParameters()
    for setting in (precision.Setting("delta_pin", "multistep", "multistep", 1),
                    precision.Setting("delta_pin", "rk4", "rk4", 8),
                    precision.Setting("mujoco", "Euler", integrator="Euler", timestep=5e-4)):
        if setting.engine == "delta_pin":
            s = dataclasses.replace(settings, scheme=setting.scheme, substeps=setting.substeps)
        else:
            s = dataclasses.replace(settings, closure_bound=precision.DIVERGED_GAP)
        theta, gap = precision.replay(precision._plant(setting, distributed, friction),
                                      distributed, torques, s)
        run = simulate(distributed, make(), reference, s, friction,
                       plant=precision._plant(setting, distributed, friction))
        np.testing.assert_array_equal(theta, run.theta)
        assert gap == float(np.max(run.closure_residual))
    mj = precision.Setting("mujoco", "Euler", integrator="Euler", timestep=5e-4)
    tight = dataclasses.replace(settings, closure_bound=1e-5)  # MuJoCo's gap is 0.8 mm
    assert precision.replay(precision._plant(mj, distributed, friction), distributed,
                            torques, tight)[0] is None
    ours = precision.Setting("delta_pin", "multistep", "multistep", 1)
    narrow = dataclasses.replace(settings, max_joint_angle=1e-4)  # it reaches 2.3e-4 rad
    assert precision.replay(precision._plant(ours, distributed, friction), distributed,
                            torques, narrow)[0] is None
    bad = torques.copy()
    bad[5, 1] = np.nan
    theta, gap = precision.replay(precision._plant(ours, distributed, friction), distributed,
                                  bad, settings)
    assert theta is None and np.isnan(gap)


@pytest.mark.slow
@needs_drake
@pytest.mark.parametrize("friction_in", ["diagram", "python"])
def test_drake_takes_every_step_of_every_period(friction_in):
    """1000 periods of 1 ms in steps of 0.1 ms: exactly 10 updates each, and the clock at
    k dt exactly (an accumulated t + dt drifts below it, 0.99999999999991 s after 10000
    steps here, and an expert set-up saw Drake take no update on a target that fell short),
    whether a period is one AdvanceTo (the friction in the diagram) or one a step."""
    from delta_pin.bench.drake_plant import DrakePlant

    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    plant = DrakePlant(model, friction, timestep=1e-4, friction_in=friction_in)
    state = model.full_state(np.zeros(3))
    q, v = state.q, state.v
    for _ in range(1000):
        out = plant.advance(q, v, np.zeros(3), 1e-3)
        q, v = out.q, out.v
    assert plant.simulator.get_num_unrestricted_updates() == 10000  # how MbP steps
    assert plant.simulator.get_context().get_time() == 10000 * 1e-4


@pytest.mark.slow
def test_mujoco_set_up_as_its_experts_would_closes_its_loops_and_follows_closer():
    """Stiff connects and 1e-10 kg placeholders (an outside expert's set-up): the gap falls
    from MuJoCo's default 0.8 mm to nanometres, and at 0.25 ms the joints follow the exact
    plant an order of magnitude closer (measured 2.8e-5 against 2.6e-6 rad over 1 s)."""
    from delta_pin.bench.mjcf import EXPERT_SETUP, MujocoSetup

    soft = cross_check(duration=0.5, mujoco_timestep=2.5e-4)
    stiff = cross_check(duration=0.5, mujoco_timestep=2.5e-4, setup=EXPERT_SETUP)
    assert soft.closure_violation_mujoco_m > 1e-4 > 1e-8 > stiff.closure_violation_mujoco_m
    assert stiff.max_joint_difference_rad < 0.2 * soft.max_joint_difference_rad
    with pytest.raises(ParameterError, match="solref_steps"):
        MujocoSetup("stiff", solref_steps=1.0)


@pytest.mark.slow
def test_the_moving_open_loop_replays_the_circle_and_moves_the_robot():
    """The closed loop's torques, replayed from its rest on its plant, give its angles back
    (to round-off: the same period calls); that motion is tenths of a radian, where the
    small sines' case stays inside the friction band."""
    from delta_pin import DeltaModel
    from delta_pin.bench import precision
    from delta_pin.controllers.pd import PDController
    from delta_pin.simulation.plants import make_plant
    from delta_pin.simulation.settings import SimulationSettings
    from delta_pin.simulation.simulator import simulate
    from delta_pin.trajectories import Circle, joint_reference

    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    settings = SimulationSettings(duration=0.4, sample_period=precision.OPEN_LOOP_PERIOD,
                                  noise_variance=0.0)
    reference = joint_reference(Circle(), model.geometry, settings.times())
    closed = simulate(model, PDController(), reference, settings, friction)
    torques = precision.circle_torques(model, friction, 0.4)
    np.testing.assert_array_equal(torques, closed.tau)
    theta, gap = precision.replay(make_plant(model, friction)[0], model, torques, settings)
    np.testing.assert_allclose(theta, closed.theta, atol=1e-12)
    assert np.max(np.ptp(theta, axis=0)) > 0.05
    still = precision.replay(make_plant(model, friction)[0], model,
                             precision.replay_torques(model, 0.4, settings.sample_period),
                             settings)[0]
    assert np.max(np.ptp(still, axis=0)) < 1e-3


@needs_drake
def test_drakes_friction_in_the_diagram_is_the_law():
    """Inside the diagram the motors' joint damping is g6 and the system feeding the
    applied generalised forces gives the rest of the law, -(g1 (tanh g2 w - tanh g3 w) +
    g4 tanh g5 w), written out here from Section 6; every other dof gets nothing."""
    from delta_pin.bench.drake_plant import DrakePlant

    model = DeltaModel.from_parameters()
    friction = FrictionParameters(gamma1=(0.7, 0.6, 5.0), gamma3=(10.0, 4.0, 7.0))
    plant = DrakePlant(model, friction, timestep=1e-3)
    w = np.array([0.3, -0.05, 0.002])
    state = model.full_state(np.array([0.1, -0.2, 0.3]), w)
    plant.set_state(state.q, state.v)
    force = plant.plant.get_applied_generalized_force_input_port().Eval(plant.context)
    g = [np.array(getattr(friction, f"gamma{k}")) for k in range(1, 7)]
    expected = -(g[0] * (np.tanh(g[1] * w) - np.tanh(g[2] * w)) + g[3] * np.tanh(g[4] * w))
    np.testing.assert_allclose(force[plant._act], expected, rtol=1e-14, atol=1e-15)
    assert np.count_nonzero(force) == 3
    for name, g6 in zip(model.actuated_names, friction.gamma6, strict=True):
        assert plant.plant.GetJointByName(name).default_damping() == g6


def test_mujocos_merged_bodies_and_joint_damping_keep_the_dynamics():
    """The expert set-up writes the elbow's two hinges and the platform's three slides in
    one body each (no placeholder mass left) and the viscous term as joint damping: the
    accelerations at a moving state equal those of the placeholder chain with the whole law
    in the callback, to the placeholders' 1e-10 kg; the passive force on each motor is the
    whole law, -tau_F(w) (Section 6), either way."""
    import dataclasses as dc

    import mujoco

    from delta_pin.bench.mjcf import EXPERT_SETUP

    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    chain = dc.replace(EXPERT_SETUP, bodies="chain", viscous="callback")
    merged_model = mujoco.MjModel.from_xml_string(mjcf_text(setup=EXPERT_SETUP))
    chain_model = mujoco.MjModel.from_xml_string(mjcf_text(setup=chain))
    assert merged_model.nbody == chain_model.nbody - 5  # 3 elbow crosses, 2 slides gone
    assert merged_model.body_mass[1:].min() > 1e-3  # no placeholder
    assert chain_model.body_mass[1:].min() == 1e-10
    w = np.array([0.3, -0.05, 0.002])
    state = model.full_state(np.array([0.1, -0.2, 0.3]), w)
    v = state.v
    out = {}
    for name, setup in (("merged", EXPERT_SETUP), ("chain", chain)):
        plant = MujocoPlant(model, friction, timestep=1e-3, setup=setup)
        plant._compiled.install()
        plant.set_state(state.q, v)
        d = plant.mj_data
        out[name] = (d.qacc[plant._v_map].copy(),
                     (d.qfrc_passive[plant._act_dofs]).copy())
    law = -friction.torque(v[model.idx_act])
    for name in out:
        np.testing.assert_allclose(out[name][1], law, rtol=1e-13, atol=1e-15)
    a_m, a_c = out["merged"][0], out["chain"][0]
    assert np.max(np.abs(a_m - a_c)) < 1e-6 * np.max(np.abs(a_c)), (a_m, a_c)


def test_the_mujoco_search_keeps_the_cheapest_at_each_accuracy_and_stops_a_family_early():
    """On a made-up landscape (error dt^2 / k, cost (1 + k/100) / dt, k the family's
    index from 1): every
    family runs coarse to fine and stops at the first step reaching the finest accuracy,
    and each accuracy's winner is the cheapest candidate reaching it, found by hand here."""
    from delta_pin.bench import mujoco_search as ms

    fams = ms.families(1e-3)
    steps = [dt for dt in ms.SEARCH_SPACE["timestep"][0] if abs(1e-3 / dt - round(1e-3 / dt))
             < 1e-9]
    assert steps == [1e-3, 5e-4, 2.5e-4, 2e-4, 1e-4, 5e-5]  # 2 and 0.4 ms do not divide 1 ms
    assert len(fams) == 3 * 2 * 2 * 2 and all(len(f) == len(steps) for f in fams)
    index = {c: k + 1 for k, f in enumerate(fams) for c in f}
    calls = []

    def measure(c):
        calls.append(c)
        return (c.timestep ** 2 / index[c], (1 + index[c] / 100) / c.timestep, 0.0)

    found = ms.search(1e-3, 1e-8, (1e-6, 1e-8), measure)
    # Family k stops at the first dt with dt^2 <= 1e-8 k.
    for k in range(1, len(fams) + 1):
        ran = [c for c in calls if index[c] == k]
        first = next(dt for dt in steps if dt ** 2 / k <= 1e-8)
        assert [c.timestep for c in ran] == steps[:steps.index(first) + 1]
    # 1e-6: every family reaches it at 1 ms; the cheapest there is k = 1.
    assert found["best_at"]["1e-06"] == fams[0][0].name
    # 1e-8: dt^2 <= 1e-8 k. 0.5 ms needs k >= 25 (none); 0.25 ms needs k >= 7, cost
    # 4000 (1.07) = 4280, against 0.2 ms from k = 4 at 5000 (1.04) = 5200: family 7.
    assert found["best_at"]["1e-08"] == fams[6][2].name
    assert [c.name for c in found["winners"]] == [fams[0][0].name, fams[6][2].name]
    assert all(p["diverged"] is False for p in found["candidates"])


@pytest.mark.slow
def test_the_searchs_winners_are_timed_with_the_ladder_and_kept_in_the_json(monkeypatch,
                                                                          tmp_path):
    """With no settings given, each case first searches MuJoCo's space; the winner at each
    accuracy joins the timed points (named "search: ..."), and the search's candidates and
    winners are in the info JSON."""
    import json

    from delta_pin.bench import mujoco_search, precision

    monkeypatch.setattr(precision, "CASES", {"open_loop": 0.1})
    monkeypatch.setattr(precision, "ladder", lambda period, mujoco, drake, **kw: [
        precision.Setting("delta_pin", "multistep 1 substep", "multistep", 1)])
    monkeypatch.setattr(mujoco_search, "SEARCH_SPACE", {
        **mujoco_search.SEARCH_SPACE, "integrator": (("RK4",), "RK4 only"),
        "viscous": (("damping",), ""), "solref_steps": ((2.0,), ""),
        "tolerance": ((1e-12,), ""), "timestep": ((2e-3, 1e-3), "")})
    result = precision.run_precision(rounds=1, drake=False)
    found = result["mujoco_search"]["open_loop"]
    assert [c["timestep"] for c in found["candidates"]] == [2e-3, 1e-3]
    winners = {name for name in found["best_at"].values() if name}
    timed = {p["setting"] for p in result["points"] if p["engine"] == "mujoco"}
    assert timed == {f"search: {name}" for name in winners} and timed
    paths = precision.write_precision(result, tmp_path / "p.json")
    info = json.loads(paths[1].read_text())
    assert info["mujoco_search"]["open_loop"]["best_at"] == found["best_at"]
    assert "winners" not in info["mujoco_search"]["open_loop"]

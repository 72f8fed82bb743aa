"""Identification: the closed-chain regressor, base parameters, excitation and the fit."""

import dataclasses
import json

import numpy as np
import pytest

from delta_pin import DeltaModel, DeltaParameters, FrictionParameters
from delta_pin.analysis.validation import validate
from delta_pin.cli import main
from delta_pin.identification import ClosedChainRegressor, FrictionShape
from delta_pin.identification.excitation import (
    ExcitationSettings,
    design_excitation,
    regressor_condition,
    simulate_excitation,
)
from delta_pin.identification.fit import (
    IdentificationError,
    IdentificationSettings,
    identify,
    structure,
)
from delta_pin.io.logs import JointLog
from delta_pin.robot.model_check import random_states
from delta_pin.trajectories import Circle, joint_reference

#: W pi against M theta_ddot + C theta_dot + G + tau_F from DeltaModel.dynamics (CRBA and
#: RNEA on the projected tree: another path through Pinocchio).
REGRESSOR_TOL = 1e-10
#: A noiseless log with its true rates: the fit is exact but for round-off of a
#: least-squares problem of condition ~200 on torques of a few N m.
EXACT_REL = 1e-6
PAYLOAD = 0.3
FRICTION_SCALE = 1.5


@pytest.fixture(scope="module")
def nominal():
    return DeltaModel.from_parameters(), FrictionParameters()


@pytest.fixture(scope="module")
def regressor(nominal):
    model, friction = nominal
    return ClosedChainRegressor(model, FrictionShape.of(friction))


@pytest.fixture(scope="module")
def base(regressor):
    return structure(regressor)


@pytest.fixture(scope="module")
def design(regressor, base, nominal):
    return design_excitation(regressor, base, nominal[1],
                             ExcitationSettings(iterations=60, restarts=4))


@pytest.fixture(scope="module")
def truth():
    """The robot to identify: a 0.3 kg payload and friction x 1.5."""
    model = DeltaModel.from_parameters(DeltaParameters().replace(payload_mass=PAYLOAD))
    return model, FrictionParameters().scaled(FRICTION_SCALE)


def _true_base(truth, base):
    model, friction = truth
    return base.of(ClosedChainRegressor(model, FrictionShape.of(friction)).parameters(friction))


def test_the_regressor_gives_the_closed_chains_torques(regressor, nominal):
    model, friction = nominal
    rng = np.random.default_rng(2)
    pi = regressor.parameters(friction)
    for theta, theta_dot, _ in random_states(model.geometry, 15, rng):
        theta_ddot = rng.normal(0, 20, 3)
        mass, coriolis, grav = model.dynamics(theta, theta_dot)
        expected = mass @ theta_ddot + coriolis + grav + friction.torque(theta_dot)
        tau = regressor.rows(theta, theta_dot, theta_ddot) @ pi
        assert np.max(np.abs(tau - expected)) < REGRESSOR_TOL


def test_base_parameters_reproduce_the_torques_and_name_the_rest(regressor, base, nominal):
    rng = np.random.default_rng(5)
    states = random_states(nominal[0].geometry, 30, rng)
    theta = np.array([s[0] for s in states])
    w = regressor.stack(theta, rng.normal(0, 2, theta.shape), rng.normal(0, 20, theta.shape))
    pi = regressor.parameters(nominal[1])
    assert np.max(np.abs(base.columns(w) @ base.of(pi) - w @ pi)) < REGRESSOR_TOL
    assert base.rank == np.linalg.matrix_rank(w / np.linalg.norm(w, axis=0).clip(1e-300),
                                              tol=1e-8)
    unidentifiable = base.unidentifiable_names()
    # Bodies that only translate show no rotational inertia; the slides' x and y moments
    # and the motors' upper arms about axes other than their own act on nothing.
    assert "platform.Ixx" in unidentifiable and "platform_x_slide.Izz" in unidentifiable
    # A massless slide moving along x alone: its mass is a base parameter by itself.
    assert "platform_x_slide.m" in base.groupings()
    # The Stribeck columns are absent for Table I's shape (gamma2 = gamma3).
    assert not any(n.startswith("stribeck") for n in regressor.names)


@pytest.mark.slow
def test_the_excitation_is_better_conditioned_than_the_papers_circle(design, regressor, base):
    t = np.arange(60) * 2.0 / 60
    circle = joint_reference(Circle(), regressor.model.geometry, t)
    circle_cond = regressor_condition(regressor, base, circle.theta, circle.theta_dot,
                                      circle.theta_ddot)
    assert design.condition_number < 1e3 < circle_cond
    # Inside the limits it was designed for, and starting at rest.
    assert np.all(design.peak_velocity <= np.array(design.limits["velocity_rad_s"]))
    assert np.all(design.peak_torque <= np.array(design.limits["effort_n_m"]))
    _, rate, acc = design.trajectory.evaluate([0.0])
    assert np.max(np.abs(rate)) < 1e-12 and np.max(np.abs(acc)) < 1e-9


@pytest.fixture(scope="module")
def noiseless_run(design, truth):
    model, friction = truth
    return simulate_excitation(design.trajectory, model, friction, 6.0, 0.0, 0)


@pytest.mark.slow
def test_a_noiseless_log_gives_the_base_parameters_and_the_payload(noiseless_run, nominal,
                                                                    base, truth):
    r = noiseless_run
    log = JointLog(r.t, r.theta, r.tau, r.theta_dot, r.theta_ddot)
    result = identify(log, nominal[0], nominal[1], base=base)
    true_b = _true_base(truth, base)
    assert np.all(np.abs(result.estimate - true_b) <= EXACT_REL * np.abs(true_b) + 1e-9)
    payload, _ = result.change_of("platform.m")
    assert payload == pytest.approx(PAYLOAD, abs=1e-6)
    np.testing.assert_allclose(result.friction.gamma4, truth[1].gamma4, rtol=EXACT_REL)
    np.testing.assert_allclose(result.friction.gamma6, truth[1].gamma6, rtol=EXACT_REL)


@pytest.mark.slow
def test_a_noisy_log_gives_the_payload_friction_and_a_better_zeta(design, nominal, base,
                                                                  truth, tmp_path):
    """20 s at 1 kHz, angle noise of variance 1e-8 rad^2: the payload within 2 %, the
    friction levels within 5 %, and the validator's zeta along the true states ten times
    closer to the truth with the identified model than with Table II/I."""
    model, friction = truth
    run = simulate_excitation(design.trajectory, model, friction, 20.0, 1e-8, 3)
    log = JointLog(run.t, run.theta_measured, run.tau)
    result = identify(log, nominal[0], nominal[1], base=base,
                      settings=IdentificationSettings(keep_nominal=True))
    payload, _ = result.change_of("platform.m")
    assert payload == pytest.approx(PAYLOAD, rel=0.02)
    np.testing.assert_allclose(result.friction.gamma4, friction.gamma4, rtol=0.05)
    np.testing.assert_allclose(result.friction.gamma6, friction.gamma6, rtol=0.05)
    # Holding out the last fifth: the model's error there is the fit's own.
    assert np.all(result.rms("holdout") < 1.5 * result.rms("fit"))

    from delta_pin.identification.outputs import write_identification

    # An identified URDF only when every body can exist: this fit's full parameters are
    # 6 deviations from any consistent robot, and the consistent fit writes it.
    with pytest.raises(IdentificationError, match="--method consistent"):
        write_identification(result, nominal[0], tmp_path / "wls")
    assert not (tmp_path / "wls").exists()
    result = identify(log, nominal[0], nominal[1], base=base,
                      settings=IdentificationSettings(method="consistent"))
    write_identification(result, nominal[0], tmp_path)
    identified = DeltaModel.from_urdf(tmp_path / "identified.urdf")
    exact = JointLog(run.t, run.theta, run.tau, run.theta_dot, run.theta_ddot)
    errors = {}
    for name, m, f in (("identified", identified, result.friction),
                       ("nominal", nominal[0], nominal[1])):
        zeta = validate(exact, m, f).zeta
        errors[name] = np.sqrt(np.mean((zeta - run.zeta) ** 2))
    assert errors["identified"] <= 0.1 * errors["nominal"], errors


@pytest.mark.slow
def test_bounded_least_squares_keeps_single_masses_and_levels_non_negative(noiseless_run,
                                                                         nominal, base):
    """With the true rates the unbounded fit is exact and already feasible, so the bounds
    change nothing. On a log whose torques have the wrong sign (a motor wired backwards)
    the unbounded fit negates every parameter; the bounded one keeps each base parameter
    that is a single mass or friction level at or above zero."""
    from delta_pin.identification.fit import _nonnegative

    r = noiseless_run
    log = JointLog(r.t, r.theta, r.tau, r.theta_dot, r.theta_ddot)
    free = identify(log, nominal[0], nominal[1], base=base)
    bounded = identify(log, nominal[0], nominal[1], base=base,
                       settings=IdentificationSettings(bounded=True))
    np.testing.assert_allclose(bounded.estimate, free.estimate, rtol=1e-6, atol=1e-9)
    backwards = JointLog(r.t, r.theta, -r.tau, r.theta_dot, r.theta_ddot)
    loose = IdentificationSettings(keep_nominal=True, max_relative_std=1e9)
    single = _nonnegative(base)
    assert single.sum() == 8  # the two slides' masses and the six friction levels
    with pytest.raises(IdentificationError, match="joint 1 a negative Coulomb level .*"
                                                  "or fit with --bounded"):
        identify(backwards, nominal[0], nominal[1], base=base, settings=loose)
    held = identify(backwards, nominal[0], nominal[1], base=base,
                    settings=dataclasses.replace(loose, bounded=True))
    assert np.all(held.estimate[single] >= 0)


@pytest.mark.slow
def test_bad_logs_are_refused_and_nothing_is_fitted(noiseless_run, nominal, base):
    r = noiseless_run
    short = JointLog(r.t[:400], r.theta[:400], r.tau[:400])  # 0.4 s, filtered rates
    with pytest.raises(IdentificationError, match="gives 38 samples to fit 48 base "
                                                  "parameters"):
        identify(short, nominal[0], nominal[1], base=base)
    # A robot that does not move: held at home, the gravity torque logged for 4 s.
    model, friction = nominal
    home = model.geometry.inverse_kinematics(np.array([0.0, 0.0, -0.3]))
    still = JointLog(np.arange(4000) * 1e-3, np.tile(home, (4000, 1)),
                     np.tile(model.inverse_dynamics(home, np.zeros(3), np.zeros(3)),
                             (4000, 1)))
    with pytest.raises(IdentificationError, match=r"gives 0 samples .* a joint slower than "
                                                  r"its Coulomb band .*does the robot move"):
        identify(still, model, friction, base=base)
    # The paper's circle, exact torques from the model itself: it moves the platform in
    # one plane at one speed, and leaves most base parameters unexcited.
    model, friction = nominal
    t = np.arange(4000) * 1e-3
    ref = joint_reference(Circle(), model.geometry, t)
    tau = np.array([model.inverse_dynamics(a, b, c) + friction.torque(b)
                    for a, b, c in zip(ref.theta, ref.theta_dot, ref.theta_ddot, strict=True)])
    circle = JointLog(t, ref.theta, tau, ref.theta_dot, ref.theta_ddot)
    with pytest.raises(IdentificationError, match=r"does not identify \d+ of the 48 base "
                                                  r"parameters to 10% .*: \S+ \((\d+%|not "
                                                  r"determined)\)"):
        identify(circle, model, friction, base=base)
    tau = r.tau.copy()
    tau[1000:1010, 1] = 20.0  # flat at the motor's 20 N m
    with pytest.raises(IdentificationError, match="joint 2 sits at its limit 20 N m from "
                                                  "t = 1"):
        identify(JointLog(r.t, r.theta, tau, r.theta_dot, r.theta_ddot), nominal[0],
                 nominal[1], base=base)


@pytest.mark.slow
def test_the_cli_excites_simulates_identifies_and_refuses_bad_input(tmp_path, capsys):
    from delta_pin.robot.serial import EXAMPLE_ARMS, example_robot_data_dir

    traj, log = tmp_path / "exc.csv", tmp_path / "log.csv"
    assert main(["excite", "--out", str(traj), "--iterations", "20", "--duration", "4",
                 "--simulate", str(log), "--payload", "0.3", "--with-rates"]) == 0
    info = json.loads(traj.with_suffix(".json").read_text())
    assert info["condition_number"] < info["condition_number_paper_circle"]
    out = tmp_path / "ident"
    assert main(["identify", str(log), "--out", str(out), "--holdout", "0.25"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["base_parameters"]) == 48
    assert main(["validate", str(log), "--model", str(out / "robot.toml"),
                 "--out", str(tmp_path / "v")]) == 0
    residual = json.loads((tmp_path / "v" / "summary.json").read_text())
    # The log's own robot, up to the physically consistent realisation of its base
    # parameters (each within a few of the fit's deviations, here ~1e-10 relative).
    assert max(residual["inverse_dynamics_residual_max"]) < 1e-7
    capsys.readouterr()
    serial = str(example_robot_data_dir() / EXAMPLE_ARMS["ur5"])
    for argv, expected in (
            (["identify", str(log), "--model", serial], "a closed chain"),
            (["identify", str(log), "--friction-shape", "gamma5=50,1e9,10"],
             "rates from 0.001 to 10000 s/rad"),
            (["identify", str(log), "--friction-shape", "gamma7=1,2,3"], "gamma7"),
            (["excite", "--harmonics", "1"], "'1'")):
        where = tmp_path / "never"
        assert main([*argv, "--out", str(where)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err, err
        assert not where.exists()

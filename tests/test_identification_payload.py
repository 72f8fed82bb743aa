"""A known robot's payload and friction: filtering, the fit, its intervals, the command.

Expected values come from the truth the logs were simulated with (a 0.3 kg payload,
friction 1.5 x Table I) and from independent derivations: the payload's column by
virtual work on the platform against Pinocchio's regressor, the kernel's inverse
dynamics against the regressor's, an AR(1) mean's variance in closed form.
"""

import numpy as np
import pytest

from delta_pin import DeltaModel, DeltaParameters, FrictionParameters
from delta_pin.cli import main
from delta_pin.exceptions import IdentificationError, ParameterError
from delta_pin.identification import ClosedChainRegressor, FrictionShape
from delta_pin.identification.covariance import hac_covariance
from delta_pin.identification.filtering import (
    NOISY_ENCODER_VARIANCE,
    ParallelFilter,
    encoder_noise_variance,
    motion_bandwidth,
)
from delta_pin.identification.payload import identify_payload, payload_column
from delta_pin.identification.production import simulate_production
from delta_pin.io.logs import JointLog
from delta_pin.kernel.reduced_terms import served_dynamics

PAYLOAD = 0.3
FRICTION = FrictionParameters().scaled(1.5)


def test_the_payload_column_is_the_regressors_platform_mass_column():
    model = DeltaModel.from_parameters()
    regressor = ClosedChainRegressor(model, FrictionShape.of(FrictionParameters()))
    pi = regressor.parameters(FrictionParameters.none())
    dynamics = served_dynamics(model)
    rng = np.random.default_rng(4)
    for _ in range(5):
        theta, w, a = rng.uniform(-0.3, 0.5, 3), rng.normal(0, 2, 3), rng.normal(0, 20, 3)
        rows = regressor.rows(theta, w, a)
        np.testing.assert_allclose(payload_column(model, theta, w, a),
                                   rows[:, regressor.names.index("platform.m")], atol=1e-12)
        mass, coriolis, grav = dynamics.dynamics(theta, w)
        np.testing.assert_allclose(mass @ a + coriolis + grav, rows @ pi, atol=1e-12)


def test_the_motion_bandwidth_of_a_sinusoid_is_its_frequency():
    t = np.arange(4000) * 1e-3
    theta = np.stack([0.2 * np.sin(2 * np.pi * 3.0 * t)] * 3, axis=1)
    assert motion_bandwidth(theta, 1e-3) == pytest.approx(3.0, abs=0.25)
    with pytest.raises(IdentificationError, match="do not move"):
        motion_bandwidth(np.zeros((100, 3)), 1e-3)


def test_the_angles_filter_leaves_the_accelerations_in_the_parallel_band_untouched():
    """The torques see only the parallel filter, so the angles' filter should change
    nothing inside the parallel band: a sine at the parallel cut-off, differentiated twice
    by the plan, keeps its amplitude to 1e-4. A
    fourth-order Butterworth run both ways keeps 1 / (1 + (f / f_a)^8) of the amplitude:
    1 - 1.5e-5 at f_a = 4 f_c, 1 - 3.9e-3 at the former 2 f_c. The expected acceleration
    is the sine's under two central differences (np.gradient twice: a step of two
    samples), -(sin(omega dt) / dt)^2 theta, so what is left is the filter's."""
    dt, n = 1e-3, 20000
    t = np.arange(n) * dt
    slow = 0.3 * np.sin(2 * np.pi * 0.5 * t)  # sets the motion's bandwidth, and the plan
    plan = ParallelFilter().plan(np.stack([slow] * 3, axis=1), dt)
    omega = 2 * np.pi * plan.cutoff_hz
    fast = np.sin(omega * t)  # the filters are linear: the sine alone, at the cut-off
    _, _, acc = plan.states(np.stack([fast] * 3, axis=1))
    expected = -(np.sin(omega * dt) / dt) ** 2 * fast
    inner = slice(plan.edge * 4, n - plan.edge * 4)
    miss = np.max(np.abs(acc[inner, 0] - expected[inner])) / omega ** 2
    assert miss < 1e-4, miss


def test_rates_of_their_own_follow_their_filter_and_leave_the_rest_alone():
    """With ``rate_factor`` the rates come from angles through a filter of their own: a sine
    at the parallel cut-off f_c keeps 1 / (1 + (f_c / f_r)^8) of its rate's amplitude (a
    fourth-order Butterworth run both ways), 256 / 257 at f_r = 2 f_c, under one central
    difference (sin(omega dt) / dt); its angles and accelerations stay the angles' filter's,
    to the bit. Without it the rates are the angles' filter's, to the bit."""
    dt, n = 1e-3, 20000
    t = np.arange(n) * dt
    slow = np.stack([0.3 * np.sin(2 * np.pi * 0.5 * t)] * 3, axis=1)
    plain = ParallelFilter().plan(slow, dt)
    own = ParallelFilter(rate_factor=2).plan(slow, dt)
    assert own.rate_cutoff_hz == pytest.approx(2 * own.cutoff_hz) and own.separate_rates
    assert plain.rate_cutoff_hz == plain.angle_cutoff_hz and not plain.separate_rates
    omega = 2 * np.pi * own.cutoff_hz
    fast = np.stack([np.sin(omega * t)] * 3, axis=1)
    theta_a, rate_a, acc_a = plain.states(fast)
    theta_b, rate_b, acc_b = own.states(fast)
    assert np.array_equal(theta_a, theta_b) and np.array_equal(acc_a, acc_b)
    inner = slice(own.edge * 4, n - own.edge * 4)
    expected = np.sin(omega * dt) / dt * np.cos(omega * t) * (1 / (1 + 0.5 ** 8))
    miss = np.max(np.abs(rate_b[inner, 0] - expected[inner])) / omega
    assert miss < 1e-5, miss
    assert np.max(np.abs(rate_a[inner, 0] - expected[inner])) / omega > 3e-3  # 4x: 1.5e-5 off
    with pytest.raises(ParameterError, match=r"rate_factor.*0\.9.*>= 1"):
        ParallelFilter(rate_factor=0.9)


@pytest.mark.parametrize("variance", [1e-8, 1e-6])
def test_the_encoder_noise_is_read_from_the_angles_spectrum_and_sets_the_rates_filter(variance):
    """White noise of a known variance on a smooth motion reads back within 5% (about 9000
    periodogram bins: a 1% standard error); the motion alone reads below 1e-12. The rule
    gives the rates a filter of their own at 2 x the parallel cut-off above 1e-7 rad^2 only,
    and an explicit factor overrides it."""
    dt, n = 1e-3, 20000
    t = np.arange(n) * dt
    motion = np.stack([0.3 * np.sin(2 * np.pi * f * t + f) for f in (0.5, 0.8, 1.3)], axis=1)
    noisy = motion + np.random.default_rng(7).normal(0.0, np.sqrt(variance), motion.shape)
    assert encoder_noise_variance(noisy, dt) == pytest.approx(variance, rel=0.05)
    assert encoder_noise_variance(motion, dt) < 1e-12
    assert np.isnan(encoder_noise_variance(noisy[:4], dt))  # too short to show the band
    plan = ParallelFilter().plan(noisy, dt)
    assert plan.noise_variance == pytest.approx(variance, rel=0.05)
    if variance > NOISY_ENCODER_VARIANCE:
        assert plan.separate_rates and plan.rate_cutoff_hz == pytest.approx(2 * plan.cutoff_hz)
    else:
        assert not plan.separate_rates and plan.rate_cutoff_hz == plan.angle_cutoff_hz
    assert not ParallelFilter(rate_factor=4).plan(noisy, dt).separate_rates


def test_a_cutoff_the_log_cannot_take_is_refused_with_the_largest_allowed():
    t = np.arange(4000) * 1e-3
    theta = np.stack([0.2 * np.sin(2 * np.pi * 3.0 * t)] * 3, axis=1)
    with pytest.raises(ParameterError, match=r"cutoff_hz.*600.*below 400 Hz"):
        ParallelFilter(cutoff_hz=600.0).plan(theta, 1e-3)
    with pytest.raises(ParameterError, match="cutoff_hz"):
        ParallelFilter(cutoff_hz=-1.0)
    plan = ParallelFilter().plan(theta, 1e-3)
    assert plan.cutoff_hz == pytest.approx(5 * 3.0, rel=0.1)  # the rule: 5 x the band
    assert 1e3 / (2 * plan.decimation) >= 2.5 * plan.cutoff_hz  # decimated Nyquist
    # The angles' factor: the rule's 4 unless set, never below the parallel cut-off, and
    # clipped at 0.4 of the sampling rate like a fixed cut-off.
    assert plan.angle_cutoff_hz == pytest.approx(4 * plan.cutoff_hz)
    assert ParallelFilter(angle_factor=2).plan(theta, 1e-3).angle_cutoff_hz == pytest.approx(
        2 * plan.cutoff_hz)
    assert ParallelFilter(angle_factor=100).plan(theta, 1e-3).angle_cutoff_hz == 400.0
    with pytest.raises(ParameterError, match=r"angle_factor.*0\.5.*>= 1"):
        ParallelFilter(angle_factor=0.5)


def test_the_sandwich_covariance_sees_an_autocorrelated_residual():
    """The mean of an AR(1) series: var = s^2 / n (1 + rho) / (1 - rho) for large n."""
    rng = np.random.default_rng(0)
    rho, n, s = 0.8, 40000, 1.0
    e = np.zeros(n)
    shocks = rng.normal(0, s * np.sqrt(1 - rho**2), n)
    for k in range(1, n):
        e[k] = rho * e[k - 1] + shocks[k]
    a = np.ones((n, 1))
    truth = s**2 / n * (1 + rho) / (1 - rho)
    cov, lags = hac_covariance(a, e - e.mean(), rows_per_sample=1)
    assert cov[0, 0] == pytest.approx(truth, rel=0.25)
    white = s**2 / n
    assert cov[0, 0] > 4 * white and lags > 5


@pytest.fixture(scope="module")
def truth():
    return DeltaModel.from_parameters(DeltaParameters().replace(payload_mass=PAYLOAD))


@pytest.fixture(scope="module")
def excitation_runs(truth):
    from delta_pin.identification.excitation import ExcitationSettings, simulate_excitation
    from delta_pin.identification.workflow import designed_excitation

    _, _, design = designed_excitation(DeltaModel.from_parameters(), FrictionParameters(),
                                       ExcitationSettings(iterations=60, restarts=4))
    return {noise: simulate_excitation(design.trajectory, truth, FRICTION, 20.0, noise, 3)
            for noise in (0.0, 1e-8)}


@pytest.mark.slow
@pytest.mark.parametrize("noise", [0.0, 1e-8])
def test_an_excitation_gives_the_payload_to_half_a_percent_and_friction_to_two(
        excitation_runs, noise):
    run = excitation_runs[noise]
    fit = identify_payload(JointLog(run.t, run.theta_measured, run.tau),
                           DeltaModel.from_parameters(), FrictionParameters())
    assert fit.payload_mass == pytest.approx(PAYLOAD, rel=0.005)
    np.testing.assert_allclose(fit.friction.gamma4, FRICTION.gamma4, rtol=0.02)
    np.testing.assert_allclose(fit.friction.gamma6, FRICTION.gamma6, rtol=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("noise, tolerance", [(0.0, 0.01), (1e-8, 0.03)])
def test_a_pick_and_place_log_gives_the_payload_through_the_command(
        truth, tmp_path, capsys, noise, tolerance):
    log = simulate_production(truth, FRICTION, 6.0, noise, 3)
    path = tmp_path / "log.csv"
    header = "t,theta_1,theta_2,theta_3,tau_1,tau_2,tau_3"
    np.savetxt(path, np.column_stack([log.t, log.theta, log.tau]), delimiter=",",
               header=header, comments="")
    out = tmp_path / "out"
    assert main(["identify", str(path), "--out", str(out),
                 "--parameters", "payload,friction"]) == 0
    said = capsys.readouterr().out
    assert said.startswith("payload ") and "95% interval" in said
    from delta_pin.robot.loading import closed_chain_model

    identified, friction = closed_chain_model(str(out / "identified.toml"))
    assert identified.parameters.payload_mass == pytest.approx(PAYLOAD, rel=tolerance)
    np.testing.assert_allclose(friction.gamma6, FRICTION.gamma6, rtol=0.05)
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["cutoff_sensitivity"]) >= 3
    assert summary["filter"]["cutoff_hz"] > summary["filter"]["motion_bandwidth_hz"]


def test_a_log_that_does_not_move_is_refused_with_what_to_do():
    t = np.arange(3000) * 1e-3
    log = JointLog(t, np.zeros((3000, 3)), np.ones((3000, 3)))
    with pytest.raises(IdentificationError, match="delta-pin excite"):
        identify_payload(log, DeltaModel.from_parameters(), FrictionParameters())


@pytest.mark.slow
def test_the_base_fits_refusal_of_a_production_log_names_a_fix_that_works(truth, tmp_path):
    log = simulate_production(truth, FRICTION, 6.0, 1e-8, 3)
    path = tmp_path / "log.csv"
    np.savetxt(path, np.column_stack([log.t, log.theta, log.tau]), delimiter=",",
               header="t,theta_1,theta_2,theta_3,tau_1,tau_2,tau_3", comments="")
    from delta_pin.identification.fit import identify

    with pytest.raises(IdentificationError, match=r"--parameters payload,friction"):
        identify(log, DeltaModel.from_parameters(), FrictionParameters())
    assert main(["identify", str(path), "--out", str(tmp_path / "out"),
                 "--parameters", "payload,friction"]) == 0


def test_the_residual_figure_shows_log_model_and_residual_visibly():
    from types import SimpleNamespace

    from _figures import hidden_pixels

    from delta_pin.identification.outputs import draw_residuals

    t = np.linspace(0, 2, 400)
    tau = np.stack([np.sin(3 * t + j) for j in range(3)], axis=1)
    fit = SimpleNamespace(  # a fit's figure fields: the model 5% off the log, a tail held out
        t_fit=t[:300], t_holdout=t[300:], tau_fit=tau[:300], tau_holdout=tau[300:],
        tau_model_fit=0.95 * tau[:300], tau_model_holdout=0.95 * tau[300:],
        rms=lambda part: np.full(3, 0.05))

    shown = hidden_pixels(draw_residuals(fit))
    assert {"log, fit", "model, fit", "log − model, fit", "log, held out",
            "model, held out", "log − model, held out"} <= {k.split(" (")[0] for k in shown}
    assert min(shown.values()) > 30, shown


def _write_log(log, path):
    np.savetxt(path, np.column_stack([log.t, log.theta, log.tau]), delimiter=",",
               header="t,theta_1,theta_2,theta_3,tau_1,tau_2,tau_3", comments="")
    return path


_PD_STUDY = """[study]
name = "production"
duration = 6.0
replicates = 1
controllers = ["pd_only"]

[nominal]
noise_variance = 1e-6
sample_period = {period}
trajectory = "pick_and_place"

[[sweep]]
kind = "payload"
levels = [0.0]
"""


@pytest.mark.slow
def test_instrumental_variables_remove_the_noise_bias_least_squares_has(truth, tmp_path):
    """At 1e-6 rad^2 the columns carry the encoder's noise and least squares pulls the
    payload far off (errors in variables). IDIM-IV's instruments, built on the identified
    robot simulated in the same PD loop, carry none: through the command, with the study
    file that declares the log's loop (PD with the paper's gains on the pick-and-place
    cycle, 1 ms), IV lands within 3% of the truth and its interval holds it."""
    import json

    log = simulate_production(truth, FRICTION, 6.0, 1e-6, 3)
    path = _write_log(log, tmp_path / "log.csv")
    study = tmp_path / "production.toml"
    study.write_text(_PD_STUDY.format(period="1e-3"))
    wls = identify_payload(log, DeltaModel.from_parameters(), FrictionParameters())
    assert abs(wls.payload_mass / PAYLOAD - 1) > 0.1
    out = tmp_path / "iv"
    assert main(["identify", str(path), "--out", str(out), "--parameters",
                 "payload,friction", "--method", "iv", "--loop", str(study)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    payload = next(u for u in summary["unknowns"] if u["name"] == "payload_mass")
    assert payload["estimate"] == pytest.approx(PAYLOAD, rel=0.03)
    lo, hi = payload["interval_95"]
    assert lo <= PAYLOAD <= hi
    assert "IDIM-IV" in " ".join(summary["notes"])


def test_instrumental_variables_refuse_a_loop_that_does_not_match_the_log(tmp_path, capsys):
    """No --loop, a study at another period, a controller the study lacks, a base fit asked
    for IV: each one line naming the value and what was expected, exit 2, no output."""
    t = np.arange(600) * 1e-3
    log = JointLog(t, np.zeros((600, 3)), np.zeros((600, 3)))
    path = _write_log(log, tmp_path / "log.csv")
    other = tmp_path / "other.toml"
    other.write_text(_PD_STUDY.format(period="2e-3"))
    base = ["identify", str(path), "--out", str(tmp_path / "o"), "--parameters",
            "payload,friction", "--method", "iv"]
    for argv, said in (
            (base, "--loop=None is invalid: expected the study TOML that made the log"),
            ([*base, "--loop", str(other)],
             "expected a study whose sample period (0.002 s) is the log's step (0.001 s)"),
            ([*base, "--loop", str(other), "--controller", "linear_eso"],
             "--controller='linear_eso' is invalid: expected one of the study's controllers "
             "['pd_only']"),
            (["identify", str(path), "--out", str(tmp_path / "b"), "--method", "iv"],
             "expected one of ('wls', 'consistent') with --parameters base (iv fits "
             "--parameters payload,friction")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert said in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())

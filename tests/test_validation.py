import json
import math

import numpy as np
import pytest
import scipy.signal

from delta_pin import CodoureyModel, FrictionParameters, ParameterError, SerialModel, validate
from delta_pin.analysis.differentiation import SavitzkyGolay
from delta_pin.cli import main
from delta_pin.controllers import VirtualSensorController
from delta_pin.io.logs import LogError, read_log, write_log
from delta_pin.observers.gain_conditions import assess_gains, levant_2003_setting
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate

ZETA_ROUND_TRIP_NM = 1e-11  # validator against the simulator's own logged zeta
INDEPENDENT_NM = 1e-10  # validator against a closed-form (Codourey) log with accelerations
ESTIMATED_REL = 1e-2  # with rates and accelerations estimated by the differentiator
DERIVATIVE_REL = 1e-4  # differentiator on a 1 Hz sine, away from the ends


def _analytic_motion(t):
    """theta(t) and two derivatives: smooth sinusoids inside the workspace."""
    a = np.array([0.15, 0.10, 0.12])
    w = np.array([2.0, 3.0, 2.5])
    ph = np.array([0.0, 1.0, 2.0])
    theta = 0.2 + a * np.sin(np.outer(t, w) + ph)
    theta_dot = a * w * np.cos(np.outer(t, w) + ph)
    theta_ddot = -a * w**2 * np.sin(np.outer(t, w) + ph)
    return theta, theta_dot, theta_ddot


def _codourey_log(params, t, friction):
    """A log made by the paper's closed-form model, with no Pinocchio involved."""
    closed = CodoureyModel(params)
    theta, theta_dot, theta_ddot = _analytic_motion(t)
    tau = np.empty_like(theta)
    for k in range(len(t)):
        m, c, g = closed.dynamics(theta[k], theta_dot[k])
        tau[k] = m @ theta_ddot[k] + c + g + friction.torque(theta_dot[k])
    zeta = params.known_inertia * theta_ddot - tau  # zeta = I theta_ddot - tau
    return theta, theta_dot, theta_ddot, tau, zeta


def test_simulator_log_reproduces_the_logged_zeta(distributed, tmp_path):
    r = simulate(distributed, VirtualSensorController(distributed.known_inertia),
                 settings=SimulationSettings(duration=0.6))
    log = r.write_joint_log(tmp_path / "run.csv")
    res = validate(log, distributed, FrictionParameters())
    assert np.max(np.abs(res.zeta - r.zeta)) < ZETA_ROUND_TRIP_NM
    assert max(res.summary["inverse_dynamics_residual_max"]) < ZETA_ROUND_TRIP_NM
    expected = np.sqrt(np.mean((r.zeta_hat[r.t >= 0.5] - r.zeta[r.t >= 0.5]) ** 2, axis=0))
    np.testing.assert_allclose(res.summary["zeta_error_rms"], expected, rtol=1e-9)


@pytest.mark.slow
def test_independent_closed_form_log(lumped, params, tmp_path):
    t = np.arange(0, 1.0, 1e-3)
    friction = FrictionParameters()
    theta, theta_dot, theta_ddot, tau, zeta = _codourey_log(params, t, friction)
    path = write_log(tmp_path / "codourey.npz", t, theta=theta, tau=tau, theta_dot=theta_dot,
                     theta_ddot=theta_ddot)
    res = validate(path, lumped, friction)
    assert np.max(np.abs(res.zeta - zeta)) < INDEPENDENT_NM
    assert max(res.summary["inverse_dynamics_residual_max"]) < INDEPENDENT_NM
    # The same log without rates and accelerations: the differentiator estimates them.
    bare = write_log(tmp_path / "bare.csv", t, theta=theta, tau=tau)
    est = validate(bare, lumped, friction)
    assert est.summary["derivatives"]["theta_ddot"] == "estimated"
    assert est.summary["derivatives"]["differentiator"]["delay_s"] == 0.0
    scale = np.max(np.abs(zeta))
    assert np.max(np.abs(est.zeta - zeta)) < ESTIMATED_REL * scale


def test_serial_arm_log_against_rnea(tmp_path):
    arm = SerialModel.example("ur5")
    import pinocchio as pin

    t = np.arange(0, 0.5, 1e-3)
    q = 0.3 * np.sin(np.outer(t, np.arange(1, 7)))
    v = 0.3 * np.arange(1, 7) * np.cos(np.outer(t, np.arange(1, 7)))
    a = -0.3 * np.arange(1, 7) ** 2 * np.sin(np.outer(t, np.arange(1, 7)))
    tau = np.array([pin.rnea(arm.model, arm.data, q[k], v[k], a[k]) for k in range(len(t))])
    path = write_log(tmp_path / "ur5.csv", t, theta=q, tau=tau, theta_dot=v, theta_ddot=a)
    res = validate(path, arm, None)
    zeta = np.diag(arm.known_inertia) * a - tau
    assert np.max(np.abs(res.zeta - zeta)) < 1e-9


@pytest.mark.slow
def test_cli_validate_writes_summary(tmp_path, params):
    t = np.arange(0, 1.0, 1e-3)
    theta, theta_dot, theta_ddot, tau, zeta = _codourey_log(params, t, FrictionParameters())
    zeta_hat = zeta + 0.1
    log = write_log(tmp_path / "log.csv", t, theta=theta, tau=tau, theta_dot=theta_dot,
                    theta_ddot=theta_ddot, zeta_hat=zeta_hat)
    out = tmp_path / "out"
    assert main(["validate", str(log), "--out", str(out), "--model", "lumped"]) == 0
    text = (out / "summary.json").read_text()
    assert text.startswith('{\n  "log": ') and text.endswith("}\n")  # for people: indented
    summary = json.loads(text)
    np.testing.assert_allclose(summary["zeta_error_rms"], [0.1] * 3, atol=1e-9)
    np.testing.assert_allclose(summary["zeta_error_max"], [0.1] * 3, atol=1e-9)
    for key in ("zeta_rms", "inverse_dynamics_residual_rms", "inverse_dynamics_residual_max",
                "zeta_error_rms", "zeta_error_max"):
        assert len(summary[key]) == 3, key  # one figure per joint
    for key in ("rho_measured", "condition_15_holds"):
        assert key in summary
    assert (out / "zeta.png").stat().st_size > 5000
    # The CSV carries the true zeta (the Codourey log's own, computed apart), the log's
    # estimate and a residual at round-off for a log of the model itself.
    table = np.genfromtxt(out / "zeta.csv", delimiter=",", names=True)
    np.testing.assert_allclose(table["t"], t, atol=1e-12)
    for i in (1, 2, 3):
        np.testing.assert_allclose(table[f"zeta_{i}"], zeta[:, i - 1], atol=1e-9)
        np.testing.assert_allclose(table[f"zeta_hat_{i}"], zeta_hat[:, i - 1], atol=1e-12)
        assert np.max(np.abs(table[f"residual_{i}"])) < 1e-9


@pytest.mark.slow
def test_write_validation_makes_nested_folders_and_writes_again_over_its_files(tmp_path, lumped,
                                                                             params):
    from delta_pin.analysis.validation import validate, write_validation

    t = np.arange(0, 0.2, 1e-3)
    theta, theta_dot, theta_ddot, tau, _ = _codourey_log(params, t, FrictionParameters())
    log = write_log(tmp_path / "log.csv", t, theta=theta, tau=tau, theta_dot=theta_dot,
                    theta_ddot=theta_ddot)
    result = validate(log, lumped, FrictionParameters())
    out = tmp_path / "a" / "b"
    for _ in range(2):
        paths = write_validation(result, out)
    assert [p.name for p in paths] == ["summary.json", "zeta.csv", "zeta.png", "zeta.pdf"]
    assert json.loads(paths[0].read_text()) == json.loads(json.dumps(result.summary))


def _write_bad(tmp_path, mutate):
    t = np.arange(0, 0.05, 1e-3)
    cols = {"t": t, **{f"theta_{i}": 0.1 * np.sin(t + i) for i in (1, 2, 3)},
            **{f"tau_{i}": 0.2 + 0 * t for i in (1, 2, 3)}}
    mutate(cols)
    path = tmp_path / "bad.csv"
    names = list(cols)
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for k in range(len(cols["t"])):
            fh.write(",".join(repr(float(cols[n][k])) for n in names) + "\n")
    return path


def _set(name, row, value):
    def mutate(cols):
        cols[name] = cols[name].copy()
        cols[name][row] = value
    return mutate


@pytest.mark.parametrize("mutate, column, row, words", [
    (lambda c: c.pop("tau_2"), "tau_2", None, "missing"),
    (lambda c: c.update(theta_4=c["theta_1"]), "theta_4", None, "3 joints"),
    (_set("t", 7, 0.0059), "t", 7, "does not increase"),
    (_set("t", 12, 0.01205), "t", 12, "irregular time spacing"),
    (_set("theta_3", 9, math.nan), "theta_3", 9, "not finite"),
    (_set("tau_1", 4, math.inf), "tau_1", 4, "not finite"),
    (_set("theta_2", 20, 45.0), "theta_2", 20, "2 pi"),
])
def test_bad_logs_name_column_and_row(tmp_path, mutate, column, row, words):
    path = _write_bad(tmp_path, mutate)
    with pytest.raises(LogError, match=words) as info:
        read_log(path, 3)
    assert info.value.column == column and info.value.row == row
    assert repr(column) in str(info.value)


def test_bad_log_writes_nothing(tmp_path):
    path = _write_bad(tmp_path, _set("theta_1", 3, math.nan))
    out = tmp_path / "out"
    assert main(["validate", str(path), "--out", str(out)]) == 2
    assert not out.exists()


def test_irregular_spacing_message_gives_the_spacing(tmp_path):
    path = _write_bad(tmp_path, _set("t", 12, 0.01205))
    with pytest.raises(LogError, match=r"median of 0\.001 s"):
        read_log(path, 3)


def test_differentiator_on_a_known_signal():
    dt = 1e-3
    t = np.arange(0, 2, dt)
    x = np.sin(2 * np.pi * t)[:, None]
    sg = SavitzkyGolay()
    d1 = sg.derivative(x, dt, 1)[:, 0]
    d2 = sg.derivative(x, dt, 2)[:, 0]
    inner = slice(50, -50)
    exact = 2 * np.pi * np.cos(2 * np.pi * t)
    assert np.max(np.abs(d1 - exact)[inner]) < DERIVATIVE_REL * 2 * np.pi
    assert np.max(np.abs(d2 + (2 * np.pi) ** 2 * np.sin(2 * np.pi * t))[inner]) < 1e-3 * 40
    info = sg.describe(dt)
    assert 10 < info["bandwidth_rate_hz"] < 100 and info["delay_s"] == 0.0
    # A 200 Hz tone, far above the stated bandwidth, is strongly attenuated.
    hi = np.sin(2 * np.pi * 200 * t)[:, None]
    assert np.max(np.abs(sg.derivative(hi, dt, 1)[inner])) < 0.2 * 2 * np.pi * 200


def test_gain_conditions_against_closed_forms():
    by = {a.condition: a for a in assess_gains(50.0, 5000.0, 100.0)}
    # Eq. (15): lambda2 = rho + 2 rho^2 / lambda1^2 solved for rho.
    rho15 = (-1 + math.sqrt(1 + 8 * 5000 / 2500)) / (4 / 2500)
    assert by["paper_eq15"].rho_max == pytest.approx(rho15, rel=1e-9)
    assert by["paper_eq15"].holds and by["paper_eq15"].margin == pytest.approx(rho15 / 100)
    # Levant 1998: lambda1^2 (lambda2 - rho) = 4 rho (lambda2 + rho).
    rho98 = (-(4 * 5000 + 2500) + math.sqrt((4 * 5000 + 2500) ** 2 + 16 * 2500 * 5000)) / 8
    assert by["levant_1998"].rho_max == pytest.approx(rho98, rel=1e-9)
    # Davila 2005 at lambda1 = 50: lambda2 in (150, 900) only, so 5000 fails.
    assert not by["davila_2005"].holds
    assert by["davila_2005"].min_lambda2_for_lambda1 == pytest.approx(150.0, rel=1e-6)
    assert levant_2003_setting(100.0) == pytest.approx((15.0, 110.0))


def test_cli_gains(capsys):
    assert main(["gains", "--rho", "100"]) == 0
    out = capsys.readouterr().out
    assert "paper_eq15" in out and "levant_1998" in out and "davila_2005" in out


@pytest.mark.parametrize("n", [1, 2])
def test_the_matched_kernel_is_what_the_derivative_filter_applies_to_differences(n):
    """Summation by parts: a Savitzky-Golay n-th derivative whose coefficients c annihilate
    polynomials of degree < n is a smoothing g of the n-th forward differences,
    d_k = sum_j g_j (Delta^n x)_{k - half + j} / dt^n, with g of window - n taps summing
    to one. Checked on a random walk, which no polynomial fits."""
    sg = SavitzkyGolay(window=11, order=3)
    dt, half = 1e-3, 5
    x = np.cumsum(np.random.default_rng(1).normal(size=300))
    g = sg.matched_kernel(n)
    assert g.shape == (11 - n,) and g.sum() == pytest.approx(1.0, abs=1e-14)
    diffs = np.diff(x, n) / dt**n
    d = sg.derivative(x, dt, n)
    by_parts = np.array([g @ diffs[k - half:k - half + len(g)] for k in range(half, 290)])
    np.testing.assert_allclose(by_parts, d[half:290], rtol=0, atol=1e-12 * np.abs(d).max())


def test_smooth_matched_centres_the_kernel_on_each_sample_of_every_column():
    """For n = 2 the kernel has window - 2 taps, centred: sample k is smoothed over
    k - half + 1 .. k + half - 1, column by column."""
    sg = SavitzkyGolay(window=11, order=3)
    g = sg.matched_kernel(2)
    y = np.random.default_rng(2).normal(size=(100, 2, 3))
    out = sg.smooth_matched(y, 2)
    assert out.shape == y.shape
    for k in (10, 50, 89):
        np.testing.assert_allclose(out[k], np.tensordot(g, y[k - 4:k + 5], axes=1),
                                   rtol=1e-13)
    with pytest.raises(ParameterError, match=r"^n=4 is invalid: expected a derivative "
                                             "order from 0 to 3"):
        sg.matched_kernel(4)
    with pytest.raises(ParameterError, match=r"^n=-1 is invalid"):
        sg.matched_kernel(-1)
    # n = 0 is the smoothing filter itself; n = order the highest derivative it gives.
    np.testing.assert_allclose(sg.matched_kernel(0),
                               scipy.signal.savgol_coeffs(11, 3, use="dot"), rtol=1e-12)
    assert sg.matched_kernel(3).shape == (8,)


def test_the_rate_bandwidth_matches_the_closed_form_savitzky_golay_filter():
    """For a quadratic fit the first-derivative weights are c_k = k / (dt sum k^2)
    (Savitzky and Golay 1964), so the gain against the ideal i w is
    2 sum_{k=1}^{m} k sin(k w dt) / (w dt sum k^2); its -3 dB point found by bisection."""
    dt = 1e-3
    for window in (11, 31):
        m = window // 2
        s2 = m * (m + 1) * (2 * m + 1) / 3

        def gain(f, m=m, s2=s2):
            w = 2 * math.pi * f
            return 2 * sum(k * math.sin(k * w * dt) for k in range(1, m + 1)) / (w * dt * s2)

        lo, hi = 1e-3, 0.5 / dt / 2  # the gain falls monotonically over the first lobe here
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if gain(mid) > 10 ** (-3 / 20) else (lo, mid)
        sg = SavitzkyGolay(window=window, order=2)
        assert sg.bandwidth_hz(dt, 1) == pytest.approx(lo, abs=1e-6)
        described = sg.describe(dt)
        assert described["bandwidth_rate_hz"] == pytest.approx(lo, abs=1e-6)
        assert described["bandwidth_acceleration_hz"] == sg.bandwidth_hz(dt, 2)
        assert described["window_s"] == pytest.approx(window * dt, rel=1e-15)
        # A cubic fit differentiates more sharply: a wider rate bandwidth than the quadratic.
        assert SavitzkyGolay(window=window, order=3).bandwidth_hz(dt, 1) > 1.5 * lo


def test_a_long_window_on_a_slow_log_has_its_bandwidth_below_a_millihertz():
    """A quadratic fit over 1001 samples of a 1 s log: the closed-form gain of the first
    test, 2 sum k sin(k w dt) / (w dt sum k^2), falls monotonically over its first lobe,
    which ends where tan x = x (x = w m dt = 4.49, 1.4 mHz); its -3 dB point, by bisection
    from far below, is near 0.58 mHz (a grid starting at a fixed 1 mHz once reported 1 mHz)."""
    dt, window = 1.0, 1001
    m = window // 2
    k = np.arange(1, m + 1)
    s2 = m * (m + 1) * (2 * m + 1) / 3

    def gain(f):
        w = 2 * math.pi * f
        return 2 * float(np.sum(k * np.sin(k * w * dt))) / (w * dt * s2)

    lo, hi = 1e-7, 4.49 / (2 * math.pi * m * dt)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gain(mid) > 10 ** (-3 / 20) else (lo, mid)
    assert 5e-4 < lo < 7e-4
    assert SavitzkyGolay(window=window, order=2).bandwidth_hz(dt, 1) == pytest.approx(
        lo, rel=1e-5)


def test_a_second_derivative_whose_gain_never_falls_3_db_reports_nyquist():
    """Degree 12 through 13 samples interpolates them: its second-derivative weights,
    from numpy's polynomial fit of each unit impulse, keep the gain against -w^2 above
    -3 dB up to Nyquist (its least, on a fine grid, is about 0.717 > 0.708)."""
    dt, window, order = 1e-3, 13, 12
    m = window // 2
    offsets = np.arange(-m, m + 1).astype(float)  # in samples: the fit is well conditioned
    c = np.array([2 * np.polyfit(offsets, e, order)[order - 2] for e in np.eye(window)]) / dt**2
    f = np.linspace(1.0, 0.5 / dt, 5000)
    w = 2 * math.pi * f
    ratio = np.abs(np.exp(1j * np.outer(w, offsets * dt)) @ c) / w**2
    assert ratio.min() > 10 ** (-3 / 20)
    assert SavitzkyGolay(window=window, order=order).bandwidth_hz(dt, 2) == 0.5 / dt
    # One degree less does fall below it, somewhere short of Nyquist.
    assert SavitzkyGolay(window=window, order=order - 2).bandwidth_hz(dt, 2) < 0.5 / dt


def test_a_single_precision_log_is_differentiated_in_double_precision():
    """scipy's filter keeps float32 input in float32 (relative error ~1e-7); the
    differentiator takes the samples as doubles first, so a float32 log gives exactly what
    the same values as doubles give."""
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=(200, 3)), axis=0).astype(np.float32)
    sg = SavitzkyGolay(window=11, order=3)
    np.testing.assert_array_equal(sg.derivative(x, 1e-3, 1),
                                  sg.derivative(x.astype(np.float64), 1e-3, 1))
    assert sg.derivative(x, 1e-3, 1).dtype == np.float64


def test_the_differentiator_needs_a_whole_window_of_samples():
    sg = SavitzkyGolay(window=11, order=3)
    sg.derivative(np.zeros((11, 3)), 1e-3, 1)  # exactly one window is enough
    with pytest.raises(ParameterError, match=r"samples.*10.*at least window = 11"):
        sg.derivative(np.zeros((10, 3)), 1e-3, 1)


@pytest.mark.slow
def test_a_log_with_rates_but_no_accelerations_is_differentiated_once(tmp_path, lumped,
                                                                      params):
    """theta_ddot estimated from the logged theta_dot (one derivative, not two of theta);
    the summary's zeta RMS and rho against the Codourey log's own zeta, computed apart."""
    t = np.arange(0, 1.0, 1e-3)
    theta, theta_dot, _, tau, zeta = _codourey_log(params, t, FrictionParameters())
    # 1e-5 rad of noise on the angles only. Twice differentiated (the filter's noise gain
    # is 5.0e3 s^-2) it would leave ~0.05 rad/s^2 in theta_ddot and ~4e-3 N m in the
    # residual; the logged rates are clean, so once differentiated the residual stays ~5e-6.
    noisy = theta + 1e-5 * np.random.default_rng(3).standard_normal(theta.shape)
    log = write_log(tmp_path / "log.csv", t, theta=noisy, tau=tau, theta_dot=theta_dot)
    summary = validate(log, lumped, FrictionParameters()).summary
    assert summary["derivatives"]["theta_dot"] == "from the log"
    assert summary["derivatives"]["theta_ddot"] == "estimated"
    assert summary["derivatives"]["differentiator"]["window_samples"] == 31
    # The Savitzky-Golay derivative of these slow sines is good to about 1e-5 relative.
    np.testing.assert_allclose(summary["zeta_rms"], np.sqrt(np.mean(zeta**2, axis=0)),
                               rtol=1e-4)
    inertia = params.known_inertia
    assert summary["rho_measured"] == pytest.approx(np.max(np.abs(zeta)) / inertia, rel=1e-4)
    assert summary["known_inertia_kg_m2"] == pytest.approx([inertia] * 3, rel=1e-12)
    assert summary["model"] == lumped.source and summary["n_joints"] == 3
    assert max(summary["inverse_dynamics_residual_rms"]) < 1e-4


@pytest.mark.slow
def test_a_log_of_angles_alone_is_differentiated_twice(tmp_path, lumped, params):
    t = np.arange(0, 1.0, 1e-3)
    theta, _, _, tau, zeta = _codourey_log(params, t, FrictionParameters())
    log = write_log(tmp_path / "log.csv", t, theta=theta, tau=tau)
    summary = validate(log, lumped, FrictionParameters()).summary
    assert summary["derivatives"]["theta_dot"] == "estimated"
    assert summary["derivatives"]["theta_ddot"] == "estimated"
    np.testing.assert_allclose(summary["zeta_rms"], np.sqrt(np.mean(zeta**2, axis=0)),
                               rtol=1e-3)


@pytest.mark.parametrize(("window", "order", "n"), [(11, 3, 2), (31, 3, 2), (21, 4, 1),
                                                    (15, 4, 2)])
def test_the_bandwidths_against_coefficients_from_a_least_squares_fit(window, order, n):
    """The n-th derivative weights from numpy's polynomial fit of each unit impulse (not
    scipy's Savitzky-Golay), the -3 dB point of their gain against (i w)^n by bisection."""
    dt, m = 1e-3, window // 2
    offsets = np.arange(-m, m + 1) * dt
    c = np.array([math.factorial(n) * np.polyfit(offsets, e, order)[order - n]
                  for e in np.eye(window)])

    def ratio(f):
        w = 2 * math.pi * f
        return abs(np.sum(c * np.exp(1j * w * offsets))) / w**n

    grid = np.linspace(1e-3, 0.5 / dt, 4000)
    first = next(f for f in grid if ratio(f) < 10 ** (-3 / 20))
    lo, hi = first - grid[1] + grid[0], first
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ratio(mid) > 10 ** (-3 / 20) else (lo, mid)
    assert SavitzkyGolay(window=window, order=order).bandwidth_hz(dt, n) == pytest.approx(
        lo, abs=1e-6)


def test_a_complete_log_says_its_derivatives_are_its_own(tmp_path, lumped, params):
    t = np.arange(0, 0.2, 1e-3)
    theta, theta_dot, theta_ddot, tau, _ = _codourey_log(params, t, FrictionParameters())
    log = write_log(tmp_path / "log.csv", t, theta=theta, tau=tau, theta_dot=theta_dot,
                    theta_ddot=theta_ddot)
    derivatives = validate(log, lumped, FrictionParameters()).summary["derivatives"]
    assert derivatives == {"theta_dot": "from the log", "theta_ddot": "from the log"}


def test_the_validator_reads_a_log_in_the_unit_it_is_told(tmp_path, lumped, params):
    """t written in milliseconds, read with time_unit = "ms": the same dt as in seconds."""
    from delta_pin.analysis.validation import ValidationSettings

    t = np.arange(0, 0.2, 1e-3)
    theta, theta_dot, theta_ddot, tau, _ = _codourey_log(params, t, FrictionParameters())
    log = write_log(tmp_path / "log.csv", t * 1e3, theta=theta, tau=tau)
    summary = validate(log, lumped, FrictionParameters(),
                       ValidationSettings(time_unit="ms")).summary
    assert summary["dt_s"] == pytest.approx(1e-3, rel=1e-9)


def test_the_validator_refuses_joint_counts_that_do_not_match(tmp_path, lumped, params):
    t = np.arange(0, 0.2, 1e-3)
    theta, _, _, tau, _ = _codourey_log(params, t, FrictionParameters())
    two = read_log(write_log(tmp_path / "two.csv", t, theta=theta[:, :2], tau=tau[:, :2]), 2)
    with pytest.raises(ParameterError, match=r"^log=.*two.csv.* is invalid: expected 3 "
                                             r"joints as the model has; it has 2"):
        validate(two, lumped, FrictionParameters())  # a log read for another robot
    three = write_log(tmp_path / "three.csv", t, theta=theta, tau=tau)
    with pytest.raises(ParameterError, match=r"^friction=2 is invalid: expected 3 values "
                                             r"per coefficient, one per joint of the model"):
        validate(three, lumped, FrictionParameters.none(2))


def test_an_error_window_after_the_log_ends_is_refused_with_the_logs_length(tmp_path,
                                                                           lumped, params):
    from delta_pin.analysis.validation import ValidationSettings

    t = 0.25 + np.arange(0, 0.2, 1e-3)  # 0.199 s long, from t = 0.25 s
    theta, theta_dot, theta_ddot, tau, zeta = _codourey_log(params, t, FrictionParameters())
    log = write_log(tmp_path / "log.csv", t, theta=theta, tau=tau, zeta_hat=zeta)
    with pytest.raises(ParameterError, match=r"^after=0.5 is invalid: expected a time "
                                             r"shorter than the log \(0.199 s\)"):
        validate(log, lumped, FrictionParameters(), ValidationSettings(after=0.5))


@pytest.mark.slow
def test_condition_15_is_read_off_eq15_where_the_conditions_disagree(lumped, params, tmp_path):
    """Gains for which Eq. (15) holds and both literature conditions fail, worked by hand
    at the log's own rho: with l1 = sqrt(rho)/2, l2 = 10 rho, Eq. (15) asks l2 > rho +
    2 rho^2 / l1^2 = 9 rho (holds); Levant 1998 asks l1^2 = rho/4 >= 4 rho 11/9 (fails);
    Davila 2005 asks l1 > 11 rho sqrt(2/(9 rho)) = 5.2 sqrt(rho) (fails)."""
    from delta_pin.analysis.validation import ValidationSettings

    t = np.arange(0, 0.6, 1e-3)
    theta, theta_dot, theta_ddot, tau, _ = _codourey_log(params, t, FrictionParameters())
    path = write_log(tmp_path / "log.npz", t, theta=theta, tau=tau, theta_dot=theta_dot,
                     theta_ddot=theta_ddot)
    rho = validate(path, lumped, FrictionParameters()).summary["rho_measured"]
    for l2_over_rho, eq15 in ((10.0, True), (8.0, False)):
        settings = ValidationSettings(lambda1=0.5 * math.sqrt(rho), lambda2=l2_over_rho * rho)
        summary = validate(path, lumped, FrictionParameters(), settings).summary
        assert summary["rho_measured"] == rho
        assert summary["condition_15_holds"] is eq15
        conditions = summary["gain_conditions"]
        assert conditions["paper_eq15"]["holds"] is eq15
        assert not conditions["levant_1998"]["holds"]
        assert not conditions["davila_2005"]["holds"]


@pytest.mark.slow
def test_the_validator_figure_shows_the_truth_under_a_perfect_estimate_and_the_error():
    """The worst case for the truth's visibility: an estimate equal to it, drawn on top."""
    from _figures import hidden_pixels

    from delta_pin.analysis.validation import ValidationResult
    from delta_pin.reports.validation_figure import zeta_figure

    t = np.linspace(0.0, 1.0, 400)
    zeta = np.stack([np.sin(2 * np.pi * (k + 1) * t) for k in range(3)], axis=1)
    error = 0.05 * np.cos(7 * t)[:, None]
    result = ValidationResult(t, zeta, zeta + 0 * error, zeta * 0, {"rho_measured": 1.0})
    shown = hidden_pixels(zeta_figure(result))
    assert "true ζ (model)" in shown and "ζ̂ (log)" in shown
    assert sum(k.startswith("ζ̂ − ζ") for k in shown) == 3
    assert min(shown.values()) > 200, shown  # every series, the truth included, shows
    wrong = ValidationResult(t, zeta, zeta + error, zeta * 0, {"rho_measured": 1.0})
    fig = zeta_figure(wrong)
    panels = [ax for ax in fig.axes if ax.get_ylabel().startswith("error")]
    assert len(panels) == 3  # an error panel per joint, with the error itself
    assert np.allclose(panels[0].lines[0].get_ydata(), error[:, 0])

"""The C controllers, the compiled loop and the export against the Python originals.

Each C controller is fed the measured angles and references of a Python run (noise on) and
must give its Python twin's torques and telemetry to 1e-12 of the run's torque scale; the
compiled loop must give the Python loop's records to 1e-9 rad and N m (and the same stops,
with the same messages); every export must compile under -std=c99 -Wall -Wextra -Werror
-pedantic and replay a run to the same 1e-12. The expected values are the Python
controllers' own, an implementation written apart from the C.
"""

import dataclasses
import shutil
import subprocess

import numpy as np
import pytest

from delta_pin.controllers import NAMED
from delta_pin.exceptions import ParameterError, SimulationError
from delta_pin.kernel import load_kernel
from delta_pin.kernel.native_controller import CController, NativeParameters
from delta_pin.study.config import parse_config
from delta_pin.study.execution import controller_spec, nominal_controller, simulate_task
from delta_pin.study.tasks import iter_tasks

#: The C step against the Python one, relative to the run's largest torque.
STEP_REL = 1e-12
#: The compiled loop's records against the Python loop's [rad, rad/s, N m, m].
LOOP_ABS = 1e-9
#: The named controllers with a C form (computed torque needs the robot's dynamics).
C_NAMED = [label for label in NAMED if not label.startswith("computed_torque")]
#: The named controllers the compiled loop runs: the C ones and computed torque on every
#: model (the lumped one's massless links included: its reduced terms need no tree solve).
LOOP_NAMED = list(NAMED)
#: Variants the named controllers do not cover: the PD's other discretisations, the printed
#: compensation sign, an estimator with the adaptive gain.
VARIANTS = {
    "pd_forward": {"type": "pd", "discretisation": "forward_euler"},
    "pd_tustin": {"type": "pd", "discretisation": "tustin", "kp": 30.0},
    "vs_as_printed_sign": {"type": "virtual_sensor", "compensation_sign": "as_printed",
                           "kt": 0.5},
    "eso_adaptive": {"type": "linear_eso", "adaptive": True, "bandwidth": 150.0},
    "tde_tustin": {"type": "time_delay", "discretisation": "tustin", "bandwidth": 300.0},
}
COLUMNS = ("theta", "theta_dot", "theta_ddot", "tau", "tau_command", "zeta_hat", "x1_hat",
           "x2_hat", "gain", "platform", "closure_residual", "theta_measured", "zeta",
           "friction")

needs_kernel = pytest.mark.skipif(load_kernel(announce=False) is None,
                                  reason="the compiled kernel is unavailable")
pytestmark = needs_kernel


def _config(controllers, duration=1.0, **nominal):
    tables = {k: v for k, v in VARIANTS.items() if k in controllers}
    return parse_config({"study": {"name": "compiled", "duration": duration, "replicates": 1,
                                   "seed": 5, "controllers": list(controllers)},
                         "controllers": tables,
                         "nominal": {"noise_variance": 1e-3, **nominal},
                         "sweep": [{"kind": "noise", "levels": [nominal.get(
                             "noise_variance", 1e-3)]}]})


def _run(config, task, loop):
    import delta_pin.study.execution as execution

    real = execution.task_simulation_settings
    try:
        execution.task_simulation_settings = lambda t: dataclasses.replace(real(t), loop=loop)
        return simulate_task(task, config.setup)[0]
    finally:
        execution.task_simulation_settings = real


@pytest.mark.slow
@pytest.mark.parametrize("label", C_NAMED + list(VARIANTS))
def test_each_c_controller_gives_its_python_twins_torques(label):
    config = _config([label])
    task = next(iter_tasks(config))
    run = _run(config, task, "python")
    setup = config.setup
    from delta_pin.study.execution import _context

    controller = controller_spec(task, setup).build(
        _context(task, setup, setup.robot.nominal_model, setup.robot.friction_parameters))
    c = CController(load_kernel(), NativeParameters.of(controller.native_parameters(),
                                                       task.sample_period))
    controller.reset(task.sample_period)
    scale = float(np.max(np.abs(run.tau_command)))
    worst, telemetry = 0.0, 0.0
    for k in range(run.n):
        args = (run.t[k], run.theta_measured[k], run.theta_ref[k], run.theta_dot_ref[k],
                np.zeros(3))
        python, native = np.asarray(controller.update(*args)), c.step(*args)
        worst = max(worst, float(np.max(np.abs(python - native))))
        assert set(controller.telemetry) == set(c.telemetry), k
        for key, value in controller.telemetry.items():
            telemetry = max(telemetry, float(np.max(np.abs(np.asarray(value) - c.telemetry[key]))
                                             / max(np.max(np.abs(value)), 1e-300)))
    assert worst <= STEP_REL * scale, (worst, scale)
    assert telemetry <= 1e-12
    # The Python step is the run's own: the replay of its angles gives its torques.
    assert np.array_equal(np.asarray(controller.update(*args)).shape, (3,))


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["multirate", "rk4"])
def test_the_compiled_loop_gives_the_python_loops_records(scheme):
    config = _config(LOOP_NAMED + ["pd_tustin", "eso_adaptive"], scheme=scheme)
    for task in iter_tasks(config):
        python, native = _run(config, task, "python"), _run(config, task, "native")
        assert (python.config["loop"], native.config["loop"]) == ("python", "native")
        for column in COLUMNS:
            a, b = getattr(python, column), getattr(native, column)
            assert np.array_equal(np.isnan(a), np.isnan(b)), (task.controller, column)
            if np.isfinite(a).any():
                assert np.nanmax(np.abs(a - b)) <= LOOP_ABS, (task.controller, column)


@pytest.mark.slow
def test_the_compiled_loop_carries_the_sensor_and_actuator_chain():
    chain = {"encoder_counts": 2**17, "measurement_delay": 2, "torque_limit": 1.5,
             "actuator_bandwidth": 150.0}
    config = _config(["virtual_sensor", "linear_eso"], **chain)
    for task in iter_tasks(config):
        python, native = _run(config, task, "python"), _run(config, task, "native")
        assert python.config["saturated_samples"] == native.config["saturated_samples"] > 0
        for column in COLUMNS:
            a, b = getattr(python, column), getattr(native, column)
            if np.isfinite(a).any():
                assert np.nanmax(np.abs(a - b)) <= LOOP_ABS, (task.controller, column)


@pytest.mark.slow
def test_a_run_that_stops_stops_alike_in_both_loops():
    # Gains far too high for 1 ms: the arm leaves the workspace within a fraction of a second.
    config = parse_config({"study": {"name": "stop", "duration": 1.0, "replicates": 1,
                                     "controllers": ["wild"]},
                           "controllers": {"wild": {"type": "pd", "kp": 5000.0, "kd": 0.0}},
                           "nominal": {"noise_variance": 1e-3},
                           "sweep": [{"kind": "noise", "levels": [1e-3]}]})
    task = next(iter_tasks(config))
    stops = {}
    for loop in ("python", "native"):
        with pytest.raises(SimulationError) as caught:
            _run(config, task, loop)
        stops[loop] = caught.value
    python, native = stops["python"], stops["native"]
    assert str(python) == str(native)
    assert python.partial.n == native.partial.n > 0
    assert np.array_equal(python.partial.theta, native.partial.theta)


def _own_pd(context, kp=25.0):
    """A user's controller (a class of its own, so no C form): a P law."""
    from delta_pin.controllers import Controller

    class Own(Controller):
        name = "own"

        def reset(self, sample_period):
            pass

        def update(self, t, theta, theta_d, theta_dot_d, theta_ddot_d):
            return kp * (theta_d - theta)

    return Own()


def test_loop_native_says_why_it_cannot_be_had():
    config = parse_config({"study": {"name": "own", "duration": 0.05, "replicates": 1,
                                     "controllers": ["own"]},
                           "controllers": {"own": {"type": _own_pd}},
                           "sweep": [{"kind": "noise", "levels": [1e-3]}]})
    task = next(iter_tasks(config))
    with pytest.raises(ParameterError, match="loop='native'.*a controller with a C form"):
        _run(config, task, "native")
    assert _run(config, task, "auto").config["loop"] == "python"


@pytest.mark.slow
def test_a_models_dynamics_from_the_kernel_are_pinocchios():
    from delta_pin import DeltaModel
    from delta_pin.controllers import ControllerContext
    from delta_pin.kernel import ReducedTerms
    from delta_pin.robot.model_check import random_states
    from delta_pin.robot.parameters import DeltaParameters, FrictionParameters

    model = DeltaModel.from_parameters(DeltaParameters().replace(payload_mass=0.3))
    fast = ReducedTerms(model)
    context = ControllerContext(np.eye(3), model.parameters, FrictionParameters(), model,
                                FrictionParameters())
    assert isinstance(context.model_dynamics, ReducedTerms)
    for theta, w, _ in random_states(model.geometry, 8, np.random.default_rng(3)):
        slow = model.dynamics(theta, w)
        for a, b in zip(slow, fast.dynamics(theta, w), strict=True):
            assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a))
        assert np.allclose(fast.gravity(theta), slow[2], rtol=0, atol=1e-12 * 10)
        assert np.allclose(fast.mass_matrix(theta), slow[0], rtol=1e-12, atol=0)
        coriolis = fast.coriolis_matrix(theta, w)
        assert np.max(np.abs(coriolis - model.coriolis_matrix(theta, w))) <= 1e-12 * np.max(
            np.abs(coriolis))
        assert np.max(np.abs(coriolis @ w - slow[1])) <= 1e-12 * np.max(np.abs(slow[1]))
        # Christoffel's C: M_dot - 2 C is skew-symmetric (M_dot by central differences).
        h = 1e-6
        m_dot = (model.mass_matrix(theta + h * w) - model.mass_matrix(theta - h * w)) / (2 * h)
        skew = m_dot - 2 * coriolis
        assert np.max(np.abs(skew + skew.T)) <= 1e-7 * np.max(np.abs(m_dot))


# --- the export ---------------------------------------------------------------------------


def _csv(run, path):
    header = ("t,theta_1,theta_2,theta_3,theta_ref_1,theta_ref_2,theta_ref_3,theta_dot_ref_1,"
              "theta_dot_ref_2,theta_dot_ref_3,theta_ddot_ref_1,theta_ddot_ref_2,"
              "theta_ddot_ref_3")
    rows = np.column_stack([run.t, run.theta_measured, run.theta_ref, run.theta_dot_ref,
                            np.zeros_like(run.theta_ref)])
    with open(path, "w") as fh:
        fh.write(header + "\n")
        for row in rows:
            fh.write(",".join(repr(float(x)) for x in row) + "\n")


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None,
                    reason="make and a C compiler are needed")
@pytest.mark.parametrize("label", ["pd_only", "virtual_sensor", "virtual_sensor_standard_k1",
                                   "sto_filtered", "levant_third_order", "linear_eso",
                                   "time_delay", "pd_tustin", "vs_as_printed_sign"])
def test_an_export_compiles_strictly_and_replays_the_python_torques(label, tmp_path):
    from delta_pin.export import export_study_controller

    config = _config([label])
    done = export_study_controller(label, tmp_path / "c", config)
    build = subprocess.run(["make", "-C", str(tmp_path / "c")], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr + build.stdout
    assert "-std=c99 -Wall -Wextra -Werror -pedantic" in build.stdout
    run = _run(config, next(iter_tasks(config)), "python")
    _csv(run, tmp_path / "in.csv")
    replay = subprocess.run([str(tmp_path / "c" / "replay"), str(tmp_path / "in.csv"),
                             str(tmp_path / "out.csv")], capture_output=True, text=True)
    assert replay.returncode == 0, replay.stderr
    out = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    assert out.shape == (run.n, 4)
    assert np.array_equal(out[:, 0], run.t)
    scale = float(np.max(np.abs(run.tau_command)))
    assert np.max(np.abs(out[:, 1:] - run.tau_command)) <= STEP_REL * scale
    assert done.name == label


def test_an_export_refuses_what_has_no_c_form_in_one_line(tmp_path, capsys):
    from delta_pin.cli import main

    assert main(["export", "--controller", "computed_torque_exact", "--out",
                 str(tmp_path)]) == 2
    assert "computed torque needs the robot's dynamics" in capsys.readouterr().err
    assert main(["export", "--controller", "nobody", "--out", str(tmp_path)]) == 2
    assert "one of the named controllers" in capsys.readouterr().err


def test_the_exported_parameters_are_the_pythons_to_the_bit(tmp_path):
    import re

    from delta_pin.export import export_study_controller

    config = _config(["vs_as_printed_sign"])
    export_study_controller("vs_as_printed_sign", tmp_path, config)
    text = (tmp_path / "vs_as_printed_sign.c").read_text()
    controller, period = nominal_controller(config, "vs_as_printed_sign")
    fields = controller.native_parameters()
    kt = re.search(r"(\S+), /\* kt = ", text).group(1)
    assert float.fromhex(kt) == fields["kt"] == 0.5
    assert float.fromhex(re.search(r"(\S+), /\* period = ", text).group(1)) == period
    assert "0x1.0000000000000p+0, /* sign = 1 */" in text  # as printed: tau_PD + k zeta_hat


def test_the_lumped_models_terms_from_the_kernel_are_pinocchios():
    """Massless rods: the tree's mass matrix is singular, the reduced one is not."""
    from delta_pin import DeltaModel
    from delta_pin.kernel import ReducedTerms
    from delta_pin.robot.model_check import random_states

    lumped = DeltaModel.from_parameters(mass_model="lumped")
    fast = ReducedTerms(lumped)
    for theta, w, _ in random_states(lumped.geometry, 10, np.random.default_rng(4)):
        for slow, quick in zip(lumped.dynamics(theta, w), fast.dynamics(theta, w),
                               strict=True):
            assert np.max(np.abs(quick - slow)) <= 1e-12 * max(np.max(np.abs(slow)), 1.0)

"""Robot files, a robot's own joint convention and paths, and the chain in studies."""

import csv
import math
import os
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from delta_pin import DeltaModel, FrictionParameters, load_robot
from delta_pin.cli import main
from delta_pin.exceptions import ConfigError, LogError
from delta_pin.robot.convention import JointConvention
from delta_pin.study import parse_config, run_study
from delta_pin.trajectories import read_mat_path

ROOT = Path(__file__).resolve().parents[1]
RL5 = ROOT / "studies" / "robots" / "rl5_1450.toml"
Q0 = 5.327998 * math.pi / 180


def _mat(path: Path, q: np.ndarray, t: np.ndarray, axes: int = 5, **extra) -> Path:
    """A joint-path file of the RL5's layout: Qrad = angles, rates, accelerations of `axes`."""
    n = len(t)
    rates = np.gradient(q, t, axis=0)
    accels = np.gradient(rates, t, axis=0)
    qrad = np.zeros((n, 3 * axes))
    qrad[:, :3], qrad[:, axes:axes + 3], qrad[:, 2 * axes:2 * axes + 3] = q, rates, accels
    scipy.io.savemat(str(path), {"Qrad": qrad, "time": t[:, None], **extra})
    return path


def test_the_rl5_robot_file_gives_its_model_and_convention():
    model = load_robot(RL5)
    c = model.joint_convention
    assert c.sign == (-1.0, -1.0, -1.0) and c.offset == pytest.approx((Q0,) * 3, abs=1e-15)
    p = model.parameters
    assert (p.upper_arm_length, p.lower_arm_length, p.base_radius, p.platform_radius) == (
        0.42, 1.055, 0.33, 0.125)
    # The known I of Eq. (3) with the CAD arm: k^2 Ig + (I_c + m c^2) + L_a^2 (m_e + 2/3 m_b),
    # written out from the robot file's numbers.
    arm = 0.06540843692799998 + 3.696 * 0.2463**2
    expected = 55.0**2 * 2.07e-4 + arm + 0.42**2 * (0.226 + 2.0 / 3.0 * 1.05)
    assert model.known_inertia[0, 0] == pytest.approx(expected, rel=1e-12)
    # The model's mass matrix at rest holds that I on its diagonal, plus the platform's share.
    mass, _, grav = model.dynamics(np.zeros(3), np.zeros(3))
    assert np.all(np.diag(mass) > expected) and np.all(grav < 0)  # gravity pulls the arms down


def test_the_joint_convention_maps_angles_rates_and_torques():
    c = JointConvention((-1, 1, -1), (0.1, 0.0, -0.2))
    q = np.array([[0.3, -0.4, 0.5]])
    theta = c.to_model(q)
    np.testing.assert_allclose(theta, [[-0.2, -0.4, -0.7]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(c.from_model(theta), q, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(c.scale([[1.0, 2.0, 3.0]]), [[-1.0, 2.0, -3.0]])
    for bad in ((1, 0, 1), (1, 1), (2, 1, 1)):
        with pytest.raises(Exception, match="joint_sign"):
            JointConvention(bad)
    with pytest.raises(Exception, match=r"joint_offset"):
        JointConvention((1, 1, 1), (0.0, 0.0))


def test_a_robots_log_in_its_own_convention_validates_as_the_models(tmp_path):
    """The validator reads a robot's log in the robot's own angles and gets the same truth
    as from the same log in the model's convention."""
    from delta_pin import validate
    from delta_pin.controllers import PDController
    from delta_pin.simulation.settings import SimulationSettings
    from delta_pin.simulation.simulator import simulate

    plain = DeltaModel.from_parameters()
    own = DeltaModel.from_parameters()
    own.joint_convention = JointConvention((-1, -1, -1), (0.1, 0.1, 0.1))
    run = simulate(own, PDController(), settings=SimulationSettings(duration=0.3))
    own_log = run.write_joint_log(tmp_path / "own.csv")
    rows = list(csv.DictReader(open(own_log)))
    assert float(rows[0]["theta_1"]) == pytest.approx(0.1)  # theta = 0 read as q = 0.1
    run.config["plant"].pop("joint_convention")  # the same run, written in the model's angles
    model_log = run.write_joint_log(tmp_path / "model.csv")
    friction = FrictionParameters()
    a = validate(own_log, own, friction).summary
    b = validate(model_log, plain, friction).summary
    assert a["rho_measured"] == pytest.approx(b["rho_measured"], rel=1e-12)
    np.testing.assert_allclose(a["inverse_dynamics_residual_max"],
                               b["inverse_dynamics_residual_max"], rtol=1e-6, atol=1e-12)


def test_a_mat_joint_path_is_read_in_the_robots_convention(tmp_path):
    t = np.arange(0, 0.5, 1e-3)
    q = np.column_stack([0.05 * np.sin(2 * np.pi * t + k) for k in range(3)])
    path = _mat(tmp_path / "trj.mat", q, t)
    convention = JointConvention((-1, -1, -1), (Q0,) * 3)
    jp = read_mat_path(path, convention)
    np.testing.assert_allclose(jp.theta, -q + Q0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(jp.theta_dot, -np.gradient(q, t, axis=0), rtol=1e-14)
    ref = jp.reference(load_robot(RL5).geometry, t)  # at its own samples: the samples
    assert np.array_equal(ref.theta, jp.theta) and np.array_equal(ref.theta_ddot, jp.theta_ddot)
    for arrays, missing in (({"time": t[:, None]}, "Qrad"), ({"Qrad": np.zeros((3, 15))}, "time")):
        scipy.io.savemat(str(tmp_path / "bad.mat"), arrays)
        with pytest.raises(LogError, match=f"has no {missing}"):
            read_mat_path(tmp_path / "bad.mat")
    scipy.io.savemat(str(tmp_path / "odd.mat"), {"Qrad": np.zeros((3, 10)),
                                                 "time": np.zeros((3, 1))})
    with pytest.raises(LogError, match=r"Qrad is \(3, 10\)"):
        read_mat_path(tmp_path / "odd.mat")
    (tmp_path / "text.mat").write_text("not a mat file")
    with pytest.raises(LogError, match="is not a MATLAB v5 .mat file"):
        read_mat_path(tmp_path / "text.mat")


def _rl5_study(tmp_path: Path, **nominal) -> dict:
    t = np.arange(0, 0.4, 1e-3)
    theta = np.column_stack([0.2 + 0.05 * np.sin(2 * np.pi * 2 * t + k) for k in range(3)])
    q = -(theta - Q0)  # the robot's own angles of a path about theta = 0.2
    _mat(tmp_path / "trj.mat", q, t)
    return {"study": {"name": "rl5", "duration": 0.2, "replicates": 1,
                      "controllers": ["pd", "vs"]},
            "robot": {"file": str(RL5)},
            "controllers": {"pd": {"type": "pd", "kp": 2500.0, "kd": 60.0},
                            "vs": {"type": "virtual_sensor", "kp": 2500.0, "kd": 60.0}},
            "trajectories": {"trj": {"file": "trj.mat"}},
            "nominal": {"trajectory": "trj", "noise_variance": 0.0, **nominal},
            "grid": [{"encoder_counts": [2**17 * 55, 4096], "measurement_delay": [0, 1]}]}


def test_a_study_on_the_rl5_with_a_joint_path_and_the_chain(tmp_path):
    config = parse_config(_rl5_study(tmp_path, torque_limit=60.0, actuator_bandwidth=300.0),
                          str(tmp_path / "s.toml"))
    assert config.nominal_value("torque_limit") == 60.0
    records = run_study(config, tmp_path / "out", progress=False)
    assert len(records) == 8 and all(r["error"] is None for r in records), records[0]["error"]
    tasks = [r["task"] for r in records]
    assert {(t["encoder_counts"], t.get("measurement_delay", 0)) for t in tasks} == {
        (2**17 * 55, 0), (2**17 * 55, 1), (4096, 0), (4096, 1)}
    assert all("saturated_samples" in r for r in records)
    from delta_pin.study.report import write_results_csv

    rows = list(csv.DictReader(open(write_results_csv(records, tmp_path / "r.csv"))))
    assert {"encoder_counts", "measurement_delay", "torque_limit", "actuator_bandwidth",
            "saturated_samples"} <= set(rows[0])
    assert {r["measurement_delay"] for r in rows} == {"0", "1"}  # every row has the column
    # A coarse encoder costs tracking, on the same path and draws.
    err = {(t["encoder_counts"], t.get("measurement_delay", 0)): r["metrics"][
        "ee_error_rms_mm"] for t, r in zip(tasks, records, strict=True)
        if r["task"]["controller"] == "pd"}
    assert err[(4096, 0)] > err[(2**17 * 55, 0)]


def test_the_robot_files_limit_is_the_chains_default(tmp_path):
    robot = tmp_path / "robot.toml"
    robot.write_text(f'[robot]\nfile = "{RL5}"\ntorque_limit = [40.0, 50.0, 60.0]\n')
    data = _rl5_study(tmp_path)
    data["robot"] = {"file": str(robot)}
    config = parse_config(data, str(tmp_path / "s.toml"))
    assert config.nominal_value("torque_limit") == (40.0, 50.0, 60.0)
    data["nominal"]["torque_limit"] = 10.0  # the study's own wins
    assert parse_config(data, str(tmp_path / "s.toml")).nominal_value("torque_limit") == 10.0


@pytest.mark.parametrize("where, value, key", [
    ("nominal", {"encoder_counts": -5}, "nominal.encoder_counts"),
    ("nominal", {"encoder_counts": 4096.5}, "nominal.encoder_counts"),
    ("nominal", {"measurement_delay": -1}, "nominal.measurement_delay"),
    ("nominal", {"torque_limit": 0.0}, "nominal.torque_limit"),
    ("nominal", {"actuator_bandwidth": 1e7}, "nominal.actuator_bandwidth"),
    ("robot", {"joint_sign": [1, 2, 1]}, "robot.joint_sign"),
    ("robot", {"joint_offset": [0.0, 0.0]}, "robot.joint_offset"),
    ("robot", {"torque_limit": -1.0}, "robot.torque_limit"),
])
def test_bad_chain_and_convention_values_are_refused_naming_the_key(tmp_path, where, value, key):
    data = {"study": {"name": "bad", "controllers": ["pd_only"]}, where: value,
            "sweep": [{"kind": "noise", "levels": [0.0]}]}
    study = tmp_path / "bad.toml"
    study.write_text(_toml(data))
    out = tmp_path / "out"
    assert main(["compare", "--config", str(study), "--out", str(out)]) == 2
    assert not out.exists()  # refused before anything is written
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        parse_config(data, str(study))


def _toml(data: dict) -> str:
    """A minimal TOML writer for the tests' flat tables."""
    lines = []

    def value(v):
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)
    for table, entries in data.items():
        if isinstance(entries, list):
            for entry in entries:
                lines.append(f"[[{table}]]")
                lines += [f"{k} = {value(v)}" for k, v in entry.items()]
        else:
            lines.append(f"[{table}]")
            lines += [f"{k} = {value(v)}" for k, v in entries.items()]
    return "\n".join(lines) + "\n"


@pytest.mark.skipif(not os.environ.get("DELTA_PIN_RL5"),
                    reason="DELTA_PIN_RL5 names no clone of testbedCIIRC/delta-robot-public")
def test_the_rl5_forward_kinematics_reproduces_its_makers_tool_point():
    import importlib.util

    spec = importlib.util.spec_from_file_location("rl5_tcp", ROOT / "benchmarks" / "rl5_tcp.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    error, samples = module.tool_point_error(Path(os.environ["DELTA_PIN_RL5"]))
    assert samples == 5671 and error <= 1e-9

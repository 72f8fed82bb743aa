import json

import numpy as np
import pytest

from delta_pin import FrictionParameters, SerialModel, validate
from delta_pin.simulation.serial_plant import SerialPlant
from delta_pin.study.serial_arms import SerialStudySettings, run_serial_study, write_serial_report

FD_REL = 1e-6


@pytest.fixture(scope="module")
def ur5():
    return SerialModel.example("ur5")


def test_serial_dynamics_identities(ur5, rng):
    q, v, tau = rng.normal(0, 0.5, 6), rng.normal(0, 1, 6), rng.normal(0, 5, 6)
    m, c, g = ur5.dynamics(q, v)
    np.testing.assert_allclose(m, m.T, atol=1e-12)
    acc = ur5.forward_dynamics(q, v, tau)
    np.testing.assert_allclose(m @ acc + c + g, tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ur5.inverse_dynamics(q, v, acc), tau, rtol=0, atol=1e-9)
    assert np.all(np.diag(ur5.known_inertia) > 0)


@pytest.mark.slow
def test_serial_plant_zeta_is_consistent_with_rnea(ur5):
    study = run_serial_study(SerialStudySettings(arms=("ur5",), duration=0.3))
    r = study["ur5"]["virtual_sensor"]["result"]
    assert r.config["plant_backend"] == "python"
    friction = FrictionParameters.uniform(6, 0.5, 50.0, 0.5)
    from delta_pin.analysis.validation import ValidationSettings

    res = validate(_log(r), ur5, friction, ValidationSettings(after=0.1))
    assert np.max(np.abs(res.zeta - r.zeta)) < 1e-8 * np.max(np.abs(r.zeta))


def _log(r):
    import tempfile
    from pathlib import Path

    return r.write_joint_log(Path(tempfile.mkdtemp()) / "log.npz")


@pytest.mark.slow
def test_serial_study_report(tmp_path):
    settings = SerialStudySettings(arms=("panda",), duration=0.2)
    study = run_serial_study(settings)
    paths = write_serial_report(study, settings, tmp_path)
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert set(data["runs"]["panda"]) == {"pd_only", "virtual_sensor",
                                          "virtual_sensor_standard", "computed_torque_exact"}
    assert (tmp_path / "panda.png") in paths and "| panda |" in (tmp_path / "report.md").read_text()


def test_serial_plant_refuses_wrong_friction(ur5):
    from delta_pin import ParameterError

    with pytest.raises(ParameterError, match="6 values"):
        SerialPlant(ur5, FrictionParameters())

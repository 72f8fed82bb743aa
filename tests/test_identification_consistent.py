"""The physically consistent fit: pseudo-inertias by their definition, the SDP's result."""

import numpy as np
import pytest

from delta_pin import DeltaModel, DeltaParameters, FrictionParameters
from delta_pin.identification import ClosedChainRegressor, FrictionShape
from delta_pin.identification.consistent import consistency_violations, pseudo_inertia

pytest.importorskip("cvxpy")


def _parameters(m, c, inertia_about_centre):
    """Pinocchio's ten parameters of a body: inertia about the frame's origin."""
    c = np.asarray(c, float)
    about_origin = inertia_about_centre + m * (c @ c * np.eye(3) - np.outer(c, c))
    i = about_origin
    return np.array([m, *(m * c), i[0, 0], i[0, 1], i[1, 1], i[0, 2], i[1, 2], i[2, 2]])


def test_a_point_mass_pseudo_inertia_is_m_times_its_homogeneous_point_squared():
    """J = integral of [x; 1][x; 1]^T dm: for a point mass, m [c; 1][c; 1]^T."""
    m, c = 0.7, np.array([0.1, -0.2, 0.05])
    point = np.append(c, 1.0)
    np.testing.assert_allclose(pseudo_inertia(_parameters(m, c, np.zeros((3, 3)))),
                               m * np.outer(point, point), atol=1e-15)


def test_a_box_is_consistent_and_an_impossible_inertia_is_not():
    m, (a, b, h) = 2.0, (0.3, 0.1, 0.05)
    box = m / 12 * np.diag([b**2 + h**2, a**2 + h**2, a**2 + b**2])
    assert np.linalg.eigvalsh(pseudo_inertia(_parameters(m, [0, 0, 0.2], box)))[0] > 0
    impossible = np.diag([1.0, 0.1, 0.1])  # Ixx > Iyy + Izz: no density gives it
    assert np.linalg.eigvalsh(pseudo_inertia(_parameters(m, [0, 0, 0], impossible)))[0] < 0


@pytest.mark.parametrize("mass_model", ["distributed", "lumped"])
def test_the_nominal_robots_are_physically_consistent(mass_model):
    model = DeltaModel.from_parameters(DeltaParameters(), mass_model)
    regressor = ClosedChainRegressor(model, FrictionShape.of(FrictionParameters()))
    assert consistency_violations(regressor, regressor.parameters(FrictionParameters())) == []


@pytest.mark.slow
def test_the_consistent_fit_gives_a_urdf_every_body_of_which_can_exist(tmp_path):
    from delta_pin.identification.excitation import (
        ExcitationSettings,
        design_excitation,
        simulate_excitation,
    )
    from delta_pin.identification.fit import IdentificationSettings, identify, structure
    from delta_pin.identification.outputs import write_identification
    from delta_pin.io.logs import JointLog

    nominal, friction = DeltaModel.from_parameters(), FrictionParameters()
    regressor = ClosedChainRegressor(nominal, FrictionShape.of(friction))
    base = structure(regressor)
    design = design_excitation(regressor, base, friction,
                               ExcitationSettings(iterations=60, restarts=4))
    truth = DeltaModel.from_parameters(DeltaParameters().replace(payload_mass=0.3))
    true_friction = friction.scaled(1.5)
    run = simulate_excitation(design.trajectory, truth, true_friction, 20.0, 1e-8, 3)
    log = JointLog(run.t, run.theta_measured, run.tau)
    wls = identify(log, nominal, friction, base=base,
                   settings=IdentificationSettings(keep_nominal=True))
    fit = identify(log, nominal, friction, base=base,
                   settings=IdentificationSettings(method="consistent"))
    assert consistency_violations(regressor, fit.parameters) == []
    np.testing.assert_allclose(fit.friction.gamma4, true_friction.gamma4, rtol=0.05)
    np.testing.assert_allclose(fit.friction.gamma6, true_friction.gamma6, rtol=0.05)
    assert np.all(fit.rms("holdout") <= 1.5 * wls.rms("holdout"))  # no worse a model
    write_identification(fit, nominal, tmp_path)
    again = ClosedChainRegressor(DeltaModel.from_urdf(tmp_path / "identified.urdf"))
    assert consistency_violations(again, again.parameters()) == []

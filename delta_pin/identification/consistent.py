"""A physically consistent fit: every body a mass distribution that can exist (Wensing 2017).

Least squares on the base parameters finds combinations; a full parameter vector made
from them (the nominal one moved the least) can give a link a negative mass or an
inertia no body has, and then no URDF holds it. Wensing, Kim and Slotine ("Linear
matrix inequalities for physically consistent inertial parameter identification", IEEE
RA-L 3(1), 2018) show that a body's ten parameters are those of some non-negative
density exactly when its pseudo-inertia matrix

    J = [[Sigma, h], [h^T, m]],   Sigma = tr(I)/2 * 1 - I,

is positive semidefinite, with m its mass, h = m c its first moments and I its inertia
about the frame's origin (Pinocchio's ``toDynamicParameters`` order). The fit is then a
semidefinite program over the full parameter vector pi:

    minimise |R pi - Q^T y|^2 + lambda |D^-1 (pi - pi_nominal)|^2
    subject to J_i(pi) >= 0 for every body, armature >= 0, Coulomb and viscous levels >= 0,
               and the bodies the robot's file makes massless (a joint's cross, the
               slides that carry the platform's translation) held massless,

with Q R the weighted regressor's QR factors (the same objective as the weighted least
squares, in 132 unknowns instead of its rows) and a small ``lambda`` that settles the
directions no torque sees at the nominal values (scaled by ``D``, each parameter's size).
Solved by cvxpy (Clarabel, an interior-point solver for the PSD cone): the ``consistent``
extra, ``pip install 'delta-pin[consistent]'``.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import IdentificationError, ParameterError
from .regressor import ClosedChainRegressor

#: lambda over the mean squared singular value of the scaled regressor.
REGULARISATION = 1e-8
#: A parameter's scale is at least this fraction of its body's mass-scale.
SCALE_FLOOR = 1e-3


def pseudo_inertia(p: np.ndarray) -> np.ndarray:
    """J (4, 4) of ten dynamic parameters (m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (float(x) for x in p)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    h = np.array([hx, hy, hz])
    return np.block([[sigma, h[:, None]], [h[None, :], np.array([[m]])]])


def consistency_violations(regressor: ClosedChainRegressor, pi: np.ndarray,
                           tolerance: float = 1e-9) -> list[tuple[str, float]]:
    """Bodies whose pseudo-inertia has a negative eigenvalue, with the smallest one."""
    out = []
    for b, body in enumerate(regressor.bodies):
        lowest = float(np.linalg.eigvalsh(pseudo_inertia(pi[10 * b:10 * b + 10]))[0])
        if lowest < -tolerance:
            out.append((body, lowest))
    return out


def consistent_parameters(regressor: ClosedChainRegressor, a: np.ndarray, y: np.ndarray,
                          nominal: np.ndarray) -> np.ndarray:
    """The physically consistent pi closest (in the weighted residual) to ``a pi = y``.

    ``a`` is the weighted full regressor (rows, p), ``y`` the weighted torques and
    ``nominal`` the nominal pi that settles what the log does not see.

    Raises:
        ParameterError: without cvxpy (the ``consistent`` extra).
        IdentificationError: when the solver fails (its status named).

    """
    try:
        import cvxpy as cp
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise ParameterError("--method", "consistent",
                             "cvxpy installed: pip install 'delta-pin[consistent]'") from exc
    p = regressor.n_parameters
    scale = _scales(regressor, nominal, a)
    q, r = np.linalg.qr(a * scale[None, :])
    target = q.T @ y
    xi = cp.Variable(p)  # pi = nominal + scale * xi
    pi = nominal + cp.multiply(scale, xi)
    lam = REGULARISATION * float(np.sum(r**2)) / p
    objective = cp.sum_squares(r @ xi - (target - r @ (nominal / scale))) \
        + lam * cp.sum_squares(xi)
    constraints = _physical(cp, regressor, nominal, xi, pi, massless_rigid=True)
    problem = cp.Problem(cp.Minimize(objective), constraints)
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise IdentificationError(f"the physically consistent fit's solver failed ({exc}); "
                                  "fit by least squares (--method wls)") from None
    if problem.status not in ("optimal", "optimal_inaccurate") or xi.value is None:
        raise IdentificationError(f"the physically consistent fit ended {problem.status!r}; "
                                  "fit by least squares (--method wls)")
    return nominal + scale * np.asarray(xi.value)


#: A realisation may move each base parameter by at most this many standard deviations.
REALISATION_SIGMAS = 3.0
#: The pull toward the nominal, against the base parameters' misfit in deviations.
REALISATION_PULL = 1e-6


def consistent_realisation(regressor: ClosedChainRegressor, base_matrix: np.ndarray,
                           base_values: np.ndarray, base_std: np.ndarray,
                           nominal: np.ndarray) -> tuple[np.ndarray, float] | None:
    """A physically consistent pi with these base parameters (within their deviations).

    Base parameters fix only combinations: many full vectors give the same torques, and
    the one nearest the nominal need not be a set of bodies that can exist. This finds
    the consistent pi whose base parameters are nearest ``base_values`` in units of
    ``base_std`` (with a slight pull toward the nominal to settle the rest); a body the
    robot's file makes massless may take a mass at its frame's origin and nothing else.
    Returns it with the largest misfit in deviations, or None when that exceeds
    REALISATION_SIGMAS (no consistent robot gives these torques) or without cvxpy.
    Thin rods lie on the cone's boundary (their pseudo-inertia has rank 2), so an exact
    match is asked of no estimate.
    """
    try:
        import cvxpy as cp
    except ImportError:  # pragma: no cover - depends on the extra
        return None
    scale = _scales(regressor, nominal, base_matrix.T)
    xi = cp.Variable(regressor.n_parameters)
    pi = nominal + cp.multiply(scale, xi)
    constraints = _physical(cp, regressor, nominal, xi, pi, massless_rigid=False)
    std = np.asarray(base_std, dtype=float)
    misfit = cp.multiply(1.0 / std, (base_matrix * scale[None, :]) @ xi
                         - (base_values - base_matrix @ nominal))
    problem = cp.Problem(cp.Minimize(cp.sum_squares(misfit)
                                     + REALISATION_PULL * cp.sum_squares(xi)), constraints)
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        return None
    if problem.status not in ("optimal", "optimal_inaccurate") or xi.value is None:
        return None
    realised = nominal + scale * np.asarray(xi.value)
    worst = float(np.max(np.abs(base_matrix @ realised - base_values) / std))
    return (realised, worst) if worst <= REALISATION_SIGMAS else None


def _physical(cp, regressor: ClosedChainRegressor, nominal: np.ndarray, xi, pi,
              massless_rigid: bool) -> list:
    """Every body's pseudo-inertia PSD, armature and friction levels >= 0.

    A body massless in the robot's file stays massless (``massless_rigid``) or may carry
    a point mass at its frame's origin only.
    """
    constraints = []
    for b in range(len(regressor.bodies)):
        block = slice(10 * b, 10 * b + 10)
        if not np.any(nominal[block]):  # massless in the robot's file: a cross, a slide
            constraints.append(xi[10 * b + 1:10 * b + 10] == 0)
            constraints.append(xi[10 * b] == 0 if massless_rigid else pi[10 * b] >= 0)
            continue
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (pi[10 * b + k] for k in range(10))
        half = 0.5 * (ixx + iyy + izz)
        j = cp.bmat([[half - ixx, -ixy, -ixz, hx],
                     [-ixy, half - iyy, -iyz, hy],
                     [-ixz, -iyz, half - izz, hz],
                     [hx, hy, hz, m]])
        constraints.append(0.5 * (j + j.T) >> 0)
    for c, name in enumerate(regressor.names):
        if name.split(".")[0] in ("armature", "coulomb", "viscous"):
            constraints.append(pi[c] >= 0)
    return constraints


def _scales(regressor: ClosedChainRegressor, nominal: np.ndarray, a: np.ndarray
            ) -> np.ndarray:
    """Each parameter's size: its nominal magnitude, floored by its body's and its column's."""
    scale = np.abs(nominal).astype(float)
    for b in range(len(regressor.bodies)):
        block = slice(10 * b, 10 * b + 10)
        body = max(float(np.max(np.abs(nominal[block]))), 1e-6)
        scale[block] = np.maximum(scale[block], SCALE_FLOOR * body)
    column = np.linalg.norm(a, axis=0)
    relative = np.where(column > 0, 1.0 / np.maximum(column, 1e-300), 1.0)
    floor = 1e-6 * np.median(relative[column > 0]) if np.any(column > 0) else 1.0
    return np.where(scale > 0, scale, np.maximum(floor, 1e-9))


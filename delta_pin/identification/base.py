"""Base parameters: the combinations of the physical parameters that the torques determine.

Many of a robot's inertial parameters never act alone: a link that turns about one axis
shows only its inertia about that axis, a massless slide only the masses it carries, and
some never act at all. The identifiable combinations (Gautier's base parameters, "Numerical
calculation of the base inertial parameters of robots", J. Robotic Systems 8(4), 1991) are
found numerically: the regressor is evaluated at random states, its columns scaled to unit
norm, and a QR decomposition with column pivoting, W P = Q R, splits them into r
independent columns W1 and dependent ones W2 = W1 beta. Then W pi = W1 (pi1 + beta pi2):
the base parameters are pi_b = pi1 + beta pi2, each one physical parameter plus its group.
Columns that are zero at every state belong to no group: their parameters are
unidentifiable and reported as such.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

#: A scaled column whose R diagonal falls below this fraction of the largest is dependent.
RANK_TOLERANCE = 1e-8
#: A grouping coefficient smaller than this is round-off, not a member of the group.
GROUP_TOLERANCE = 1e-9


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of a regressor's columns.

    Attributes:
        names: the physical parameters (the regressor's columns).
        independent: indices of the columns that stay (one per base parameter).
        dependent: indices of the columns expressed through them.
        beta: (r, len(dependent)) with W[:, dependent] = W[:, independent] beta.
        unidentifiable: indices of the columns that are zero at every state.
        column_rms: each base parameter's column RMS over the states it was found from
            (the regressor's typical size in general motion; None when not recorded).

    """

    names: tuple[str, ...]
    independent: tuple[int, ...]
    dependent: tuple[int, ...]
    beta: np.ndarray
    unidentifiable: tuple[int, ...]
    column_rms: np.ndarray | None = None

    @property
    def rank(self) -> int:
        """Number of base parameters."""
        return len(self.independent)

    @property
    def matrix(self) -> np.ndarray:
        """K (r, p) with pi_b = K pi."""
        k = np.zeros((self.rank, len(self.names)))
        k[np.arange(self.rank), list(self.independent)] = 1.0
        if self.dependent:
            k[:, list(self.dependent)] = self.beta
        return k

    def of(self, pi: np.ndarray) -> np.ndarray:
        """The base parameters of a physical parameter vector."""
        return self.matrix @ pi

    def columns(self, w: np.ndarray) -> np.ndarray:
        """The base regressor W1 (the independent columns of ``w``)."""
        return w[:, list(self.independent)]

    def label(self, b: int) -> str:
        """The short name of base parameter ``b``: its leading physical parameter."""
        return self.names[self.independent[b]]

    def grouping(self, b: int) -> str:
        """Base parameter ``b`` as a sum of physical parameters, e.g. ``a + 0.18 b``."""
        terms = [self.names[self.independent[b]]]
        for j, col in enumerate(self.dependent):
            c = self.beta[b, j]
            if abs(c) > GROUP_TOLERANCE:
                terms.append(f"{'+' if c > 0 else '-'} {abs(c):.6g} {self.names[col]}")
        return " ".join(terms)

    def groupings(self) -> list[str]:
        """Every base parameter's grouping, in order."""
        return [self.grouping(b) for b in range(self.rank)]

    def unidentifiable_names(self) -> list[str]:
        """The physical parameters that no torque depends on."""
        return [self.names[i] for i in self.unidentifiable]


def base_parameters(w: np.ndarray, names: tuple[str, ...]) -> BaseParameters:
    """The base parameters of the columns of ``w`` (rows: many random states)."""
    norms = np.linalg.norm(w, axis=0)
    scale = float(np.max(norms))
    zero = tuple(int(i) for i in np.flatnonzero(norms <= RANK_TOLERANCE * scale))
    live = [i for i in range(w.shape[1]) if i not in zero]
    scaled = w[:, live] / norms[live]
    _, r, perm = scipy.linalg.qr(scaled, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > RANK_TOLERANCE * diag[0]))
    independent = [live[i] for i in perm[:rank]]
    dependent = [live[i] for i in perm[rank:]]
    # W2 = W1 beta, solved on the unscaled columns (least squares; exact in exact arithmetic).
    beta = (np.linalg.lstsq(w[:, independent], w[:, dependent], rcond=None)[0]
            if dependent else np.zeros((rank, 0)))
    beta[np.abs(beta) < GROUP_TOLERANCE] = 0.0
    return BaseParameters(tuple(names), tuple(independent), tuple(dependent + list(zero)),
                          np.hstack([beta, np.zeros((rank, len(zero)))]), zero,
                          np.sqrt(np.mean(w[:, independent] ** 2, axis=0)))

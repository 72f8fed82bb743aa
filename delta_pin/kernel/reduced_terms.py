"""M(theta) and C(theta, w) w + G(theta) of a Delta model, evaluated in the compiled kernel."""

from __future__ import annotations

import numpy as np

from ..exceptions import NonFiniteError
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from .handle import KernelModel, pointer


class ReducedTerms:
    """M(theta) and C(theta, w) w + G(theta) of a :class:`DeltaModel`, in the compiled kernel.

    The same quantities as :meth:`DeltaModel.dynamics` (M and the sum of the other two),
    from one multirate node at the tree assembled on the closures, about 40 times faster;
    the last assembly is the next call's warm start. For controllers that hold a model
    (computed torque).

    Raises:
        KernelUnavailable: when the kernel cannot be built.

    """

    def __init__(self, model: DeltaModel) -> None:
        self._kernel = KernelModel(model, FrictionParameters.none())
        self.model = model
        self._started = False
        self._q = np.zeros(model.model.nv)
        self._theta, self._w = np.zeros(3), np.zeros(3)
        self._mass, self._h, self._rcond = np.zeros((3, 3)), np.zeros(3), np.zeros(1)
        self._ptrs = tuple(pointer(a) for a in (
            self._q, self._theta, self._w, self._mass, self._h, self._rcond))

    def _call(self) -> int:
        return self._kernel.lib.dp_plant_reduced_terms(self._kernel.handle, *self._ptrs)

    def __call__(self, theta: np.ndarray, theta_dot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """M (3, 3) [kg m^2] and C theta_dot + G (3,) [N m] at (theta, theta_dot).

        Raises:
            UnreachableError, AssemblyError: from the model, when theta has no assembly.

        """
        self._theta[:], self._w[:] = theta, theta_dot
        if not self._started:  # the first call assembles in Python, with its checks
            self._q[:] = self.model.full_state(theta).q
            self._started = True
        if self._call() != 0:  # far from the last configuration: assemble afresh
            self._q[:] = self.model.full_state(theta).q
            if self._call() != 0:
                raise NonFiniteError("reduced dynamics", f"no closed assembly at theta={theta}")
        return self._mass.copy(), self._h.copy()

"""M(theta) and C(theta, w) w + G(theta) of a Delta model, evaluated in the compiled kernel."""

from __future__ import annotations

import functools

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
    (computed torque, a user's gravity compensation): :meth:`dynamics`,
    :meth:`mass_matrix`, :meth:`gravity` and :meth:`coriolis_matrix` are
    :class:`DeltaModel`'s, served by the kernel.

    Raises:
        KernelUnavailable: when the kernel cannot be built.

    """

    def __init__(self, model: DeltaModel) -> None:
        self._kernel = KernelModel(model, FrictionParameters.none(), plant=False)
        self.model = model
        self._started = False
        self._q = np.zeros(model.model.nv)
        self._theta, self._w = np.zeros(3), np.zeros(3)
        self._mass, self._h, self._rcond = np.zeros((3, 3)), np.zeros(3), np.zeros(1)
        self._ptrs = tuple(pointer(a) for a in (
            self._q, self._theta, self._w, self._mass, self._h, self._rcond))
        self._c, self._g = np.zeros(3), np.zeros(3)
        self._c_ptr, self._g_ptr = pointer(self._c), pointer(self._g)
        self._coriolis = np.zeros((3, 3))
        self._coriolis_ptr = pointer(self._coriolis)

    def _call(self) -> int:
        """The kernel's M and C w + G at the bound (theta, w), no fallback: its status."""
        return self._kernel.lib.dp_plant_reduced_terms(self._kernel.handle, *self._ptrs)

    def _served(self, call, theta: np.ndarray, theta_dot: np.ndarray) -> None:
        """The kernel ``call()`` at (theta, theta_dot), warm-started from the last assembly.

        The first call assembles in Python, with its checks; a call the kernel cannot
        close from the last configuration (far from it) assembles afresh once.

        Raises:
            NonFiniteError: when even the fresh assembly does not close.

        """
        self._theta[:], self._w[:] = theta, theta_dot
        if not self._started:
            self._q[:] = self.model.full_state(theta).q
            self._started = True
        if call() != 0:
            self._q[:] = self.model.full_state(theta).q
            if call() != 0:
                raise NonFiniteError("reduced dynamics", f"no closed assembly at theta={theta}")

    def __call__(self, theta: np.ndarray, theta_dot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """M (3, 3) [kg m^2] and C theta_dot + G (3,) [N m] at (theta, theta_dot).

        Raises:
            UnreachableError, AssemblyError: from the model, when theta has no assembly.

        """
        self._served(self._call, theta, theta_dot)
        return self._mass.copy(), self._h.copy()

    def dynamics(self, theta: np.ndarray, theta_dot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M (3, 3), C theta_dot (3,) and G (3,), as :meth:`DeltaModel.dynamics`.

        One assembly: G from the node at the same configuration with no velocity.
        """
        self._served(functools.partial(self._kernel.lib.dp_plant_reduced_dynamics,
                                       self._kernel.handle, *self._ptrs[:4], self._c_ptr,
                                       self._g_ptr, self._ptrs[5]), theta, theta_dot)
        return self._mass.copy(), self._c.copy(), self._g.copy()

    def mass_matrix(self, theta: np.ndarray) -> np.ndarray:
        """M(theta) (3, 3) [kg m^2]."""
        return self(theta, np.zeros(3))[0]

    def gravity(self, theta: np.ndarray) -> np.ndarray:
        """G(theta) (3,) [N m]."""
        return self.dynamics(theta, np.zeros(3))[2]

    def coriolis_matrix(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        """C(theta, theta_dot) (3, 3), as :meth:`DeltaModel.coriolis_matrix`.

        One kernel call: one assembly, then the same polarisation over six rates.
        """
        self._served(functools.partial(self._kernel.lib.dp_plant_coriolis_matrix,
                                       self._kernel.handle, *self._ptrs[:4],
                                       self._coriolis_ptr, self._ptrs[5]), theta, theta_dot)
        return self._coriolis.copy()


def compiled_terms(model) -> ReducedTerms | None:
    """The kernel's reduced terms of ``model``, or None where the kernel cannot serve it.

    None for anything but a :class:`DeltaModel` (a serial arm, a closed form, a user's
    model) and without the kernel (or with ``DELTA_PIN_NO_NATIVE``); the lumped model is
    served (its reduced terms need no solve with the tree's singular mass matrix).
    """
    from ..exceptions import KernelUnavailable, ModelError

    if not isinstance(model, DeltaModel):
        return None
    try:
        return ReducedTerms(model)
    except (KernelUnavailable, ModelError):
        return None


def served_dynamics(model):
    """``model``'s reduced dynamics for calls at every sample: the kernel's when it can.

    :func:`compiled_terms` (the same ``dynamics``, ``mass_matrix``, ``gravity`` and
    ``coriolis_matrix`` as :class:`DeltaModel`'s, about 15 µs a call instead of 1-3 ms,
    equal to 1e-12) where it serves ``model``, else ``model`` itself.
    """
    terms = compiled_terms(model)
    return model if terms is None else terms

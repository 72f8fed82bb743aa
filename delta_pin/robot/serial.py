"""Serial arms through Pinocchio: the same reduced interface as :class:`DeltaModel`.

The virtual sensor needs only the diagonal inertia I, so it applies to any arm. This module
gives a serial URDF (for instance one shipped by example-robot-data) the methods the
validator and the controllers use: ``dynamics`` (M, C theta_dot, G from CRBA and RNEA),
``forward_dynamics`` (ABA), ``inverse_dynamics`` and ``known_inertia``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import ModelError, NonFiniteError, ParameterError
from .urdf_extensions import read_text


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data wheel (models only)."""
    import pinocchio

    for parent in Path(pinocchio.__file__).resolve().parents:
        if parent.name == "cmeel.prefix":
            path = parent / "share" / "example-robot-data" / "robots"
            if path.is_dir():
                return path
    raise ModelError("example-robot-data", "its robots folder was not found in the cmeel prefix")


#: Arms of example-robot-data used by the serial-arm study: URDF path inside ``robots``.
EXAMPLE_ARMS = {
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
}


class SerialModel:
    """Reduced dynamics of a serial arm in the joints named ``joints``.

    Other joints are locked at their neutral value (``pin.buildReducedModel``).

    Args:
        path: the URDF.
        joints: the joints to keep, in order; all one-dof joints when None.
        known_inertia: I of Eq. (3) for the virtual sensor; when None, the diagonal of
            M(q_ref) plus the armature, which is what a user reading the link and rotor
            inertias off a CAD model at the home pose would know.
        q_ref: the home pose for that default [rad]; zeros when None.

    """

    mass_model = "urdf"
    parameters = None

    def __init__(self, path: str | Path, joints: list[str] | None = None,
                 known_inertia: np.ndarray | None = None, q_ref: np.ndarray | None = None
                 ) -> None:
        path = Path(path)
        if not path.is_file():
            raise ModelError(str(path), "no such URDF file")
        read_text(path)  # a binary file is refused with a clear message
        try:
            full = pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            reason = (str(exc).strip().splitlines() or ["unreadable"])[0]
            raise ModelError(str(path), f"is not a URDF Pinocchio can read ({reason})") from None
        names = [full.names[j] for j in range(1, full.njoints)]
        if joints is None:
            joints = [n for n in names if full.joints[full.getJointId(n)].nv == 1]
        missing = [j for j in joints if j not in names]
        if missing:
            raise ModelError(f"joints {missing}", f"are not in {path.name} (it has {names})")
        lock = [full.getJointId(n) for n in names if n not in joints]
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        kept = [model.names[j] for j in range(1, model.njoints)]
        if kept != list(joints):
            raise ModelError(f"joints {joints}", f"must follow the tree order {kept}")
        for j in range(1, model.njoints):
            if model.joints[j].nv != 1 or model.joints[j].nq != 1:
                raise ModelError(f'<joint name="{model.names[j]}">',
                                 "only one-degree-of-freedom joints are supported")
        self.source = str(path)
        self.model = model
        self.data = model.createData()
        self.joint_names = tuple(kept)
        self.n_joints = model.nv
        q_ref = np.zeros(self.n_joints) if q_ref is None else np.asarray(q_ref, dtype=float)
        if known_inertia is None:
            known = np.diag(np.diag(pin.crba(model, self.data, q_ref)))
        else:
            ki = np.asarray(known_inertia, dtype=float)
            known = np.diag(np.broadcast_to(ki, (self.n_joints,))) if ki.ndim < 2 else ki
        if known.shape != (self.n_joints,) * 2 or np.any(np.diag(known) <= 0):
            raise ParameterError("known_inertia", known_inertia,
                                 f"{self.n_joints} positive values or a diagonal matrix")
        self._known_inertia = known

    @classmethod
    def example(cls, name: str, **kwargs: object) -> SerialModel:
        """An arm shipped by example-robot-data (``ur5`` or ``panda``)."""
        if name not in EXAMPLE_ARMS:
            raise ParameterError("name", name, f"one of {sorted(EXAMPLE_ARMS)}")
        joints = kwargs.pop("joints", None)
        if joints is None and name == "panda":
            joints = [f"panda_joint{i}" for i in range(1, 8)]  # the fingers are locked
        return cls(example_robot_data_dir() / EXAMPLE_ARMS[name], joints=joints, **kwargs)

    @property
    def idx_act(self) -> np.ndarray:
        """Every joint is actuated."""
        return np.arange(self.n_joints)

    @property
    def end_effector_frame(self) -> int:
        """The last frame of the tree, taken as the end effector."""
        return self.model.nframes - 1

    def full_state(self, theta: np.ndarray, theta_dot: np.ndarray | None = None):
        """The state in the same form as :meth:`DeltaModel.full_state` (no closures)."""
        from .model import DeltaState

        q = self._check(theta, "theta")
        v = np.zeros(self.n_joints) if theta_dot is None else self._check(theta_dot,
                                                                          "theta_dot")
        p = self.end_effector_position(q)
        return DeltaState(q.copy(), v.copy(), q.copy(), v.copy(), p, np.zeros(3), 0.0)

    def end_effector_position(self, theta: np.ndarray) -> np.ndarray:
        """World position of :attr:`end_effector_frame` [m]."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(theta, dtype=float))
        return self.data.oMf[self.end_effector_frame].translation.copy()

    @property
    def known_inertia(self) -> np.ndarray:
        """I, (n, n) diagonal [kg m^2]."""
        return self._known_inertia.copy()

    def _check(self, x: np.ndarray, name: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_joints,):
            raise ParameterError(name, x, f"an array of shape ({self.n_joints},)")
        if not np.all(np.isfinite(x)):
            raise NonFiniteError(name, f"{name}={x}")
        return x

    def dynamics(self, theta: np.ndarray, theta_dot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M (n, n), C theta_dot (n,), G (n,)."""
        q = self._check(theta, "theta")
        v = self._check(theta_dot, "theta_dot")
        mass = pin.crba(self.model, self.data, q).copy()
        grav = pin.computeGeneralizedGravity(self.model, self.data, q).copy()
        coriolis = pin.nonLinearEffects(self.model, self.data, q, v) - grav
        return mass, coriolis, grav

    def forward_dynamics(self, theta: np.ndarray, theta_dot: np.ndarray, tau: np.ndarray
                         ) -> np.ndarray:
        """theta_ddot by ABA, no friction."""
        return pin.aba(self.model, self.data, self._check(theta, "theta"),
                       self._check(theta_dot, "theta_dot"), self._check(tau, "tau")).copy()

    def inverse_dynamics(self, theta: np.ndarray, theta_dot: np.ndarray,
                         theta_ddot: np.ndarray) -> np.ndarray:
        """Joint torques tau by RNEA, no friction."""
        return pin.rnea(self.model, self.data, self._check(theta, "theta"),
                        self._check(theta_dot, "theta_dot"),
                        self._check(theta_ddot, "theta_ddot")).copy()

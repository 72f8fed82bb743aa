"""The Delta as a Pinocchio tree plus loop closures, reduced to its three actuated joints.

Recipe (docs/pinocchio-notes.md, "reduced dynamics"): with the closure residual
phi(q) = x1(q) - x2(q) in R^9 and its Jacobian [J_a | J_p] split into actuated and passive
columns, admissible velocities are v = S theta_dot with S = [I; -J_p^-1 J_a], admissible
accelerations v_dot = S theta_ddot + s0 with s0 = [0; -J_p^-1 gamma], gamma the closure
drift (J_dot v). Projecting the tree's equations onto S gives

    M(theta) = S^T M_tree S,  G(theta) = S^T g_tree(q),
    C(theta, theta_dot) theta_dot = S^T rnea(q, S theta_dot, s0) - G(theta).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import (
    AssemblyError,
    ModelError,
    NonFiniteError,
    ParameterError,
    SingularConfigurationError,
)
from .convention import IDENTITY, JointConvention
from .kinematics import SINGULARITY_CONDITION_BOUND, DeltaGeometry, _check_theta
from .parameters import DeltaParameters
from .urdf_extensions import UrdfExtensions, read_text, read_urdf_extensions
from .urdf_writer import urdf_text

#: Newton on the closure residual stops below this norm [m].
CLOSURE_TOLERANCE = 1.0e-14
#: A solved assembly must put the platform within this distance of the closed-form FK [m].
BRANCH_TOLERANCE = 1.0e-9
_MAX_NEWTON = 30
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class DeltaState:
    """The full tree state of the closed chain at given actuated angles and rates.

    Attributes:
        theta, theta_dot: actuated angles [rad] and rates [rad/s].
        q, v: configuration and velocity of the whole Pinocchio tree (model order).
        platform_position: p, platform centre [m].
        platform_velocity: p_dot [m/s].
        closure_residual: norm of the loop-closure residual at q [m].

    """

    theta: np.ndarray
    theta_dot: np.ndarray
    q: np.ndarray
    v: np.ndarray
    platform_position: np.ndarray
    platform_velocity: np.ndarray
    closure_residual: float


@dataclass(frozen=True)
class _Closure:
    name: str
    frame1: int
    frame2: int


class DeltaModel:
    """Exact reduced dynamics of a closed-chain Delta from a URDF with loop closures.

    Build with :meth:`from_urdf` (any URDF whose loops are spherical ``loop_joint``
    elements and whose actuators carry transmissions) or :meth:`from_parameters`; a
    robot file's model (:func:`delta_pin.load_robot`) also carries the robot's own joint
    convention.

    Attributes:
        joint_convention: how the robot's own joint angles map to the model's
            (:class:`~delta_pin.robot.convention.JointConvention`): applied wherever the
            robot's angles enter or leave (logs read by the validator and identification,
            joint paths from its files, logs and bags written). The identity unless the
            robot declares one.

    """

    #: The model's own convention unless a robot file sets its own.
    joint_convention: JointConvention = IDENTITY

    def __init__(self, text: str, *, source: str = "<text>",
                 parameters: DeltaParameters | None = None,
                 known_inertia: float | np.ndarray | None = None,
                 mass_model: str = "urdf") -> None:
        ext = read_urdf_extensions(text)
        self.urdf_text = text  # the description it was built from (visuals, for one)
        self.source = source
        self.mass_model = mass_model
        self.parameters = parameters
        self.extensions: UrdfExtensions = ext
        try:
            model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as exc:
            raise ModelError("URDF", f"Pinocchio could not parse it ({exc})") from exc
        # Joint 0, the universe, passes: Pinocchio reports it as a revolute, nq = nv = 1.
        for jid in range(model.njoints):
            if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
                raise ModelError(f'<joint name="{model.names[jid]}">',
                                 f"has nq = {model.joints[jid].nq} and nv = "
                                 f"{model.joints[jid].nv}; only joints with nq = nv = 1 are "
                                 "supported (revolute or prismatic with limits, not "
                                 "continuous, floating or planar)")
        self.actuated_names = tuple(a.joint for a in ext.actuators)
        if len(self.actuated_names) != 3:
            raise ModelError("URDF", f"declares {len(self.actuated_names)} transmissions, "
                                     "a Delta has 3")
        act = []
        for spec in ext.actuators:
            if not model.existJointName(spec.joint):
                raise ModelError(f'<transmission> joint "{spec.joint}"',
                                 "is not a movable joint of the tree")
            jid = model.getJointId(spec.joint)
            act.append(model.joints[jid].idx_v)
            model.armature[model.joints[jid].idx_v] = spec.armature
        self.idx_act = np.array(act)
        self.idx_pas = np.array([i for i in range(model.nv) if i not in act])

        closures = []
        for c in ext.closures:
            f1 = self._add_point_frame(model, c.name + "_1", c.link1, c.xyz1, c.rpy1)
            f2 = self._add_point_frame(model, c.name + "_2", c.link2, c.xyz2, c.rpy2)
            closures.append(_Closure(c.name, f1, f2))
        self.closures = tuple(closures)
        if 3 * len(closures) != len(self.idx_pas):
            raise ModelError("URDF", f"{len(closures)} spherical closures give "
                                     f"{3 * len(closures)} equations for {len(self.idx_pas)} "
                                     "passive joints; the passive block must be square")
        platform_links = {c.link2 for c in ext.closures}
        if len(platform_links) != 1:
            raise ModelError("<loop_joint> link2", f"names {sorted(platform_links)}; all "
                                                   "closures must end on one platform link")
        self.platform_link = platform_links.pop()
        self.platform_frame = model.getFrameId(self.platform_link, pin.BODY)
        self.model = model
        self.data = model.createData()

        # Legacy constraint models for pin.constraintDynamics (docs/pinocchio-notes.md).
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        for c in self.closures:
            fr1, fr2 = model.frames[c.frame1], model.frames[c.frame2]
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, fr1.parentJoint,
                                          fr1.placement, fr2.parentJoint, fr2.placement,
                                          pin.ReferenceFrame.LOCAL)
            cm.name = c.name
            self.constraint_models.append(cm)
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        self.constraint_data_tree = model.createData()
        pin.initConstraintDynamics(model, self.constraint_data_tree, self.constraint_models,
                                   self.constraint_datas)
        self.proximal_settings = pin.ProximalSettings(1e-14, 0.0, 1)

        self.geometry = self._extract_geometry()
        self._q_ref = self._cold_solve(np.zeros(3), pin.neutral(model))
        self._q_last = self._q_ref.copy()
        self._theta_last = np.zeros(3)
        if known_inertia is None:
            known_inertia = self._paper_known_inertia()
        ki = np.asarray(known_inertia, dtype=float)
        if ki.ndim < 2 and ki.size in (1, 3):
            ki = np.diag(np.broadcast_to(ki, (3,)))
        if ki.shape != (3, 3) or np.any(np.diag(ki) <= 0) or np.any(ki != np.diag(np.diag(ki))):
            raise ParameterError("known_inertia", known_inertia,
                                 "a positive scalar, 3 values or a (3, 3) diagonal matrix")
        self._known_inertia = ki

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, path: str | Path, **kwargs: object) -> DeltaModel:
        """Load any Delta URDF whose closures are spherical ``<loop_joint>`` elements."""
        path = Path(path)
        if not path.is_file():
            raise ModelError(str(path), "no such URDF file")
        return cls(read_text(path), source=str(path), **kwargs)  # type: ignore[arg-type]

    @classmethod
    def from_parameters(cls, params: DeltaParameters | None = None,
                        mass_model: str = "distributed") -> DeltaModel:
        """Build the ``distributed`` or ``lumped`` model (docs/conventions.md) of ``params``."""
        params = params or DeltaParameters()
        return cls(urdf_text(params, mass_model), source=f"generated:{mass_model}",
                   parameters=params, known_inertia=params.known_inertia,
                   mass_model=mass_model)

    @staticmethod
    def _add_point_frame(model: pin.Model, name: str, link: str, xyz: tuple[float, ...],
                         rpy: tuple[float, ...]) -> int:
        # read_urdf_extensions has refused a link the URDF does not declare, and Pinocchio
        # makes a BODY frame of every declared link (or refuses a second tree itself).
        parent = model.getFrameId(link, pin.BODY)
        body = model.frames[parent]
        local = pin.SE3(pin.rpy.rpyToMatrix(np.array(rpy)), np.array(xyz))
        return model.addFrame(pin.Frame(name, body.parentJoint, parent, body.placement * local,
                                        pin.FrameType.OP_FRAME))

    def _extract_geometry(self) -> DeltaGeometry:
        """Read f, e, L_a, L_b and the arm azimuths off the tree at q = 0."""
        model, data = self.model, self.data
        q0 = pin.neutral(model)
        pin.framesForwardKinematics(model, data, q0)
        radii, angles, la, lb, e = [], [], [], [], []
        for k, name in enumerate(self.actuated_names):
            jid = model.getJointId(name)
            shoulder = data.oMi[jid].translation
            elbow_children = [j for j in range(model.njoints) if model.parents[j] == jid]
            if not elbow_children:
                raise ModelError(f'<joint name="{name}">', "has no child joint (no elbow)")
            elbow = data.oMi[elbow_children[0]].translation
            closure = self.closures[k]
            tip = data.oMf[closure.frame1].translation
            plat = model.frames[closure.frame2].placement.translation
            radii.append(math.hypot(shoulder[0], shoulder[1]))
            angles.append(math.atan2(shoulder[1], shoulder[0]) % (2 * math.pi))
            la.append(float(np.linalg.norm(elbow - shoulder)))
            lb.append(float(np.linalg.norm(tip - elbow)))
            e.append(float(np.linalg.norm(plat)))
            radial = shoulder / max(np.linalg.norm(shoulder), 1e-300)
            off_radial = np.linalg.norm(elbow - shoulder - la[-1] * radial)
            if abs(shoulder[2]) > 1e-12 or off_radial > 1e-9:
                raise ModelError(f'<joint name="{name}">',
                                 "at zero the upper arm must be horizontal and radial "
                                 "(docs/conventions.md)")
        for label, values in (("base radius", radii), ("L_a", la), ("L_b", lb), ("e", e)):
            if max(values) - min(values) > 1e-9 * max(values):
                raise ModelError("URDF", f"arms differ in {label}: {values}")
        return DeltaGeometry(float(np.mean(radii)), float(np.mean(e)), float(np.mean(la)),
                             float(np.mean(lb)), tuple(angles))  # type: ignore[arg-type]

    def _paper_known_inertia(self) -> float:
        """I of Eq. (3) read off the URDF the way the paper builds it (Section 2).

        I = rotor + upper arm (with elbow) about the motor axis + 2/3 of the lower arm's
        mass at L_a: the paper's k_m^2 I_m + L_a^2 (m_a/3 + m_e + 2/3 m_b).
        """
        model = self.model
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))  # fills each joint's S
        values = []
        for name in self.actuated_names:
            jid = model.getJointId(name)
            s = np.asarray(data.joints[jid].S).ravel()  # motion subspace, (linear, angular)
            if s.shape != (6,) or np.any(s[:3] != 0.0):
                raise ModelError(f'<joint name="{name}">', f"actuated joint type "
                                 f"{model.joints[jid].shortname()} is not a revolute joint")
            # The link's inertia about the joint axis: S^T Y S, Y its spatial inertia.
            about_axis = s @ model.inertias[jid].matrix() @ s
            lower = sum(model.inertias[j].mass for j in model.subtrees[jid] if j != jid)
            values.append(model.armature[model.joints[jid].idx_v] + about_axis
                          + 2.0 / 3.0 * lower * self.geometry.upper_arm_length**2)
        return float(np.mean(values))

    # -- closure kinematics ---------------------------------------------------------------
    def _closure_residual(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self._residual_from_data()

    def _residual_from_data(self) -> np.ndarray:
        of = self.data.oMf
        return np.concatenate([of[c.frame1].translation - of[c.frame2].translation
                               for c in self.closures])

    def _closure_jacobian(self, q: np.ndarray) -> np.ndarray:
        """The closure Jacobian d phi / dv, (9, nv), world frame; refreshes the placements."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return np.vstack([
            pin.getFrameJacobian(model, data, c.frame1, _LWA)[:3]
            - pin.getFrameJacobian(model, data, c.frame2, _LWA)[:3] for c in self.closures])

    def _closure_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The closure drift gamma = J_dot v (closure acceleration at zero joint acceleration)."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        return np.concatenate([
            pin.getFrameClassicalAcceleration(model, data, c.frame1, _LWA).linear
            - pin.getFrameClassicalAcceleration(model, data, c.frame2, _LWA).linear
            for c in self.closures])

    def _passive_block(self, theta: np.ndarray, jac: np.ndarray) -> np.ndarray:
        jp = jac[:, self.idx_pas]
        cond = np.linalg.cond(jp)
        within = cond < SINGULARITY_CONDITION_BOUND  # pragma: no mutate (boundary: measure 0)
        if not within:
            raise SingularConfigurationError(theta, cond, SINGULARITY_CONDITION_BOUND,
                                             "parallel (passive closure block)")
        return jp

    def _newton(self, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
        q = q.copy()
        q[self.idx_act] = theta
        for _ in range(_MAX_NEWTON):
            jac = self._closure_jacobian(q)
            r = self._residual_from_data()
            if np.linalg.norm(r) < CLOSURE_TOLERANCE:
                return q
            step = np.linalg.solve(self._passive_block(theta, jac), r)
            if not np.all(np.isfinite(step)):
                break
            q[self.idx_pas] -= step
        r = self._closure_residual(q)
        if np.linalg.norm(r) < 1e3 * CLOSURE_TOLERANCE:
            return q
        raise AssemblyError(theta, f"Newton on the closure residual stalled at "
                                   f"{np.linalg.norm(r):.3g} m")

    def _cold_solve(self, theta: np.ndarray, q_guess: np.ndarray) -> np.ndarray:
        """Assemble from far away: pull each loop's two points onto the closed-form targets."""
        model, data = self.model, self.data
        p = self.geometry.forward_kinematics(theta)
        pin.framesForwardKinematics(model, data, q_guess)
        rot = data.oMf[self.platform_frame].rotation
        base = data.oMf[self.platform_frame].translation
        goals = [(c, p + rot @ (data.oMf[c.frame2].translation - base)) for c in self.closures]
        q = q_guess.copy()
        q[self.idx_act] = theta
        for _ in range(_MAX_NEWTON):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            r, rows = [], []
            for c, t in goals:
                for f in (c.frame1, c.frame2):
                    r.append(data.oMf[f].translation - t)
                    rows.append(pin.getFrameJacobian(model, data, f, _LWA)[:3, self.idx_pas])
            r_all = np.concatenate(r)
            if np.linalg.norm(r_all) < 1e-12:
                break
            q[self.idx_pas] -= np.linalg.lstsq(np.vstack(rows), r_all)[0]  # numpy 2's cutoff
        return self._checked_branch(theta, self._newton(theta, q))

    def _checked_branch(self, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        p = self.data.oMf[self.platform_frame].translation
        p_ref = self.geometry.forward_kinematics(theta)
        if np.linalg.norm(p - p_ref) > BRANCH_TOLERANCE:
            raise AssemblyError(theta, f"solution left the assembly branch (platform at {p}, "
                                       f"closed form {p_ref})")
        return q

    # -- public kinematics ------------------------------------------------------------------
    def solve_configuration(self, theta: np.ndarray) -> np.ndarray:
        """Tree configuration q that closes every loop at actuated angles ``theta``.

        Newton on the closure residual, warm-started from the last solution when it is
        near, else pulled from the reference assembly onto the closed-form targets; the
        result is checked to stay on the assembly branch.
        """
        theta = _check_theta(theta)
        if np.max(np.abs(theta - self._theta_last)) < 0.05:
            try:
                q = self._checked_branch(theta, self._newton(theta, self._q_last))
            except AssemblyError:
                q = self._cold_solve(theta, self._q_ref)
        else:
            q = self._cold_solve(theta, self._q_ref)
        self._q_last, self._theta_last = q, theta.copy()
        return q

    def velocity_map(self, theta: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
        """S (nv, 3) with v = S theta_dot, at the assembled configuration of ``theta``."""
        theta = _check_theta(theta)
        q = self.solve_configuration(theta) if q is None else q
        return self._velocity_map(theta, self._closure_jacobian(q))[0]

    def _velocity_map(self, theta: np.ndarray, jac: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
        """S from the closure Jacobian, and the passive block J_p it used."""
        jp = self._passive_block(theta, jac)
        s = np.zeros((self.model.nv, 3))
        s[self.idx_act] = np.eye(3)
        s[self.idx_pas] = -np.linalg.solve(jp, jac[:, self.idx_act])
        return s, jp

    def _platform_rows(self) -> np.ndarray:
        return pin.getFrameJacobian(self.model, self.data, self.platform_frame, _LWA)[:3]

    def full_state(self, theta: np.ndarray, theta_dot: np.ndarray | None = None) -> DeltaState:
        """The whole tree's state (passive joints, platform) for drawing and simulation."""
        theta = _check_theta(theta)
        theta_dot = np.zeros(3) if theta_dot is None else _check_theta(theta_dot)
        q = self.solve_configuration(theta)
        s = self._velocity_map(theta, self._closure_jacobian(q))[0]
        v = s @ theta_dot
        p = self.data.oMf[self.platform_frame].translation.copy()
        p_dot = self._platform_rows() @ v
        residual = float(np.linalg.norm(self._closure_residual(q)))
        return DeltaState(theta.copy(), theta_dot.copy(), q, v, p, p_dot, residual)

    def forward_kinematics(self, theta: np.ndarray) -> np.ndarray:
        """Platform centre p [m] for actuated angles ``theta`` [rad], through the tree."""
        q = self.solve_configuration(theta)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.platform_frame].translation.copy()

    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        """Actuated angles [rad] for platform centre ``p`` [m] (closed form, same branch).

        Raises:
            UnreachableError: naming the point and the arm that cannot reach it.

        """
        return self.geometry.inverse_kinematics(p)

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """J (3, 3) with p_dot = J theta_dot [m/rad], from the tree and its closures.

        Raises:
            SingularConfigurationError: near a parallel singularity (condition number of
                the passive block) or a serial one (L_a / smallest singular value of J),
                past ``SINGULARITY_CONDITION_BOUND``.

        """
        theta = _check_theta(theta)
        s = self.velocity_map(theta)
        jac = self._platform_rows() @ s
        # Scale-free: a platform moving L_a per radian is the regular case; a vanishing
        # singular value of J is a serial singularity (all three may vanish together).
        smallest = float(np.linalg.svdvals(jac)[-1])
        cond = self.geometry.upper_arm_length / max(smallest, 1e-300)
        within = cond < SINGULARITY_CONDITION_BOUND  # pragma: no mutate (boundary: measure 0)
        if not within:
            raise SingularConfigurationError(theta, cond, SINGULARITY_CONDITION_BOUND, "serial")
        return jac

    @property
    def known_inertia(self) -> np.ndarray:
        """I of Eq. (3), the diagonal inertia the virtual sensor knows, (3, 3) [kg m^2]."""
        return self._known_inertia.copy()

    @functools.cached_property
    def tree_regular(self) -> bool:
        """True when the tree's mass matrix is positive definite (at the home assembly).

        ``constraintDynamics`` factorises it, so a tree with massless links (the paper's
        lumped model: point masses at the elbows, massless rods) cannot be integrated or
        evaluated by it, although its reduced M(theta) is fine. Computed once: the tree does
        not change after the model is built, and every plant asks, once a run.
        """
        q = self.full_state(np.zeros(3)).q
        mass = pin.crba(self.model, self.data, q)
        eig = np.linalg.eigvalsh(0.5 * (mass + mass.T))
        return bool(eig[0] > 1e-12 * max(eig[-1], 1e-300))

    # -- dynamics -----------------------------------------------------------------------------
    def dynamics(self, theta: np.ndarray, theta_dot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reduced M(theta) (3, 3), C(theta, theta_dot) theta_dot (3,) and G(theta) (3,).

        Eq. (1) without friction: M theta_ddot + C theta_dot + G = tau.
        """
        theta = _check_theta(theta)
        theta_dot = _check_theta(theta_dot)
        model, data = self.model, self.data
        q = self.solve_configuration(theta)
        s, jp = self._velocity_map(theta, self._closure_jacobian(q))
        v = s @ theta_dot
        a0 = np.zeros(model.nv)
        a0[self.idx_pas] = -np.linalg.solve(jp, self._closure_drift(q, v))
        m_tree = pin.crba(model, data, q)
        mass = s.T @ m_tree @ s
        grav = s.T @ pin.computeGeneralizedGravity(model, data, q)
        coriolis = s.T @ pin.rnea(model, data, q, v, a0) - grav
        for label, value in (("M", mass), ("C theta_dot", coriolis), ("G", grav)):
            if not np.all(np.isfinite(value)):
                raise NonFiniteError(label, f"theta={theta}, theta_dot={theta_dot}")
        return mass, coriolis, grav

    def forward_dynamics(self, theta: np.ndarray, theta_dot: np.ndarray, tau: np.ndarray
                         ) -> np.ndarray:
        """theta_ddot from Eq. (1) with no friction: M^-1 (tau - C theta_dot - G)."""
        tau = _check_theta(tau)
        mass, coriolis, grav = self.dynamics(theta, theta_dot)
        return np.linalg.solve(mass, tau - coriolis - grav)

    def mass_matrix(self, theta: np.ndarray) -> np.ndarray:
        """The reduced M(theta) (3, 3) [kg m^2]."""
        return self.dynamics(theta, np.zeros(3))[0]

    def gravity(self, theta: np.ndarray) -> np.ndarray:
        """The reduced G(theta) (3,) [N m]."""
        return self.dynamics(theta, np.zeros(3))[2]

    def coriolis_matrix(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        """The Coriolis matrix C(theta, theta_dot) (3, 3) [N m s/rad], Christoffel's.

        C theta_dot is the Coriolis and centrifugal torque of :meth:`dynamics`, and
        M_dot - 2 C is skew-symmetric. The reduced system is Lagrangian in theta, so its
        Coriolis torque c(w) is a quadratic form whose Christoffel symbols are symmetric in
        their first two indices: C e_j is that form's polarisation,
        (c(theta_dot + e_j) - c(theta_dot - e_j)) / 4, exact for a quadratic.
        """
        theta_dot = _check_theta(theta_dot)
        return coriolis_by_polarisation(lambda w: self.dynamics(theta, w)[1], theta_dot)

    def inverse_dynamics(self, theta: np.ndarray, theta_dot: np.ndarray,
                         theta_ddot: np.ndarray) -> np.ndarray:
        """Joint torques tau from Eq. (1) with no friction: M theta_ddot + C theta_dot + G."""
        theta_ddot = _check_theta(theta_ddot)
        mass, coriolis, grav = self.dynamics(theta, theta_dot)
        return mass @ theta_ddot + coriolis + grav

    def potential_energy(self, theta: np.ndarray) -> float:
        """Gravitational potential energy of the assembled chain [J]."""
        q = self.solve_configuration(theta)
        # Its own data: what solve_configuration leaves in self.data is no input to rely on.
        return float(pin.computePotentialEnergy(self.model, self.model.createData(), q))

    def kinetic_energy(self, theta: np.ndarray, theta_dot: np.ndarray) -> float:
        """Kinetic energy of the assembled chain moving at ``theta_dot`` [J]."""
        state = self.full_state(theta, theta_dot)
        return float(pin.computeKineticEnergy(self.model, self.data, state.q, state.v))

    def constraint_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Tree accelerations from ``pin.constraintDynamics`` with the closures (no friction).

        ``tau`` holds the three actuated torques; the passive joints are unactuated.

        Raises:
            NonFiniteError: when the tree's mass matrix is singular (the lumped model).

        """
        tau_tree = np.zeros(self.model.nv)
        tau_tree[self.idx_act] = tau
        ddq = pin.constraintDynamics(self.model, self.constraint_data_tree, q, v, tau_tree,
                                     self.constraint_models, self.constraint_datas,
                                     self.proximal_settings)
        if not np.all(np.isfinite(ddq)):
            raise NonFiniteError(
                "pin.constraintDynamics accelerations",
                "a tree whose mass matrix is singular (massless passive bodies, as in the "
                "lumped model) has no tree-level constrained dynamics; use dynamics()")
        return ddq

    def __repr__(self) -> str:
        return f"DeltaModel(source={self.source!r}, mass_model={self.mass_model!r})"


def tree_is_regular(model: DeltaModel) -> bool:
    """Whether ``model``'s tree mass matrix is positive definite (``DeltaModel.tree_regular``)."""
    return model.tree_regular


def require_regular_tree(model: DeltaModel) -> None:
    """Raise a clear error for a plant model whose tree mass matrix is singular.

    Raises:
        ModelError: naming the model and what to use instead.

    """
    if not tree_is_regular(model):
        raise ModelError(f"plant model {model.source!r} ({model.mass_model} masses)",
                         "its tree mass matrix is singular (massless links), so "
                         "constraintDynamics cannot run it as a plant; use the distributed "
                         "mass model as the plant (the lumped one can be a controller's model)")


def coriolis_by_polarisation(coriolis, theta_dot: np.ndarray) -> np.ndarray:
    """C(theta_dot) from c(w) = C(w) w, a quadratic form in w: its polarisation.

    Column j is (c(theta_dot + e_j) - c(theta_dot - e_j)) / 4 [N m s/rad].
    """
    eye = np.eye(len(theta_dot))
    return np.column_stack([(coriolis(theta_dot + e) - coriolis(theta_dot - e)) / 4.0
                            for e in eye])

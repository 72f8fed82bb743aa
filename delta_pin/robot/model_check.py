"""Model checks: the Pinocchio Delta against independent formulas and physical identities.

Each check is a named quantity with the bound it must meet. ``required`` checks make
``delta-pin model-check`` exit non-zero when they fail; ``reported`` ones (the distributed
against the lumped model) are real model differences, shown but not required to vanish.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import DeltaPinError, ParameterError
from .codourey import CodoureyModel
from .kinematics import DeltaGeometry
from .model import DeltaModel
from .parameters import DeltaParameters

# Named tolerances: each bounds the quantity in its name.
LUMPED_VS_CLOSED_FORM_REL = 1e-12  # (a) relative difference of M, C theta_dot, G
REDUCED_VS_CONSTRAINT_DYNAMICS_REL = 1e-10  # (b) relative difference of theta_ddot
CLOSURE_RESIDUAL_M = 1e-12  # closure residual at solved assemblies [m]
IK_FK_ROUND_TRIP_RAD = 1e-12  # |IK(FK(theta)) - theta| [rad]
TREE_FK_AGREEMENT_M = 1e-12  # yourdfpy against Pinocchio link origins [m]
SYMMETRY_REL = 1e-14  # |M - M^T| / |M|
ROUND_TRIP_DYNAMICS_REL = 1e-12  # |ID(FD(tau)) - tau| / |tau|
JACOBIAN_CLOSED_FORM_REL = 1e-10  # Pinocchio J against the closed-form J
#: Pinocchio's loop-constrained ABA is proximal (mu = 1e-6, 10 iterations): it agrees with
#: constraintDynamics to a few 1e-9 relative on this tree, bounded here with margin.
LCABA_VS_CONSTRAINT_DYNAMICS_REL = 1e-7
KINETIC_ENERGY_REL = 1e-12
#: M positive definite and well conditioned: bound on lambda_max / lambda_min.
MASS_MATRIX_CONDITION = 1e8
#: Finite-difference checks with central differences of step FD_STEP: truncation error
#: O(h^2) ~ 1e-10 and round-off eps/h ~ 1e-10 relative, bounded with margin by FD_REL.
FD_STEP = 1e-6
FD_REL = 1e-6


@dataclass(frozen=True)
class CheckResult:
    """One check: the worst value over the samples and the bound it is held to."""

    name: str
    description: str
    value: float
    bound: float | None
    required: bool

    @property
    def passed(self) -> bool:
        """True when the check is only reported, or its value is within the bound."""
        return (not self.required) or (math.isfinite(self.value) and self.value <= self.bound)


@dataclass(frozen=True)
class ModelCheckReport:
    """All checks over ``samples`` seeded random reachable states."""

    samples: int
    seed: int
    checks: tuple[CheckResult, ...]
    parameters: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """True when every required check passed."""
        return all(c.passed for c in self.checks)

    def failures(self) -> list[CheckResult]:
        """The required checks that failed."""
        return [c for c in self.checks if not c.passed]

    def to_dict(self) -> dict:
        """A JSON-ready dictionary."""
        return {"samples": self.samples, "seed": self.seed, "passed": self.passed,
                "parameters": self.parameters,
                "checks": [dict(asdict(c), passed=c.passed) for c in self.checks]}

    def to_markdown(self) -> str:
        """The checks as a Markdown table."""
        lines = [f"Model checks over {self.samples} random reachable states (seed {self.seed})",
                 "", "| check | worst value | bound | status |", "|---|---|---|---|"]
        for c in self.checks:
            bound = f"{c.bound:.1e}" if c.bound is not None else "reported"
            status = ("pass" if c.passed else "FAIL") if c.required else "info"
            lines.append(f"| {c.description} | {c.value:.3e} | {bound} | {status} |")
        return "\n".join(lines) + "\n"


def random_states(geometry: DeltaGeometry, n: int, rng: np.random.Generator,
                  rate_scale: float = 2.0) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``n`` reachable (theta, theta_dot, tau) triples, platform drawn in a working volume.

    Platform positions are drawn uniformly in a cylinder (radius 0.15 m, z from -0.50 to
    -0.30 m for Table II, scaled with L_b) and kept when they are reachable and away from
    singularities (closed-form conditioning below 1e4); rates are normal with standard
    deviation ``rate_scale`` [rad/s], torques normal with 0.5 N m.
    """
    scale = geometry.lower_arm_length / 0.435
    out = []
    while len(out) < n:
        r = 0.15 * scale * math.sqrt(rng.uniform())
        phi = rng.uniform(0, 2 * math.pi)
        z = rng.uniform(-0.50, -0.30) * scale
        p = np.array([r * math.cos(phi), r * math.sin(phi), z])
        try:
            theta = geometry.inverse_kinematics(p)
            jac = geometry.jacobian(theta, p)
        except DeltaPinError:
            continue
        if np.linalg.cond(jac) > 1e4:
            continue
        out.append((theta, rng.normal(0.0, rate_scale, 3), rng.normal(0.0, 0.5, 3)))
    return out


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


def _christoffel_coriolis(model: DeltaModel, theta: np.ndarray, theta_dot: np.ndarray,
                          h: float) -> tuple[np.ndarray, np.ndarray]:
    """C theta_dot and M_dot from Christoffel symbols of finite-differenced M."""
    dm = []
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        dm.append((model.dynamics(theta + step, theta_dot)[0]
                   - model.dynamics(theta - step, theta_dot)[0]) / (2 * h))
    dm = np.array(dm)  # dm[k, i, j] = dM_ij / dtheta_k
    # Gamma_ijk = 1/2 (dM_ij/dk + dM_ik/dj - dM_jk/di); c_i = sum_jk Gamma_ijk w_j w_k.
    gamma = 0.5 * (np.einsum("kij->ijk", dm) + np.einsum("jik->ijk", dm)
                   - np.einsum("ijk->ijk", dm))
    c = np.einsum("ijk,j,k->i", gamma, theta_dot, theta_dot)
    m_dot = np.einsum("kij,k->ij", dm, theta_dot)
    return c, m_dot


def _yourdfpy_agreement(text: str, model: DeltaModel, q: np.ndarray) -> float:
    import io

    import yourdfpy

    robot = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_scene_graph=True)
    cfg = {}
    for name in robot.actuated_joint_names:
        jid = model.model.getJointId(name)
        cfg[name] = q[model.model.joints[jid].idx_q]
    robot.update_cfg(cfg)
    pin.framesForwardKinematics(model.model, model.data, q)
    worst = 0.0
    base = model.model.getFrameId(robot.base_link, pin.BODY)
    o_base = model.data.oMf[base]
    for link in robot.link_map:
        t = robot.get_transform(frame_to=link, frame_from=robot.base_link)
        fid = model.model.getFrameId(link, pin.BODY)
        rel = o_base.actInv(model.data.oMf[fid])
        worst = max(worst, float(np.max(np.abs(t[:3, 3] - rel.translation))),
                    float(np.max(np.abs(t[:3, :3] - rel.rotation))))
    return worst


class LoopConstrainedAba:
    """``pin.lcaba`` (Pinocchio's loop-constrained ABA) on a model's tree and closures."""

    def __init__(self, model: DeltaModel) -> None:
        self.model = model
        self.data = model.model.createData()
        self.datas = pin.StdVec_RigidConstraintData()
        for cm in model.constraint_models:
            self.datas.append(cm.createData())
        pin.computeJointMinimalOrdering(model.model, self.data, model.constraint_models)
        self.prox = pin.ProximalSettings(1e-12, 1e-6, 10)

    def __call__(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        tau_tree = np.zeros(self.model.model.nv)
        tau_tree[self.model.idx_act] = tau
        return pin.lcaba(self.model.model, self.data, q, v, tau_tree,
                         self.model.constraint_models, self.datas, self.prox)


def run_model_check(n: int = 1000, seed: int = 0, params: DeltaParameters | None = None
                    ) -> ModelCheckReport:
    """Run every check over ``n`` seeded random states of the Table II robot (or ``params``).

    Raises:
        ParameterError: for ``n`` < 1 or a negative ``seed``.

    """
    from .urdf_writer import urdf_text

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError("n", n, "an integer >= 1 (the number of random states)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError("seed", seed, "an integer >= 0")

    params = params or DeltaParameters()
    rng = np.random.default_rng(seed)
    dist = DeltaModel.from_parameters(params, "distributed")
    lump = DeltaModel.from_parameters(params, "lumped")
    closed = CodoureyModel(params)
    states = random_states(dist.geometry, n, rng)
    worst: dict[str, float] = {}

    def note(key: str, value: float) -> None:
        worst[key] = max(worst.get(key, 0.0), float(value))

    h = FD_STEP
    lcaba = LoopConstrainedAba(dist)
    for k, (theta, w, tau) in enumerate(states):
        ml, cl, gl = lump.dynamics(theta, w)
        mc, cc, gc = closed.dynamics(theta, w)
        note("a_M", _rel(ml, mc))
        note("a_C", _rel(cl, cc))
        note("a_G", _rel(gl, gc))
        md, cd, gd = dist.dynamics(theta, w)
        note("c_M", _rel(md, ml))
        note("c_C", _rel(cd, cl))
        note("c_G", _rel(gd, gl))
        note("c_G_abs", np.max(np.abs(gd - gl)))
        state = dist.full_state(theta, w)
        ddq = dist.constraint_dynamics(state.q, state.v, tau)
        note("b", _rel(dist.forward_dynamics(theta, w, tau), ddq[dist.idx_act]))
        note("lcaba", _rel(lcaba(state.q, state.v, tau), ddq))
        note("closure", state.closure_residual)
        note("ik_fk", np.max(np.abs(dist.inverse_kinematics(dist.forward_kinematics(theta))
                                    - theta)))
        for model, label in ((dist, "dist"), (lump, "lump")):
            m, c, g = (md, cd, gd) if model is dist else (ml, cl, gl)
            note(f"sym_{label}", _rel(m, m.T))
            eig = np.linalg.eigvalsh(m)
            note(f"pd_{label}", eig[-1] / eig[0] if eig[0] > 0 else math.inf)
            acc = model.forward_dynamics(theta, w, tau)
            note(f"idfd_{label}", _rel(model.inverse_dynamics(theta, w, acc), tau))
            ke = model.kinetic_energy(theta, w)
            note(f"ke_{label}", abs(0.5 * w @ m @ w - ke) / ke)
            if k < max(50, n // 10):  # finite-difference checks on a subset: 6-12 extra solves each
                c_fd, m_dot = _christoffel_coriolis(model, theta, w, h)
                note(f"christoffel_{label}", _rel(c, c_fd))
                note(f"skew_{label}", abs(w @ m_dot @ w - 2 * w @ c) / abs(w @ m_dot @ w + 1e-300)
                     if abs(w @ m_dot @ w) > 1e-9 else abs(w @ m_dot @ w - 2 * w @ c))
                du = np.array([(model.potential_energy(theta + h * e)
                                - model.potential_energy(theta - h * e)) / (2 * h)
                               for e in np.eye(3)])
                note(f"grad_{label}", _rel(g, du))
        jac = dist.jacobian(theta)
        note("j_closed", _rel(jac, dist.geometry.jacobian(theta)))
        if k < max(50, n // 10):
            jac_fd = np.column_stack([(dist.forward_kinematics(theta + h * e)
                                       - dist.forward_kinematics(theta - h * e)) / (2 * h)
                                      for e in np.eye(3)])
            note("j_fd", _rel(jac, jac_fd))
        if k < 20:
            note("yourdfpy", _yourdfpy_agreement(urdf_text(params, "distributed"), dist,
                                                 state.q))

    def req(key: str, description: str, bound: float) -> CheckResult:
        return CheckResult(key, description, worst[key], bound, True)

    def info(key: str, description: str) -> CheckResult:
        return CheckResult(key, description, worst[key], None, False)

    checks = [
        req("a_M", "(a) lumped URDF vs closed-form model: M, relative",
            LUMPED_VS_CLOSED_FORM_REL),
        req("a_C", "(a) lumped URDF vs closed-form model: C theta_dot, relative",
            LUMPED_VS_CLOSED_FORM_REL),
        req("a_G", "(a) lumped URDF vs closed-form model: G, relative",
            LUMPED_VS_CLOSED_FORM_REL),
        req("b", "(b) reduced dynamics vs pin.constraintDynamics: theta_ddot, relative",
            REDUCED_VS_CONSTRAINT_DYNAMICS_REL),
        req("lcaba", "pin.lcaba (loop-constrained ABA, proximal) vs pin.constraintDynamics: "
                     "tree accelerations, relative", LCABA_VS_CONSTRAINT_DYNAMICS_REL),
        info("c_M", "(c) distributed vs lumped model: M, relative (model error)"),
        info("c_C", "(c) distributed vs lumped model: C theta_dot, relative (model error)"),
        info("c_G", "(c) distributed vs lumped model: G, relative (model error)"),
        info("c_G_abs", "(c) distributed vs lumped model: G, absolute [N m] (model error)"),
        req("closure", "closure residual at solved assemblies [m]", CLOSURE_RESIDUAL_M),
        req("ik_fk", "IK(FK(theta)) - theta [rad]", IK_FK_ROUND_TRIP_RAD),
        req("yourdfpy", "yourdfpy vs Pinocchio tree forward kinematics [m, -]",
            TREE_FK_AGREEMENT_M),
        req("j_closed", "Pinocchio J vs closed-form J, relative", JACOBIAN_CLOSED_FORM_REL),
        req("j_fd", "J vs finite differences of FK, relative", FD_REL),
    ]
    for label, name in (("dist", "distributed"), ("lump", "lumped")):
        checks += [
            req(f"sym_{label}", f"{name}: M symmetric, |M - M^T| / |M|", SYMMETRY_REL),
            req(f"pd_{label}", f"{name}: M positive definite, condition number (inf if not)",
                MASS_MATRIX_CONDITION),
            req(f"idfd_{label}", f"{name}: inverse(forward(tau)) - tau, relative",
                ROUND_TRIP_DYNAMICS_REL),
            req(f"ke_{label}", f"{name}: 1/2 w^T M w vs tree kinetic energy, relative",
                KINETIC_ENERGY_REL),
            req(f"christoffel_{label}",
                f"{name}: C theta_dot vs Christoffel symbols of FD M, relative", FD_REL),
            req(f"skew_{label}", f"{name}: w^T (M_dot - 2C) w, relative (skew symmetry)",
                FD_REL),
            req(f"grad_{label}", f"{name}: G vs FD gradient of potential energy, relative",
                FD_REL),
        ]
    return ModelCheckReport(len(states), seed, tuple(checks), params.as_dict())


def write_model_check(report: ModelCheckReport, out: str | Path) -> list[Path]:
    """Write ``model_check.json`` and ``model_check.md`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "model_check.json", out / "model_check.md"]
    paths[0].write_text(json.dumps(report.to_dict(), indent=2) + "\n")
    paths[1].write_text(report.to_markdown())
    return paths

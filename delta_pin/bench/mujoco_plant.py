"""MuJoCo as a plant behind the same ``advance()`` interface as the exact plant.

The state is handed over in Pinocchio's joint order and mapped to MuJoCo's by joint name,
so the simulator's loop, controllers and metrics are shared. The friction law enters
through a compiled ``mjcb_passive`` callback (:mod:`.mujoco_friction`) at every evaluation
of MuJoCo's dynamics, so a control period's steps run in one ``mj_step`` call; or, with
``friction_in="python"`` (or when no C compiler is at hand, which is said), as
``qfrc_applied`` from the joint rates before each step. With a set-up whose viscous term is
MuJoCo's joint damping (``MujocoSetup.viscous``), the MJCF carries g6 and the callback (or
Python) the rest of the law. MuJoCo's closures are soft, so the residual this plant reports
is MuJoCo's closure violation, not round-off.

``engine_seconds`` adds up the time inside ``mj_step`` alone, without the Python around it
(the state hand-over, the callback's installation, the closure gap): the bare engine call.
"""

from __future__ import annotations

import time

import numpy as np

from ..exceptions import ModelError, NonFiniteError, ParameterError
from ..robot.model import DeltaModel
from ..robot.parameters import DeltaParameters, FrictionParameters
from ..simulation.plant import PeriodOutcome, sharp_rates
from .mjcf import DEFAULT_SETUP, MujocoSetup, mjcf_text
from .mujoco_friction import CompiledFriction, library_error, load_library

#: Where the friction law is evaluated: each way, and what it means.
FRICTION_PATHS = {
    "compiled": "the compiled mjcb_passive callback, at every evaluation of the dynamics",
    "python": "qfrc_applied from Python before each step, held over the step",
}


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise ModelError("mujoco", "is not installed: pip install 'delta-pin[bench]'") from exc
    return mujoco


class MujocoPlant:
    """The Delta in MuJoCo, stepped at ``timestep`` [s].

    Args:
        model: the Pinocchio model whose joint order the states use.
        friction: joint friction, applied as generalised forces.
        params: the parameters the MJCF is generated from (``model.parameters``).
        timestep: MuJoCo's step [s]; a control period must be a whole number of them.
        friction_in: ``compiled`` (the default; Python when the callback cannot be built,
            which is said on stderr and in :meth:`integration_info`) or ``python``
            (``FRICTION_PATHS``).
        setup: the MJCF's closures and placeholder masses (:class:`MujocoSetup`; the
            default keeps MuJoCo's soft closures, ``EXPERT_SETUP`` is stiff).

    """

    def __init__(self, model: DeltaModel, friction: FrictionParameters | None = None,
                 params: DeltaParameters | None = None, timestep: float = 1e-3,
                 friction_in: str = "compiled", setup: MujocoSetup = DEFAULT_SETUP) -> None:
        if friction_in not in FRICTION_PATHS:
            raise ParameterError("friction_in", friction_in, f"one of {tuple(FRICTION_PATHS)}")
        mujoco = _mujoco()
        self._mj = mujoco
        self.model = model
        self.friction = friction or FrictionParameters()
        self.timestep = timestep
        params = params or model.parameters or DeltaParameters()
        self.setup = setup
        self.mj_model = mujoco.MjModel.from_xml_string(
            mjcf_text(params, timestep, setup, self.friction))
        # What the passive callback (or Python) applies: the whole law, or all but the
        # viscous term when the MJCF has it as joint damping.
        self._law = (self.friction.without_viscous() if setup.viscous == "damping"
                     else self.friction)
        self.engine_seconds = 0.0
        self.mj_data = mujoco.MjData(self.mj_model)
        pm = model.model
        self._q_map = np.empty(pm.nq, dtype=int)  # pinocchio q index -> mujoco qpos index
        self._v_map = np.empty(pm.nv, dtype=int)
        for j in range(1, pm.njoints):
            name = pm.names[j]
            jid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ModelError(f"MJCF joint {name!r}", "missing")
            self._q_map[pm.joints[j].idx_q] = self.mj_model.jnt_qposadr[jid]
            self._v_map[pm.joints[j].idx_v] = self.mj_model.jnt_dofadr[jid]
        self._act_dofs = self._v_map[model.idx_act]
        site = mujoco.mjtObj.mjOBJ_SITE
        self._tips = np.array([mujoco.mj_name2id(self.mj_model, site, f"tip_{i}")
                               for i in (1, 2, 3)])
        self._balls = np.array([mujoco.mj_name2id(self.mj_model, site, f"ball_{i}")
                                for i in (1, 2, 3)])
        self._platform = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, "platform")
        self._sharp = sharp_rates(self.friction)
        self._last_q: np.ndarray | None = None
        self.refined_steps = 0
        lib = load_library() if friction_in == "compiled" else None
        self._compiled = (None if lib is None else
                          CompiledFriction(lib, self.mj_model, self._act_dofs, self._law))
        self.friction_in = "compiled" if self._compiled is not None else "python"
        self._friction_note = (FRICTION_PATHS[self.friction_in] if friction_in == self.friction_in
                               else f"{FRICTION_PATHS['python']} (the compiled callback is "
                                    f"unavailable: {library_error()})")

    def integration_info(self) -> dict:
        """How this plant integrates, for the run's record (the settings' steps are unused)."""
        return {"scheme": "mujoco", "timestep": self.timestep,
                "integrator": self._mj.mjtIntegrator(self.mj_model.opt.integrator).name,
                "friction": self._friction_note, "closure": self.setup.closure,
                "placeholder_mass": (None if self.setup.bodies == "merged"
                                     else self.setup.placeholder_mass),
                "viscous": self.setup.viscous, "bodies": self.setup.bodies}

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the MuJoCo state at Pinocchio's (q, v)."""
        d = self.mj_data
        d.qpos[self._q_map] = q
        d.qvel[self._v_map] = v
        d.qfrc_applied[:] = 0.0  # advance() then writes only the motors' entries
        self._mj.mj_forward(self.mj_model, d)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's state in Pinocchio's order."""
        return self.mj_data.qpos[self._q_map], self.mj_data.qvel[self._v_map]  # copies

    def closure_violation(self) -> float:
        """Norm of the three ball-joint gaps at the current state [m]."""
        x = self.mj_data.site_xpos
        return float(np.linalg.norm(x[self._tips] - x[self._balls]))

    def advance(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                substeps: int = 1, refine: int = 1, band: float = 3.0) -> PeriodOutcome:
        """One control period of MuJoCo steps with ``tau`` held.

        ``substeps`` and the friction refinement belong to the exact plant; MuJoCo steps at
        its own timestep, which must divide the period.
        """
        mj, d = self._mj, self.mj_data
        if self._last_q is None or not np.array_equal(self._last_q, q):
            self.set_state(q, v)  # the first period, or a state from elsewhere
        steps = int(round(period / self.timestep))
        if steps < 1 or abs(steps * self.timestep - period) > 1e-12:
            raise ModelError("MuJoCo timestep", f"{self.timestep} s does not divide the control "
                                                f"period {period} s")
        d.ctrl[:] = tau
        clock, inside = time.perf_counter, 0.0
        if self._compiled is not None:
            self._compiled.install()
            start = clock()
            mj.mj_step(self.mj_model, d)
            inside += clock() - start
            a_start = d.qacc[self._v_map]  # a copy (fancy index), before the other steps
            if steps > 1:
                start = clock()
                mj.mj_step(self.mj_model, d, nstep=steps - 1)
                inside += clock() - start
        else:
            a_start = None
            for _ in range(steps):
                d.qfrc_applied[self._act_dofs] = -self._law.torque(d.qvel[self._act_dofs])
                start = clock()
                mj.mj_step(self.mj_model, d)
                inside += clock() - start
                if a_start is None:
                    a_start = d.qacc[self._v_map].copy()
        self.engine_seconds += inside
        q1, v1 = self.state()
        if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(v1))):
            raise NonFiniteError("MuJoCo state", f"theta={q1[self.model.idx_act]}")
        self._last_q = q1.copy()
        return PeriodOutcome(q1, v1, a_start, self.closure_violation(), float("nan"),
                             d.xpos[self._platform].copy())

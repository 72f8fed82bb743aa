"""Drake as a plant behind the same ``advance()`` interface as the exact plant and MuJoCo.

Drake's MultibodyPlant refuses URDF ``<loop_joint>`` elements, so the plant is built from
the same URDF text with them removed and the closures added programmatically as ball
constraints (``MultibodyPlant.AddBallConstraint``) between the same two points, which
Drake enforces in discrete mode with its SAP solver. The transmissions' rotor inertia and
gear ratio are Drake's own URDF extensions, so the reflected inertia is the same. States
are handed over in Pinocchio's joint order, mapped by joint name.

The friction law, as a Drake user would put it (``FRICTION_PATHS``): by default inside the
diagram, the viscous term as the motors' joint damping (which SAP treats implicitly) and the
rest as a system that reads the plant's state and feeds its applied generalised forces, so
that a control period is one ``AdvanceTo``; or from Python before each step, held over it.
Step targets are counted, k dt from the origin, never accumulated in floats.

``engine_seconds`` adds up the time inside ``AdvanceTo`` alone: the bare engine call.
"""

from __future__ import annotations

import re
import time

import numpy as np

from ..exceptions import ModelError, NonFiniteError, ParameterError
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from ..simulation.outcome import PeriodOutcome

#: Where the friction law is evaluated, each way and what it means.
FRICTION_PATHS = {
    "diagram": "inside the diagram: the viscous term as the motors' joint damping (implicit "
               "in SAP), the rest a system feeding the applied generalised forces at each "
               "step; one AdvanceTo a period",
    "python": "applied generalised forces from Python before each step, held over the step",
}


def _pydrake():
    try:
        import pydrake.multibody.parsing as parsing
        import pydrake.multibody.plant as mbp
        import pydrake.systems.analysis as analysis
        import pydrake.systems.framework as framework
    except ImportError as exc:
        raise ModelError("drake", "is not installed: pip install 'delta-pin[drake]'") from exc
    return mbp, parsing, framework, analysis


def drake_urdf(text: str) -> str:
    """The URDF without its ``<loop_joint>`` elements (Drake refuses them)."""
    return re.sub(r"\s*<loop_joint\b.*?</loop_joint>", "", text, flags=re.S)


def _friction_system(framework, nx: int, nq: int, nv: int, act: np.ndarray,
                     law: FrictionParameters):
    """A Drake system: the plant's state (nx) in, ``-law(w)`` on the dofs ``act`` out (nv)."""

    class Friction(framework.LeafSystem):
        def __init__(self) -> None:
            super().__init__()
            self._state = self.DeclareVectorInputPort("state", nx)
            self.DeclareVectorOutputPort("generalized_force", nv, self._calc)

        def _calc(self, context, output) -> None:
            x = self._state.Eval(context)
            force = np.zeros(nv)
            force[act] = -law.torque(x[nq + act])
            output.SetFromVector(force)

    return Friction()


class DrakePlant:
    """The Delta in Drake: a discrete MultibodyPlant (SAP) at ``timestep`` [s].

    Args:
        model: the Pinocchio model whose URDF, closures and joint order are used.
        friction: joint friction (Table I's when None).
        timestep: Drake's discrete step [s]; a control period must be a whole number of them.
        friction_in: where the friction law is evaluated (``FRICTION_PATHS``).

    """

    def __init__(self, model: DeltaModel, friction: FrictionParameters | None = None,
                 timestep: float = 1e-3, friction_in: str = "diagram") -> None:
        if friction_in not in FRICTION_PATHS:
            raise ParameterError("friction_in", friction_in, f"one of {tuple(FRICTION_PATHS)}")
        mbp, parsing, framework, analysis = _pydrake()
        self.model = model
        self.friction = friction or FrictionParameters()
        self.timestep = float(timestep)
        self.friction_in = friction_in
        self.engine_seconds = 0.0
        builder = framework.DiagramBuilder()
        plant = builder.AddSystem(mbp.MultibodyPlant(time_step=self.timestep))
        plant.set_discrete_contact_approximation(mbp.DiscreteContactApproximation.kSap)
        parsing.Parser(plant).AddModelsFromString(drake_urdf(model.urdf_text), "urdf")
        tree = model.model
        plant.WeldFrames(plant.world_frame(),
                         plant.GetFrameByName(_root_link(model.urdf_text)))
        for c in model.extensions.closures:
            plant.AddBallConstraint(plant.GetBodyByName(c.link1), np.array(c.xyz1),
                                    plant.GetBodyByName(c.link2), np.array(c.xyz2))
        in_diagram = friction_in == "diagram"
        if in_diagram:  # the viscous term as joint damping, SAP's implicit one
            for name, g6 in zip(model.actuated_names, self.friction.gamma6, strict=True):
                plant.GetMutableJointByName(name).set_default_damping(float(g6))
        plant.Finalize()
        self.plant = plant
        self._q_map = np.empty(tree.nq, dtype=int)  # pinocchio index -> drake index
        self._v_map = np.empty(tree.nv, dtype=int)
        for j in range(1, tree.njoints):
            joint = plant.GetJointByName(tree.names[j])
            self._q_map[tree.joints[j].idx_q] = joint.position_start()
            self._v_map[tree.joints[j].idx_v] = joint.velocity_start()
        self._act = self._v_map[model.idx_act]
        if in_diagram:
            system = builder.AddSystem(_friction_system(
                framework, plant.num_multibody_states(), plant.num_positions(),
                plant.num_velocities(), self._act, self.friction.without_viscous()))
            builder.Connect(plant.get_state_output_port(), system.get_input_port(0))
            builder.Connect(system.get_output_port(0),
                            plant.get_applied_generalized_force_input_port())
        self.diagram = builder.Build()
        self.simulator = analysis.Simulator(self.diagram)
        self.context = plant.GetMyMutableContextFromRoot(self.simulator.get_mutable_context())
        # Drake numbers its actuators in the order of the URDF's transmissions.
        order = [plant.get_joint_actuator(i).joint().name()
                 for i in plant.GetJointActuatorIndices()]
        self._u_order = np.array([list(model.actuated_names).index(n) for n in order])
        self._points = [(plant.GetBodyByName(c.link1).body_frame(), np.array(c.xyz1),
                         plant.GetBodyByName(c.link2).body_frame(), np.array(c.xyz2))
                        for c in model.extensions.closures]
        self._platform = plant.GetBodyByName(model.platform_link)
        self._actuation = plant.get_actuation_input_port()
        self._applied = plant.get_applied_generalized_force_input_port()
        self._last_q: np.ndarray | None = None
        self.refined_steps = 0

    def integration_info(self) -> dict:
        """How this plant integrates, for the run's record."""
        return {"scheme": "drake", "timestep": self.timestep, "solver": "SAP",
                "closures": "MultibodyPlant.AddBallConstraint",
                "friction": FRICTION_PATHS[self.friction_in]}

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put Drake's state at Pinocchio's (q, v)."""
        x = np.empty(self.plant.num_positions() + self.plant.num_velocities())
        nq = self.plant.num_positions()
        x[self._q_map] = q
        x[nq + self._v_map] = v
        self.plant.SetPositionsAndVelocities(self.context, x)
        self.simulator.Initialize()
        # Step targets are origin + k dt with k counted, never a time accumulated in floats:
        # AdvanceTo(t + dt) on an accumulated t lands just short of a step now and then and
        # Drake then takes no update there (1 call in about 4000 at 0.25 ms).
        self._origin = self.simulator.get_context().get_time()
        self._taken = 0

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Drake's state in Pinocchio's order."""
        x = self.plant.GetPositionsAndVelocities(self.context)
        nq = self.plant.num_positions()
        return x[self._q_map].copy(), x[nq + self._v_map].copy()

    def closure_violation(self) -> float:
        """Norm of the three ball constraints' gaps at the current state [m]."""
        world = self.plant.world_frame()
        gaps = [self.plant.CalcPointsPositions(self.context, fa, pa, world)[:, 0]
                - self.plant.CalcPointsPositions(self.context, fb, pb, world)[:, 0]
                for fa, pa, fb, pb in self._points]
        return float(np.linalg.norm(np.concatenate(gaps)))

    def advance(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                substeps: int = 1, refine: int = 1, band: float = 3.0) -> PeriodOutcome:
        """One control period of Drake steps with ``tau`` held.

        ``substeps`` and the friction refinement belong to the exact plant. With the
        friction in the diagram the period is one ``AdvanceTo``, and the acceleration at its
        start is the period's mean, (v1 - v0) / period; from Python, the first step's.
        """
        if self._last_q is None or not np.array_equal(self._last_q, q):
            self.set_state(q, v)
        steps = int(round(period / self.timestep))
        if steps < 1 or abs(steps * self.timestep - period) > 1e-12:
            raise ModelError("Drake timestep", f"{self.timestep} s does not divide the control "
                                               f"period {period} s")
        plant, ctx, sim = self.plant, self.context, self.simulator
        self._actuation.FixValue(ctx, np.asarray(tau, dtype=float)[self._u_order])
        nv = plant.num_velocities()
        clock, inside = time.perf_counter, 0.0
        a_start = None
        if self.friction_in == "diagram":
            v0 = plant.GetVelocities(ctx)
            self._taken += steps
            start = clock()
            sim.AdvanceTo(self._origin + self._taken * self.timestep)
            inside = clock() - start
            a_start = ((plant.GetVelocities(ctx) - v0) / period)[self._v_map]
        for _ in range(steps if self.friction_in == "python" else 0):
            v0 = plant.GetVelocities(ctx)
            generalized = np.zeros(nv)
            generalized[self._act] = -self.friction.torque(v0[self._act])
            self._applied.FixValue(ctx, generalized)
            self._taken += 1
            start = clock()
            sim.AdvanceTo(self._origin + self._taken * self.timestep)
            inside += clock() - start
            if a_start is None:
                a_start = ((plant.GetVelocities(ctx) - v0) / self.timestep)[self._v_map]
        self.engine_seconds += inside
        q1, v1 = self.state()
        if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(v1))):
            raise NonFiniteError("Drake state", f"theta={q1[self.model.idx_act]}")
        self._last_q = q1.copy()
        platform = plant.EvalBodyPoseInWorld(ctx, self._platform).translation().copy()
        return PeriodOutcome(q1, v1, a_start, self.closure_violation(), float("nan"), platform)


def _root_link(text: str) -> str:
    """The URDF's root link: the one no joint has as its child."""
    links = re.findall(r'<link name="([^"]+)"', text)
    children = set(re.findall(r'<child link="([^"]+)"', text))
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise ModelError("URDF", f"has {len(roots)} root links ({roots}); expected one")
    return roots[0]

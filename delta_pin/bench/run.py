"""``delta-pin bench``: every speed figure, measured side by side in one process.

Each figure is the median of several interleaved repetitions, with its spread
(max - min), so that ratios hold on a noisy machine.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import date
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..console import Progress, note
from ..controllers import ComputedTorqueController, VirtualSensorController
from ..kernel import ReducedTerms, kernel_status
from ..robot.model import DeltaModel
from ..robot.model_check import LoopConstrainedAba, random_states
from ..robot.parameters import FrictionParameters
from ..simulation.native import NativePlant
from ..simulation.plants import make_plant
from ..simulation.settings import SimulationSettings
from ..simulation.simulator import simulate
from ..trajectories import Circle, joint_reference
from .crosscheck import cross_check
from .mujoco_plant import MujocoPlant


def _median_spread(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "spread": max(values) - min(values),
            "repetitions": len(values)}


def per_call(fn, args_list, repeat: int) -> float:
    """Mean seconds per call of ``fn`` over ``repeat`` passes through ``args_list``."""
    start = time.perf_counter()
    for _ in range(repeat):
        for args in args_list:
            fn(*args)
    return (time.perf_counter() - start) / (repeat * len(args_list))


class TimedPlant:
    """A plant whose ``advance`` and ``advance_multirate`` calls are timed.

    The rest is passed through. It measures the plant alone inside a closed-loop run, the
    call as the simulator makes it: the MuJoCo figure includes its Python glue (state
    mapping, closure gaps; the friction is in its compiled callback), ours the ctypes call.
    """

    def __init__(self, plant: object) -> None:
        self.plant = plant
        self.seconds = 0.0
        self.calls = 0

    def __getattr__(self, name: str):
        if name == "plant":  # not set yet (a copy being made): no recursion
            raise AttributeError(name)
        attr = getattr(self.plant, name)
        if name not in ("advance", "advance_multirate"):
            return attr

        def timed(*args, **kwargs):
            start = time.perf_counter()
            out = attr(*args, **kwargs)
            self.seconds += time.perf_counter() - start
            self.calls += 1
            return out

        return timed

    @property
    def per_call(self) -> float:
        """Mean seconds per period."""
        return self.seconds / max(self.calls, 1)


def mj_step_cost(plant, n: int = 2000, block: int = 50) -> float:
    """Seconds per bare ``mujoco.mj_step`` of a :class:`MujocoPlant`, its glue left out.

    Its compiled friction callback is included where it runs.

    From the plant's current state with its last torques held, restarted there every
    ``block`` steps (50 ms; much longer, the robot falls away from the run's states). Only
    the steps are timed.
    """
    mj, model, data = plant._mj, plant.mj_model, plant.mj_data
    qpos, qvel, start_time = data.qpos.copy(), data.qvel.copy(), data.time
    total = 0.0
    for _ in range(max(1, n // block)):
        data.qpos[:], data.qvel[:], data.time = qpos, qvel, start_time
        mj.mj_forward(model, data)
        start = time.perf_counter()
        for _ in range(block):
            mj.mj_step(model, data)
        total += time.perf_counter() - start
    return total / (max(1, n // block) * block)


# The child's own peak: Linux's ru_maxrss survives execve, so a child of a large process
# (the bench, with MuJoCo and Drake loaded) would report its parent's size; VmHWM belongs to
# the address space, which exec replaces. ru_maxrss where there is no /proc.
_MEMORY_SCRIPT = """
import resource
from delta_pin import DeltaModel
from delta_pin.controllers import VirtualSensorController
from delta_pin.simulation.simulator import simulate
m = DeltaModel.from_parameters()
simulate(m, VirtualSensorController(m.known_inertia))
try:
    with open("/proc/self/status") as status:
        print(next(int(line.split()[1]) for line in status if line.startswith("VmHWM:")))
except OSError:
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_memory_of_one_run_mb() -> float:
    """Peak resident memory of a fresh process that runs the 5 s paper scenario [MB]."""
    mem = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT], capture_output=True, text=True,
                         check=True)
    return int(mem.stdout.split()[-1]) / 1024.0


#: Every figure a bench round measures, in the order the JSON lists them.
ROW_KEYS = (
    "constraint_dynamics_s", "plant_eval_s", "constraint_dynamics_cpp_s", "plant_eval_cpp_s",
    "multirate_node_cpp_s", "multirate_node_cd_cpp_s", "multirate_assembly_cpp_s",
    "multirate_fine_pass_16_cpp_s", "plant_period_ours_s", "plant_period_ours_kernel_s",
    "plant_period_mujoco_s", "mj_step_s", "dynamics_s", "reduced_terms_s", "paper_run_ours_s",
    "paper_run_ct_s", "paper_run_ours_rk4_s", "paper_run_mujoco_1ms_s",
    "paper_run_mujoco_05ms_s", "paper_run_chain_s", "paper_run_python_loop_s",
    "paper_run_compiled_loop_s", "paper_run_compiled_multistep_s", "user_dynamics_s",
    "user_mass_matrix_s", "user_gravity_s", "user_coriolis_matrix_s", "lcaba_s")

#: The realistic sensor and actuator chain (studies/realistic.toml) the bench's chain run
#: adds to the paper's scenario, its noise kept.
REALISTIC_CHAIN = {"encoder_counts": 13_107_200, "measurement_delay": 1, "torque_limit": 20.0,
                   "actuator_bandwidth": 300.0}


@dataclass
class _Bench:
    """What every round measures on, made once, and what the rounds collect."""

    mujoco: bool
    model: DeltaModel = field(default_factory=DeltaModel.from_parameters)
    friction: FrictionParameters = field(default_factory=FrictionParameters)
    settings: SimulationSettings = field(default_factory=SimulationSettings)
    rows: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in ROW_KEYS})
    violations: dict[str, float] = field(default_factory=dict)
    counts: dict[str, dict] = field(default_factory=dict)

    def __post_init__(self) -> None:
        model = self.model
        self.states = random_states(model.geometry, 20, np.random.default_rng(0))
        self.full_states = [model.full_state(t, w) for t, w, _ in self.states]
        self.native = (NativePlant(model, self.friction) if kernel_status() == "available"
                       else None)
        tau_tree = np.zeros(model.model.nv)
        self.raw = [(model.model, model.constraint_data_tree, s.q, s.v, tau_tree,
                     model.constraint_models, model.constraint_datas, model.proximal_settings)
                    for s in self.full_states]
        self.plant_args = [(s.q, s.v, tau) for s, (_, _, tau) in zip(
            self.full_states, self.states, strict=True)]
        self.lcaba = LoopConstrainedAba(model)
        self.warm = [(self.states[0][0] + 1e-3 * k, self.states[0][1]) for k in range(20)]
        self.ref = joint_reference(Circle(), model.geometry, self.settings.times())
        self.loose = dataclasses.replace(self.settings, closure_bound=0.1)
        self.rk4 = dataclasses.replace(self.settings, scheme="rk4")
        self.chain = dataclasses.replace(self.settings, **REALISTIC_CHAIN)
        # The same run in the two loops (issue 29's figures), and the compiled multistep.
        self.loops = {"paper_run_python_loop_s": dataclasses.replace(self.settings,
                                                                     loop="python"),
                      "paper_run_compiled_loop_s": dataclasses.replace(self.settings,
                                                                       loop="native"),
                      "paper_run_compiled_multistep_s": dataclasses.replace(
                          self.settings, loop="native", scheme="multistep")}

    def time_evaluations(self) -> None:
        """One plant evaluation against raw constraintDynamics, from Python and in C++."""
        rows = self.rows
        rows["constraint_dynamics_s"].append(per_call(pin.constraintDynamics, self.raw, 200))
        # Pinocchio's own loop-constrained ABA on the same states and torques.
        rows["lcaba_s"].append(per_call(self.lcaba, self.plant_args, 200))
        native = self.native
        if native is None:
            return
        rows["plant_eval_s"].append(per_call(native.acceleration, self.plant_args, 200))
        s0, (_, _, tau0) = self.full_states[0], self.states[0]
        raw_cpp, plant_cpp = native.time_in_cpp(s0.q, s0.v, tau0)
        rows["constraint_dynamics_cpp_s"].append(raw_cpp)
        rows["plant_eval_cpp_s"].append(plant_cpp)
        parts = native.time_multirate_parts(s0.q, s0.v, tau0)
        rows["multirate_node_cpp_s"].append(parts["node_s"])
        rows["multirate_node_cd_cpp_s"].append(parts["node_by_constraint_dynamics_s"])
        rows["multirate_assembly_cpp_s"].append(parts["assembly_s"])
        rows["multirate_fine_pass_16_cpp_s"].append(parts["fine_pass_16_steps_s"])

    def time_model_calls(self) -> None:
        """DeltaModel.dynamics() from Python, and the kernel's reduced terms."""
        self.rows["dynamics_s"].append(per_call(self.model.dynamics, self.warm, 3))
        if self.native is None:
            return
        self.rows["reduced_terms_s"].append(per_call(ReducedTerms(self.model), self.warm, 30))
        # What a user's own controller calls: DeltaModel's methods served by the kernel
        # (ControllerContext.model_dynamics), along a path of nearby states.
        terms, warm = ReducedTerms(self.model), self.warm
        at = [(t,) for t, _ in warm]
        for key, fn, args in (("user_dynamics_s", terms.dynamics, warm),
                              ("user_mass_matrix_s", terms.mass_matrix, at),
                              ("user_gravity_s", terms.gravity, at),
                              ("user_coriolis_matrix_s", terms.coriolis_matrix, warm)):
            self.rows[key].append(per_call(fn, args, 30))

    def _plant(self, timestep: float | None, settings: SimulationSettings):
        """MuJoCo's plant at ``timestep``, or ours (made here so its work can be counted)."""
        if timestep is not None:
            return MujocoPlant(self.model, self.friction, timestep=timestep)
        return make_plant(self.model, self.friction, settings.backend)[0]

    def time_paper_runs(self) -> None:
        """The 5 s paper scenario: computed torque, then ours and MuJoCo back to back."""
        model, friction, ref = self.model, self.friction, self.ref
        start = time.perf_counter()  # computed torque with the exact model, on our plant
        simulate(model, ComputedTorqueController(model, friction), ref, self.settings, friction)
        self.rows["paper_run_ct_s"].append(time.perf_counter() - start)
        # Ours and MuJoCo at 1 ms back to back, so that each round's pair sees the same host.
        for key, timestep, s in (("paper_run_ours_s", None, self.settings),
                                 ("paper_run_chain_s", None, self.chain),
                                 ("paper_run_mujoco_1ms_s", 1e-3, self.loose),
                                 ("paper_run_ours_rk4_s", None, self.rk4),
                                 ("paper_run_mujoco_05ms_s", 5e-4, self.loose)):
            if timestep is not None and not self.mujoco:
                continue
            plant = self._plant(timestep, s)
            start = time.perf_counter()
            r = simulate(model, VirtualSensorController(model.known_inertia), ref, s, friction,
                         plant=plant)
            self.rows[key].append(time.perf_counter() - start)
            self.violations[key] = float(np.max(r.closure_residual))
            if hasattr(plant, "evaluations"):
                self.counts[key] = {
                    "dynamics_evaluations_per_sample": plant.evaluations / r.n,
                    "fine_steps_per_sample": getattr(plant, "fine_steps", 0) / r.n}

    def time_loops(self) -> None:
        """The paper scenario in the Python loop and in the compiled one, back to back."""
        if self.native is None:
            return
        for key, settings in self.loops.items():
            start = time.perf_counter()
            simulate(self.model, VirtualSensorController(self.model.known_inertia), self.ref,
                     settings, self.friction)
            self.rows[key].append(time.perf_counter() - start)

    def time_plants_alone(self) -> None:
        """The plants alone inside the same closed loop, and MuJoCo's bare engine step."""
        for key, timestep in (("plant_period_ours_s", None), ("plant_period_mujoco_s", 1e-3)):
            if timestep is not None and not self.mujoco:
                continue
            timed = TimedPlant(self._plant(timestep, self.settings))
            simulate(self.model, VirtualSensorController(self.model.known_inertia), self.ref,
                     self.loose, self.friction, plant=timed)
            self.rows[key].append(timed.per_call)
            if hasattr(timed.plant, "kernel_seconds"):  # its share inside the C++ call
                self.rows["plant_period_ours_kernel_s"].append(timed.plant.kernel_seconds
                                                               / max(timed.calls, 1))
            if timestep is not None:
                self.rows["mj_step_s"].append(mj_step_cost(timed.plant))

    def summary(self, rounds: int) -> dict:
        """The figures' medians and spreads, and the ratios the history quotes."""
        rows = self.rows
        out: dict = {"date": date.today().isoformat(), "machine": platform.platform(),
                     "python": sys.version.split()[0], "pin": pin.__version__,
                     "kernel": kernel_status(), "rounds": rounds,
                     "figures": {k: _median_spread(v) for k, v in rows.items() if v}}
        med = {k: v["median"] for k, v in out["figures"].items()}
        duration = self.settings.duration
        # The floor Pinocchio's C++ sets: both timed inside the kernel, side by side.
        out["plant_eval_over_constraint_dynamics"] = (
            med["plant_eval_cpp_s"] / med["constraint_dynamics_cpp_s"]
            if "plant_eval_cpp_s" in med else None)
        # The same from Python: a ctypes call against a boost-python call.
        out["plant_eval_over_constraint_dynamics_from_python"] = (
            med["plant_eval_s"] / med["constraint_dynamics_s"] if "plant_eval_s" in med
            else None)
        out["dynamics_over_constraint_dynamics"] = (med["dynamics_s"]
                                                    / med["constraint_dynamics_s"])
        out["lcaba_over_constraint_dynamics"] = med["lcaba_s"] / med["constraint_dynamics_s"]
        if "multirate_node_cpp_s" in med:  # the multirate period's parts, in constraintDynamics
            for part in ("node", "node_cd", "assembly", "fine_pass_16"):
                out[f"multirate_{part}_over_constraint_dynamics"] = (
                    med[f"multirate_{part}_cpp_s"] / med["constraint_dynamics_cpp_s"])
        out["reduced_terms_over_dynamics"] = (med["reduced_terms_s"] / med["dynamics_s"]
                                              if "reduced_terms_s" in med else None)
        out["rtf_computed_torque"] = duration / med["paper_run_ct_s"]
        out["rtf_ours"] = duration / med["paper_run_ours_s"]
        out["rtf_ours_rk4"] = duration / med["paper_run_ours_rk4_s"]
        if rows["constraint_dynamics_cpp_s"]:  # the loop's cost in the host's own unit
            samples = round(duration / self.settings.sample_period)
            out["paper_sample_over_constraint_dynamics"] = statistics.median(
                run / samples / cd for run, cd in zip(rows["paper_run_ours_s"],
                                                      rows["constraint_dynamics_cpp_s"],
                                                      strict=True))
        # The chain's cost: each round's run under the realistic chain over its ideal twin,
        # back to back (the median of the rounds' ratios).
        out["chain_cost_ratio"] = statistics.median(
            c / o for c, o in zip(rows["paper_run_chain_s"], rows["paper_run_ours_s"],
                                  strict=True))
        if rows["paper_run_compiled_loop_s"]:  # issue 29's targets: >= 1.8x, >= 100x
            out["rtf_python_loop"] = duration / med["paper_run_python_loop_s"]
            out["rtf_compiled_loop"] = duration / med["paper_run_compiled_loop_s"]
            out["rtf_compiled_loop_multistep"] = duration / med["paper_run_compiled_multistep_s"]
            out["compiled_over_python_loop"] = statistics.median(
                p / c for p, c in zip(rows["paper_run_python_loop_s"],
                                      rows["paper_run_compiled_loop_s"], strict=True))
        out["closure_violation_ours_m"] = self.violations["paper_run_ours_s"]
        out["closure_violation_ours_rk4_m"] = self.violations["paper_run_ours_rk4_s"]
        out["work_per_sample"] = self.counts
        if self.mujoco:
            out.update(self._mujoco_summary(med, duration))
        return out

    def _mujoco_summary(self, med: dict, duration: float) -> dict:
        rows = self.rows
        out = {"rtf_mujoco": duration / med["paper_run_mujoco_1ms_s"],
               "rtf_mujoco_05ms": duration / med["paper_run_mujoco_05ms_s"],
               "closure_violation_mujoco_m": self.violations["paper_run_mujoco_1ms_s"]}
        # The median over rounds of each round's ratio (its two runs back to back), which a
        # host slowing down for a few seconds moves less than a ratio of medians.
        out["rtf_ours_over_mujoco"] = statistics.median(
            m / o for m, o in zip(rows["paper_run_mujoco_1ms_s"], rows["paper_run_ours_s"],
                                  strict=True))
        out["rtf_ours_over_mujoco_of_medians"] = (duration / med["paper_run_ours_s"]
                                                  / out["rtf_mujoco"])
        # The plants alone, per 1 ms period, and MuJoCo's engine step without its glue.
        out["plant_period_mujoco_over_ours"] = (med["plant_period_mujoco_s"]
                                                / med["plant_period_ours_s"])
        out["mj_step_over_plant_period_ours"] = med["mj_step_s"] / med["plant_period_ours_s"]
        out["cross_check"] = dataclasses.asdict(cross_check())
        return out


def run_bench(rounds: int = 5, full: bool = False, mujoco: bool = True) -> dict:
    """Measure everything; ``full`` adds a whole reproduce and the quick study (minutes).

    Each round runs every measurement once, interleaved, so that a host that slows down
    for a while moves every figure of a round alike.
    """
    if mujoco and importlib.util.find_spec("mujoco") is None:
        note("MuJoCo is not installed, so its figures are skipped (install it with "
             "pip install 'delta-pin[bench]')")
        mujoco = False
    bench = _Bench(mujoco)
    note(f"bench: {rounds} interleaved rounds of about 4 s each"
         f"{' with MuJoCo' if mujoco else ''}{'; then --full adds about a minute' if full else ''}")
    progress = Progress("bench rounds", rounds, unit="round", fractions=tuple(
        (k + 1) / rounds for k in range(rounds)))
    for _ in range(rounds):
        progress.advance()
        bench.time_evaluations()
        bench.time_model_calls()
        bench.time_paper_runs()
        bench.time_loops()
        bench.time_plants_alone()
    out = bench.summary(rounds)
    progress.close()
    out["peak_memory_one_run_mb"] = peak_memory_of_one_run_mb()
    if full:
        out.update(_full(rounds))
    return out


def _full(rounds: int) -> dict:
    import tempfile

    from ..study import load_config, run_study

    out = {}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "delta_pin", "reproduce", "--quiet", "--out",
                    tempfile.mkdtemp()], check=True, capture_output=True)
    out["reproduce_s"] = time.perf_counter() - start
    config = load_config(Path(__file__).resolve().parents[2] / "studies" / "quick.toml")
    for workers in (1, 2):
        start = time.perf_counter()
        run_study(config, tempfile.mkdtemp(), workers=workers, progress=False)
        out[f"quick_study_{workers}_workers_s"] = time.perf_counter() - start
    out["quick_study_speedup"] = out["quick_study_1_workers_s"] / out["quick_study_2_workers_s"]
    return out


#: How ``print_bench`` groups the figures: (group, [(key, label, unit, scale)]). Timings
#: are medians over the rounds of ``result["figures"]``; the rest are derived figures.
_TABLE: tuple[tuple[str, tuple[tuple[str, str, str, float], ...]], ...] = (
    ("One evaluation", (
        ("constraint_dynamics_s", "pin.constraintDynamics from Python", "us", 1e6),
        ("constraint_dynamics_cpp_s", "pin.constraintDynamics in C++", "us", 1e6),
        ("lcaba_s", "pin.lcaba (loop-constrained ABA) from Python", "us", 1e6),
        ("plant_eval_s", "our plant evaluation from Python", "us", 1e6),
        ("plant_eval_cpp_s", "our plant evaluation in C++", "us", 1e6),
        ("multirate_node_cpp_s", "multirate node (null space)", "us", 1e6),
        ("multirate_node_cd_cpp_s", "multirate node (constraintDynamics)", "us", 1e6),
        ("multirate_assembly_cpp_s", "assembly on the closures", "us", 1e6),
        ("multirate_fine_pass_16_cpp_s", "friction pass, 16 steps", "us", 1e6),
        ("dynamics_s", "DeltaModel.dynamics()", "us", 1e6),
        ("reduced_terms_s", "ReducedTerms (computed torque's model)", "us", 1e6),
        ("user_dynamics_s", "DeltaModel.dynamics() through the kernel", "us", 1e6),
        ("user_mass_matrix_s", "DeltaModel.mass_matrix()", "us", 1e6),
        ("user_gravity_s", "DeltaModel.gravity()", "us", 1e6),
        ("user_coriolis_matrix_s", "DeltaModel.coriolis_matrix()", "us", 1e6))),
    ("One 1 ms period inside the closed loop", (
        ("plant_period_ours_s", "our plant", "us", 1e6),
        ("plant_period_ours_kernel_s", "  of which inside the kernel", "us", 1e6),
        ("plant_period_mujoco_s", "MuJoCo's plant", "us", 1e6),
        ("mj_step_s", "MuJoCo's bare mj_step", "us", 1e6))),
    ("The 5 s paper scenario", (
        ("paper_run_ours_s", "ours, multirate", "s", 1.0),
        ("paper_run_ours_rk4_s", "ours, rk4", "s", 1.0),
        ("paper_run_ct_s", "ours, computed torque", "s", 1.0),
        ("paper_run_python_loop_s", "ours, the Python loop", "s", 1.0),
        ("paper_run_compiled_loop_s", "ours, the compiled loop", "s", 1.0),
        ("paper_run_compiled_multistep_s", "ours, the compiled loop, multistep", "s", 1.0),
        ("paper_run_mujoco_1ms_s", "MuJoCo at 1 ms", "s", 1.0),
        ("paper_run_mujoco_05ms_s", "MuJoCo at 0.5 ms", "s", 1.0))),
)
_DERIVED: tuple[tuple[str, tuple[tuple[str, str, str, float], ...]], ...] = (
    ("Ratios (side by side in this run)", (
        ("plant_eval_over_constraint_dynamics", "plant evaluation / constraintDynamics (C++)",
         "x", 1.0),
        ("plant_eval_over_constraint_dynamics_from_python",
         "plant evaluation / constraintDynamics (Python)", "x", 1.0),
        ("multirate_node_over_constraint_dynamics", "multirate node / constraintDynamics",
         "x", 1.0),
        ("multirate_node_cd_over_constraint_dynamics",
         "node by constraintDynamics / constraintDynamics", "x", 1.0),
        ("multirate_assembly_over_constraint_dynamics", "assembly / constraintDynamics",
         "x", 1.0),
        ("multirate_fine_pass_16_over_constraint_dynamics",
         "friction pass / constraintDynamics", "x", 1.0),
        ("dynamics_over_constraint_dynamics", "dynamics() / constraintDynamics", "x", 1.0),
        ("lcaba_over_constraint_dynamics", "pin.lcaba / constraintDynamics (Python)", "x",
         1.0),
        ("reduced_terms_over_dynamics", "ReducedTerms / dynamics()", "x", 1.0),
        ("plant_period_mujoco_over_ours", "MuJoCo's period / ours", "x", 1.0),
        ("mj_step_over_plant_period_ours", "mj_step / our period", "x", 1.0),
        ("paper_sample_over_constraint_dynamics",
         "a paper-scenario sample / constraintDynamics (C++)", "x", 1.0))),
    ("Real-time factors (simulated s per wall s)", (
        ("rtf_ours", "ours, multirate", "x", 1.0),
        ("rtf_ours_rk4", "ours, rk4", "x", 1.0),
        ("rtf_computed_torque", "ours, computed torque", "x", 1.0),
        ("rtf_python_loop", "the Python loop", "x", 1.0),
        ("rtf_compiled_loop", "the compiled loop", "x", 1.0),
        ("rtf_compiled_loop_multistep", "the compiled loop, multistep", "x", 1.0),
        ("compiled_over_python_loop", "compiled loop / Python loop (paired rounds)", "x",
         1.0),
        ("rtf_mujoco", "MuJoCo at 1 ms", "x", 1.0),
        ("rtf_mujoco_05ms", "MuJoCo at 0.5 ms", "x", 1.0),
        ("rtf_ours_over_mujoco", "ours / MuJoCo at 1 ms (median of paired rounds)", "x", 1.0),
        ("rtf_ours_over_mujoco_of_medians", "ours / MuJoCo at 1 ms (ratio of medians)", "x",
         1.0),
        ("chain_cost_ratio", "the realistic sensor and actuator chain / none", "x", 1.0))),
    ("Closure violation over the run", (
        ("closure_violation_ours_m", "ours, multirate", "m", 1.0),
        ("closure_violation_ours_rk4_m", "ours, rk4", "m", 1.0),
        ("closure_violation_mujoco_m", "MuJoCo at 1 ms", "m", 1.0))),
    ("Memory and whole jobs", (
        ("peak_memory_one_run_mb", "peak memory of one run", "MB", 1.0),
        ("reproduce_s", "delta-pin reproduce", "s", 1.0),
        ("quick_study_1_workers_s", "quick study, 1 worker", "s", 1.0),
        ("quick_study_2_workers_s", "quick study, 2 workers", "s", 1.0),
        ("quick_study_speedup", "quick study, 2 workers / 1", "x", 1.0))),
)


def _value_text(value: float, unit: str) -> str:
    if unit == "m":
        return f"{value:.2e} m"
    return f"{value:.3g} {unit}" if unit != "x" else f"{value:.3g}x"


def print_bench(result: dict) -> None:
    """The figures as a table on stdout, grouped, each with its unit."""
    print(f"measured {result['date']} on {result['machine']} (pin {result['pin']}, "
          f"kernel {result['kernel']}), median of {result['rounds']} interleaved rounds")
    figures = result["figures"]
    for title, rows in _TABLE:
        shown = [(k, label, unit, scale) for k, label, unit, scale in rows if k in figures]
        if not shown:
            continue
        print(f"\n{title}")
        for key, label, unit, scale in shown:
            fig = figures[key]
            print(f"  {label:<48} {fig['median'] * scale:>10.3g} {unit:<3} "
                  f"(spread {fig['spread'] * scale:.2g} {unit})")
    for title, rows in _DERIVED:
        shown = [(k, label, unit) for k, label, unit, _ in rows if result.get(k) is not None]
        if not shown:
            continue
        print(f"\n{title}")
        for key, label, unit in shown:
            print(f"  {label:<48} {_value_text(result[key], unit):>14}")
    if result.get("work_per_sample"):
        print("\nWork per 1 ms sample")
        for key, work in result["work_per_sample"].items():
            print(f"  {key:<48} {work['dynamics_evaluations_per_sample']:>6.2f} dynamics "
                  f"evaluations, {work['fine_steps_per_sample']:.1f} reduced RK4 steps")
    if "cross_check" in result:
        cc = result["cross_check"]
        print(f"\nOpen-loop replay, 1 s: MuJoCo ({cc['mujoco_timestep']} s) within "
              f"{cc['max_joint_difference_rad']:.3g} rad of the exact plant")


def write_json(result: dict, path: str | Path) -> Path:
    """Write the figures as JSON."""
    path = Path(path)
    path.write_text(json.dumps(result, indent=2) + "\n")
    return path

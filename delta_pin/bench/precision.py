"""Work-precision diagrams: each engine's cost against the accuracy it buys.

Numerical analysts compare integrators by the error each reaches per unit of work; here the
engines (ours, MuJoCo, Drake) are compared the same way, on two cases of the paper's robot:

``open_loop``
    one torque sequence (a gravity hold plus small sines) replayed for 1 s, every engine
    fed the same torques whatever it does with them, through :func:`replay`: one period
    call a sample and nothing of the closed loop (it moves every engine as the simulator
    does, to the bit, tested);
``moving_open_loop``
    the torques of the paper's PD on the circle (at the open loop's 2 ms period, no angle
    noise), replayed the same way from the same rest: the robot goes round the circle
    (a few tenths of a radian per joint) instead of barely leaving the friction band as it
    does under the first case's small sines, so an error is measured against a motion.
    Each open-loop point's error is also stated over the motion's amplitude, and the
    amplitude is in the references (``motion_rad``);
``closed_loop``
    the paper's PD on the circle for 5 s at 1 ms, without angle noise (noise would make
    every engine's friction band chatter differently, and the comparison one of noise),
    through the closed-loop simulator (ours in the compiled loop where it can be had, and
once more in the Python loop, the peers' loop, as a point of its own).

MuJoCo's points are its expert set-up's ladder (:data:`~.mjcf.EXPERT_SETUP`) and the
winners of a search over its settings (:mod:`.mujoco_search`), so that its best setting at
each accuracy is found rather than assumed; Drake's are SAP steps down to 0.05 ms, with the
friction inside its diagram.

The reference is ours at steps fine enough that halving them moves theta by less than
:data:`REFERENCE_TOL` (checked, and recorded). Every point is one engine at one setting:
its cost three ways, each per simulated second: the whole loop's wall time (the median of
interleaved rounds, in one process), the plant's period calls with their Python glue
(``period_call_s_per_sim_s``) and the bare engine call alone (``engine_cost_s_per_sim_s``:
``mj_step``, ``AdvanceTo``, our kernel's own clock); its largest |theta - theta_ref| over
the run, and its largest closure gap. The period calls' seconds come from
:data:`ENGINE_ROUNDS` more runs with a clock around them, so that the clock's own cost
stays out of the wall time; the bare engine's from the timed runs themselves (each plant's
own counter, two clock reads a call). Each clocked run follows the timed
run of the same setting in the same round, so that both see the same host (run after all
the timed rounds, the clocked ones once found a slower host and came out above the whole
loop's time). A setting at which an
engine goes unstable or stops is recorded as diverged, with no error.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import math
import time
from dataclasses import dataclass

import numpy as np

from ..console import note
from ..controllers.pd import PDController
from ..exceptions import DeltaPinError
from ..reports.figure import subplots
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from ..simulation.plants import make_plant, period_call
from ..simulation.settings import SimulationSettings
from ..simulation.simulator import simulate
from ..trajectories import Circle, joint_reference
from .crosscheck import TorqueReplay, replay_torques
from .mjcf import DEFAULT_SETUP, EXPERT_SETUP, MujocoSetup
from .mujoco_search import divides

#: Halving the reference's steps moves theta by less than this [rad].
REFERENCE_TOL = 1e-10
#: The accuracies at which the engines' costs are compared [rad].
ACCURACIES = (1e-3, 1e-4, 1e-6)
#: A closure gap beyond this, or a non-finite state, is a diverged run [m].
DIVERGED_GAP = 0.05
CASES = {"open_loop": 1.0, "moving_open_loop": 1.0, "closed_loop": 5.0}
#: The cases replayed open loop, by the function that makes their torques.
OPEN_LOOP_CASES = ("open_loop", "moving_open_loop")
#: Rounds, after the timed ones, that clock the time inside each engine's period calls.
ENGINE_ROUNDS = 2
#: The open loop holds each torque for 2 ms, so that MuJoCo's 2 ms step fits it.
OPEN_LOOP_PERIOD = 2e-3


@dataclass(frozen=True)
class Setting:
    """One engine at one setting."""

    engine: str  # delta_pin, mujoco or drake
    name: str  # e.g. "multirate 2 substeps", "RK4 0.5 ms"
    scheme: str | None = None  # ours: multirate, multistep or rk4
    substeps: int | None = None
    integrator: str | None = None  # MuJoCo's
    timestep: float | None = None  # MuJoCo's or Drake's [s]
    setup: MujocoSetup = DEFAULT_SETUP  # MuJoCo's MJCF
    loop: str = "auto"  # ours, closed loop: SimulationSettings.loop


def ladder(period: float, mujoco: bool = True, drake: bool = True,
           closed_loop: bool = False) -> list[Setting]:
    """Every setting of the comparison at control period ``period``.

    Ours multirate and multistep at 1, 2, 4 substeps and rk4 at 250, 125, 62.5 us (in the
    ``closed_loop``, the multirate and multistep at 1 substep in the Python loop as well);
    MuJoCo's Euler, implicitfast and RK4 at 2, 1, 0.5, 0.4, 0.25, 0.1 ms on its expert set-up
    (``EXPERT_SETUP``: stiff closures, no placeholder masses, the viscous term as joint
    damping); Drake's SAP at 1, 0.5, 0.25, 0.1, 0.05 ms (the steps that divide the period).
    """
    out = [Setting("delta_pin", f"{scheme} {n} substep{'s' if n > 1 else ''}", scheme, n)
           for scheme in ("multirate", "multistep") for n in (1, 2, 4)]
    out += [Setting("delta_pin", f"rk4 {dt * 1e6:g} us", "rk4", int(round(period / dt)))
            for dt in (250e-6, 125e-6, 62.5e-6)]
    if closed_loop:
        out += [Setting("delta_pin", f"{scheme} 1 substep, Python loop", scheme, 1,
                        loop="python") for scheme in ("multirate", "multistep")]

    if mujoco:  # as its experts set it up: stiff closures, negligible placeholders
        out += [Setting("mujoco", f"{integ} {dt * 1e3:g} ms, expert", integrator=integ,
                        timestep=dt, setup=EXPERT_SETUP)
                for integ in ("Euler", "implicitfast", "RK4")
                for dt in (2e-3, 1e-3, 5e-4, 4e-4, 2.5e-4, 1e-4) if divides(period, dt)]
    if drake:
        out += [Setting("drake", f"SAP {dt * 1e3:g} ms", timestep=dt)
                for dt in (1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5) if divides(period, dt)]
    return out


def _case(case: str, model: DeltaModel):
    """(controller factory, reference, settings, torques or None) of a case.

    The open loop has torques: it runs through :func:`replay`, not the closed-loop
    simulator, and its controller and reference serve only :func:`simulate`'s check of it.
    """
    duration = CASES[case]
    torques = None
    if case in OPEN_LOOP_CASES:
        torques = (replay_torques(model, duration, OPEN_LOOP_PERIOD) if case == "open_loop"
                   else circle_torques(model, FrictionParameters(), duration))
        settings = SimulationSettings(duration=duration, sample_period=OPEN_LOOP_PERIOD,
                                      noise_variance=0.0)
        make = functools.partial(TorqueReplay, torques)
    else:
        settings = SimulationSettings(duration=duration, noise_variance=0.0)
        make = PDController
    # Made once, outside the timings: a reference is not engine work (computing the
    # circle costs about 0.15 s, five times our plant's whole run).
    reference = joint_reference(Circle(), model.geometry, settings.times())
    return make, reference, settings, torques


def circle_torques(model: DeltaModel, friction: FrictionParameters, duration: float,
                   period: float = OPEN_LOOP_PERIOD) -> np.ndarray:
    """The torques of the paper's PD on the circle from rest at theta = 0 [N m].

    One row a sample of ``period``, no angle noise, on ``model``'s exact plant with
    ``friction``: replayed from the same rest on the same plant they move it round the
    circle again (tested).
    """
    settings = SimulationSettings(duration=duration, sample_period=period,
                                  noise_variance=0.0)
    reference = joint_reference(Circle(), model.geometry, settings.times())
    return np.asarray(simulate(model, PDController(), reference, settings, friction).tau)


def replay(plant: object, model: DeltaModel, torques: np.ndarray,
           settings: SimulationSettings) -> tuple[np.ndarray | None, float]:
    """``torques`` (one row a sample) replayed on ``plant`` from rest at theta = 0.

    The open loop's harness, the same for every engine: one period call a sample (the
    simulator's, :func:`~delta_pin.simulation.simulator.period_call`), theta and the closure
    gap recorded, and none of the closed loop's controller, noise, log or guards. Returns
    theta at every sample (n, 3) and the largest closure gap over the samples [m], or
    (None, NaN) when the run diverges: a gap past ``settings.closure_bound``, an angle past
    ``settings.max_joint_angle``, or a non-finite state.
    """
    _, advance, steps, _ = period_call(plant, settings)
    state = model.full_state(np.zeros(3))
    q, v, act = state.q, state.v, model.idx_act
    period, bound, limit = settings.sample_period, settings.closure_bound, \
        settings.max_joint_angle
    theta = np.empty((len(torques), 3))
    gap = residual = state.closure_residual
    try:
        for k, tau in enumerate(torques):
            gap = max(gap, residual)  # the gap of the state at sample k, as the log's
            theta[k] = q[act]
            step = advance(q, v, tau, period, *steps)
            q, v, residual = step.q, step.v, step.residual_before
            if not (residual <= bound and max(map(abs, q[act].tolist())) <= limit):
                return None, math.nan
    except (DeltaPinError, RuntimeError, FloatingPointError):
        return None, math.nan
    if not np.all(np.isfinite(theta)):
        return None, math.nan
    return theta, float(gap)


def _plant(setting: Setting, model: DeltaModel, friction: FrictionParameters):
    """The engine's plant, made before the run's timer starts (every engine alike)."""
    if setting.engine == "mujoco":
        import mujoco

        from .mujoco_plant import MujocoPlant

        plant = MujocoPlant(model, friction, timestep=setting.timestep, setup=setting.setup)
        opt = plant.mj_model.opt
        opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{setting.integrator.upper()}")
        return plant
    if setting.engine == "drake":
        from .drake_plant import DrakePlant

        return DrakePlant(model, friction, timestep=setting.timestep)
    return make_plant(model, friction)[0]  # ours: the compiled kernel where it can be had


class EngineClock:
    """A plant that adds up the seconds spent in its period calls, and forwards the rest.

    The simulator's loop around the plant (the controller, the log, the guards) is the same
    Python for every engine; the time inside ``advance`` is the engine's own.
    """

    def __init__(self, plant: object) -> None:
        self._plant, self.seconds = plant, 0.0
        for name in ("advance", "advance_multirate"):  # only those the plant has
            if hasattr(plant, name):
                setattr(self, name, self._timed(getattr(plant, name)))

    def _timed(self, method):
        clock = time.perf_counter

        def timed(*args, **kwargs):
            start = clock()
            try:
                return method(*args, **kwargs)
            finally:
                self.seconds += clock() - start

        return timed

    def __getattr__(self, name: str):
        return getattr(self._plant, name)


@dataclass(frozen=True)
class RunOutcome:
    """One run of one setting: what it reached and what it cost."""

    theta: np.ndarray | None  # (n, 3) [rad]; None when the run diverged
    gap: float  # the largest closure gap [m]; NaN when diverged
    wall: float  # the whole run's wall time [s]
    period_calls: float  # seconds inside the plant's period calls (clocked runs; else NaN)
    engine: float  # seconds inside the bare engine calls (NaN where a plant has no counter)
    compiled: bool  # the closed loop ran in compiled code (no Python period call to clock)


def _run(setting: Setting, prepared: tuple, model: DeltaModel, friction: FrictionParameters,
         clocked: bool = False) -> RunOutcome:
    """One run of a case ``prepared`` by :func:`_case`.

    ``clocked`` wraps the plant in an :class:`EngineClock` (the clock's own cost, about
    half a microsecond a period, is otherwise kept out of the wall time; a clocked closed
    loop of ours runs in Python, since the compiled loop has no period call to clock).
    """
    make, reference, settings, torques = prepared
    if setting.engine == "delta_pin":
        settings = dataclasses.replace(settings, scheme=setting.scheme,
                                       substeps=setting.substeps, loop=setting.loop)
    else:
        settings = dataclasses.replace(settings, closure_bound=DIVERGED_GAP)
    bare = _plant(setting, model, friction)
    plant = EngineClock(bare) if clocked else bare
    start = time.perf_counter()
    if torques is not None:  # the open loop: the replay harness
        theta, gap = replay(plant, model, torques, settings)
        wall = time.perf_counter() - start
        return RunOutcome(theta, gap, wall, plant.seconds if clocked else math.nan,
                          getattr(bare, "engine_seconds", math.nan), False)
    try:
        result = simulate(model, make(), reference, settings, friction, plant=plant)
    except (DeltaPinError, RuntimeError, FloatingPointError):
        result = None
    wall = time.perf_counter() - start
    inside = plant.seconds if clocked else math.nan
    engine = getattr(bare, "engine_seconds", math.nan)
    compiled = result is not None and result.config.get("loop") == "native"
    if result is None or result.error or not np.all(np.isfinite(result.theta)):
        return RunOutcome(None, math.nan, wall, inside, engine, compiled)
    return RunOutcome(result.theta, float(np.max(result.closure_residual)), wall, inside,
                      engine, compiled)


def reference_run(prepared: tuple, model: DeltaModel, friction: FrictionParameters
                  ) -> tuple[np.ndarray, dict]:
    """Ours (rk4) with the steps halved until theta moves by less than REFERENCE_TOL."""
    previous, substeps = None, 64  # finer than any setting of the ladder
    while True:
        theta = _run(Setting("delta_pin", "reference", "rk4", substeps), prepared, model,
                     friction).theta
        if previous is not None:
            change = float(np.max(np.abs(theta - previous)))
            if change < REFERENCE_TOL or substeps >= 512:
                return theta, {"scheme": "rk4", "substeps": substeps,
                               "halving_change_rad": change}
        previous, substeps = theta, substeps * 2


def run_precision(rounds: int = 3, mujoco: bool = True, drake: bool = True,
                  cases: tuple[str, ...] | None = None, settings: list[Setting] | None = None,
                  search_mujoco: bool = True) -> dict:
    """Every point of every case; the engines' timings interleaved over ``rounds``.

    With MuJoCo and without ``settings`` given, each case first runs the search over
    MuJoCo's settings (:func:`.mujoco_search.search`) and its winners join the ladder.
    """
    cases = tuple(CASES) if cases is None else cases
    if mujoco and importlib.util.find_spec("mujoco") is None:
        note("MuJoCo is not installed, so its points are skipped (pip install "
             "'delta-pin[bench]')")
        mujoco = False
    if drake and importlib.util.find_spec("pydrake") is None:
        note("Drake is not installed, so its points are skipped (pip install "
             "'delta-pin[drake]')")
        drake = False
    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    points, references, searches = [], {}, {}
    engines: set[str] = set()
    for case in cases:
        prepared = _case(case, model)  # the torques or reference, made once per case
        period = prepared[2].sample_period
        chosen = list(settings) if settings is not None else \
            ladder(period, mujoco, drake, closed_loop=case not in OPEN_LOOP_CASES)
        theta_ref, info = reference_run(prepared, model, friction)
        motion = float(np.max(np.ptp(theta_ref, axis=0)))  # the largest joint's amplitude
        references[case] = {**info, "motion_rad": motion}
        duration = CASES[case]
        if mujoco and settings is None and search_mujoco:
            found = _search_mujoco(prepared, model, friction, theta_ref, duration, case)
            chosen += [s for s in found.pop("winners") if s not in chosen]
            searches[case] = found
        engines |= {s.engine for s in chosen}
        walls: dict[Setting, list[float]] = {s: [] for s in chosen}
        calls: dict[Setting, list[float]] = {s: [] for s in chosen}
        bare: dict[Setting, list[float]] = {s: [] for s in chosen}
        outcome: dict[Setting, RunOutcome] = {}
        for k in range(max(rounds, ENGINE_ROUNDS)):
            for s in chosen:  # interleaved: each round sees every engine on the same host
                if k < rounds:
                    run = outcome[s] = _run(s, prepared, model, friction)
                    walls[s].append(run.wall)
                    bare[s].append(run.engine)
                if k < ENGINE_ROUNDS:  # the period calls' share, from a run of its own
                    calls[s].append(_run(s, prepared, model, friction,
                                         clocked=True).period_calls)
        for s in chosen:
            theta, gap = outcome[s].theta, outcome[s].gap
            diverged = theta is None
            # A compiled loop makes no Python period call: that figure is not its own.
            period_calls = None if outcome[s].compiled else \
                float(np.median(calls[s])) / duration
            error = None if diverged else float(np.max(np.abs(theta - theta_ref)))
            points.append({
                "engine": s.engine, "setting": s.name, "case": case,
                "cost_s_per_sim_s": float(np.median(walls[s])) / duration,
                "period_call_s_per_sim_s": period_calls,
                "engine_cost_s_per_sim_s": _finite(float(np.median(bare[s])) / duration),
                "max_theta_error_rad": error,
                "error_over_motion": None if diverged else error / motion,
                "motion_rad": motion,
                "max_closure_m": None if diverged else gap,
                "diverged": diverged,
            })
    return {"points": points, "references": references, "rounds": rounds,
            "accuracies_rad": list(ACCURACIES), "mujoco_search": searches,
            "costs": cost_comparison(points),
            "friction_paths": _friction_paths(engines, model, friction)}


def _finite(x: float) -> float | None:
    """x, or None (JSON's null) where it is not a number."""
    return x if math.isfinite(x) else None


def _search_mujoco(prepared: tuple, model: DeltaModel, friction: FrictionParameters,
                   theta_ref: np.ndarray, duration: float, case: str) -> dict:
    """The search over MuJoCo's settings on one case; its winners as ladder Settings."""
    from .mujoco_search import families, search

    period = prepared[2].sample_period
    total = sum(len(f) for f in families(period))

    def measure(c) -> tuple[float | None, float, float]:
        run = _run(Setting("mujoco", c.name, integrator=c.integrator, timestep=c.timestep,
                           setup=c.setup), prepared, model, friction)
        error = None if run.theta is None else float(np.max(np.abs(run.theta - theta_ref)))
        return error, run.wall / duration, run.gap

    note(f"bench: searching MuJoCo's settings on {case} (at most {total} candidates, one "
         "run each)")
    found = search(period, min(ACCURACIES), ACCURACIES, measure)
    found["winners"] = [Setting("mujoco", f"search: {c.name}", integrator=c.integrator,
                                timestep=c.timestep, setup=c.setup)
                        for c in found["winners"]]
    return found


def _friction_paths(engines: set[str], model: DeltaModel, friction: FrictionParameters
                    ) -> dict[str, str]:
    """Where each engine run evaluated the friction law (its share of the engine's cost)."""
    out = {"delta_pin": "in the plant's dynamics, at every evaluation"}
    if "mujoco" in engines:
        from .mjcf import VISCOUS_PATHS
        from .mujoco_plant import MujocoPlant

        out["mujoco"] = (MujocoPlant(model, friction).integration_info()["friction"]
                         + f"; the viscous term {VISCOUS_PATHS['damping']} in the expert "
                           "set-up, as each search candidate's set-up says otherwise")
    if "drake" in engines:
        from .drake_plant import FRICTION_PATHS

        out["drake"] = FRICTION_PATHS["diagram"]
    return {e: out[e] for e in sorted(engines)}


def cheapest(points: list[dict], case: str, engine: str, accuracy: float) -> dict | None:
    """The cheapest point of ``engine`` in ``case`` whose error is within ``accuracy``."""
    ok = [p for p in points if p["case"] == case and p["engine"] == engine
          and not p["diverged"] and p["max_theta_error_rad"] <= accuracy]
    return min(ok, key=lambda p: p["cost_s_per_sim_s"]) if ok else None


def dominated_by_peers(points: list[dict], case: str) -> list[tuple[dict, dict]]:
    """Pairs (ours, peer) where the peer point is both cheaper and more accurate."""
    ours = [p for p in points if p["case"] == case and p["engine"] == "delta_pin"
            and not p["diverged"]]
    peers = [p for p in points if p["case"] == case and p["engine"] != "delta_pin"
             and not p["diverged"]]
    return [(o, p) for o in ours for p in peers
            if p["cost_s_per_sim_s"] < o["cost_s_per_sim_s"]
            and p["max_theta_error_rad"] < o["max_theta_error_rad"]]


def _ratio(peer: dict, ours: dict, key: str) -> float | None:
    """peer[key] / ours[key], None where either is not a finite positive number."""
    a, b = peer.get(key), ours.get(key)
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b <= 0:
        return None
    return a / b


def cost_comparison(points: list[dict]) -> list[dict]:
    """Per case, accuracy and peer: each side's cheapest setting reaching it, cost three ways.

    The ratios (peer over ours) of the whole loop, of the plant's period calls with their
    glue and of the bare engine calls; a side that reaches no point is named, its ratios
    None.
    """
    out = []
    for case in CASES:
        for acc in ACCURACIES:
            ours = cheapest(points, case, "delta_pin", acc)
            for engine in ("mujoco", "drake"):
                if not any(p["engine"] == engine and p["case"] == case for p in points):
                    continue
                peer = cheapest(points, case, engine, acc)
                row = {"case": case, "accuracy_rad": acc, "peer": engine,
                       "ours_setting": None if ours is None else ours["setting"],
                       "peer_setting": None if peer is None else peer["setting"],
                       "ours_cost_s_per_sim_s": None if ours is None
                       else ours["cost_s_per_sim_s"],
                       "peer_cost_s_per_sim_s": None if peer is None
                       else peer["cost_s_per_sim_s"]}
                for key, name in (("cost_s_per_sim_s", "whole_loop_ratio"),
                                  ("period_call_s_per_sim_s", "period_call_ratio"),
                                  ("engine_cost_s_per_sim_s", "engine_ratio")):
                    row[name] = None if ours is None or peer is None else \
                        _ratio(peer, ours, key)
                out.append(row)
    return out


def comparison_rows(points: list[dict]) -> list[list[str]]:
    """:func:`cost_comparison` as table rows of text."""
    def times(x: float | None) -> str:
        return "-" if x is None else f"{x:.3g}x"

    rows = []
    for r in cost_comparison(points):
        if r["ours_setting"] is None or r["peer_setting"] is None:
            whole = ("ours does not reach it" if r["ours_setting"] is None
                     else f"{r['peer']} does not reach it")
        else:
            whole = times(r["whole_loop_ratio"])
        rows.append([r["case"], f"{r['accuracy_rad']:g}",
                     "-" if r["ours_setting"] is None else
                     f"{r['ours_setting']} ({r['ours_cost_s_per_sim_s']:.3g} s/s)",
                     r["peer"], "-" if r["peer_setting"] is None else
                     f"{r['peer_setting']} ({r['peer_cost_s_per_sim_s']:.3g} s/s)", whole,
                     times(r["period_call_ratio"]), times(r["engine_ratio"])])
    return rows


def _family(point: dict) -> str:
    """The line a point belongs to: engine and integrator.

    Ours in the Python loop and the peers' search winners stand apart: they are not one
    ladder.
    """
    setting = point["setting"]
    if setting.startswith("search: "):
        return f"{point['engine']}: search winners"
    family = f"{point['engine']}: {setting.split(' ')[0]}"
    return family + (", Python loop" if "Python loop" in setting else "")


def plot_precision(result: dict, path) -> object:
    """Error against cost, log-log, one line per engine and integrator, a panel per case.

    A ladder is a line through its settings in order of cost; the search's winners, each
    of another family, are markers alone; the legend sits below the panels, off the data.
    """
    from ..study.report import PALETTE

    fig, axes = subplots(1, len(CASES), figsize=(13, 6.2))
    handles: dict[str, object] = {}
    # One colour per engine and integrator in every panel (ours in the Python loop shares
    # its scheme's, hollow and dash-dotted).
    keys = sorted({_family(p).removesuffix(", Python loop") for p in result["points"]})
    colour = {k: PALETTE[i % len(PALETTE)] for i, k in enumerate(keys)}
    for ax, case in zip(np.atleast_1d(axes), CASES, strict=True):
        groups: dict[str, list[dict]] = {}
        for p in result["points"]:
            if p["case"] == case and not p["diverged"] and p["max_theta_error_rad"] > 0:
                groups.setdefault(_family(p), []).append(p)
        for family, pts in sorted(groups.items()):
            pts = sorted(pts, key=lambda p: p["cost_s_per_sim_s"])
            engine = family.split(":")[0]
            style = {"delta_pin": "-o", "mujoco": "--s", "drake": ":^"}[engine]
            if "Python loop" in family:
                style = "-.D"
            if "search" in family:
                style = "X"
            (line,) = ax.loglog([p["cost_s_per_sim_s"] for p in pts],
                                [p["max_theta_error_rad"] for p in pts], style,
                                color=colour[family.removesuffix(", Python loop")],
                                markersize=9 if "search" in family else 6,
                                mfc="none" if "Python loop" in family else None,
                                label=family)
            handles.setdefault(family, line)
        for acc in ACCURACIES:
            ax.axhline(acc, color="grey", lw=0.5, ls=":")
        ax.set_xlabel("wall time per simulated second [s/s]")
        ax.set_ylabel("max |θ − θ_ref| over the run [rad]")
        ax.set_title(f"{case.replace('_', ' ')} ({CASES[case]:g} s)")
        ax.grid(alpha=0.3, which="both")
    if handles:
        names = sorted(handles)
        fig.legend([handles[n] for n in names], names, loc="lower center", ncol=5,
                   fontsize=8, frameon=False)
    fig.suptitle("Work-precision: error against cost, the exact plant against MuJoCo and "
                 "Drake")
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=120)
    fig.savefig(str(path).rsplit(".", 1)[0] + ".pdf")
    return path


def _g(x: float | None) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.3g}"


def precision_markdown(result: dict) -> str:
    """The points and the comparison as Markdown tables."""
    lines = ["| case | engine | setting | whole loop [s per simulated s] | period calls "
             "[s/s] | bare engine [s/s] | max θ error [rad] | error / motion | "
             "max closure gap [m] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p in result["points"]:
        err = "diverged" if p["diverged"] else f"{p['max_theta_error_rad']:.3g}"
        rel = "-" if p["diverged"] else f"{p['error_over_motion']:.2g}"
        gap = "-" if p["diverged"] else f"{p['max_closure_m']:.3g}"
        lines.append(f"| {p['case']} | {p['engine']} | {p['setting']} | "
                     f"{p['cost_s_per_sim_s']:.3g} | {_g(p['period_call_s_per_sim_s'])} | "
                     f"{_g(p['engine_cost_s_per_sim_s'])} | {err} | {rel} | {gap} |")
    lines += ["", "Motion of each case (the reference's largest joint amplitude): "
              + ", ".join(f"{case} {info['motion_rad']:.3g} rad"
                          for case, info in result["references"].items()
                          if "motion_rad" in info) + "."]
    lines += ["", "| case | accuracy [rad] | ours, cheapest | peer | peer, cheapest | "
              "peer cost / ours (whole loop) | the same, period calls | the same, bare "
              "engine |", "|---|---|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in comparison_rows(result["points"])]
    for case, found in result.get("mujoco_search", {}).items():
        best = ", ".join(f"{acc} rad: {name or 'none reaches it'}"
                         for acc, name in found["best_at"].items())
        lines += ["", f"MuJoCo's settings searched on {case} "
                      f"({len(found['candidates'])} candidates screened): cheapest at {best}."]
    return "\n".join(lines) + "\n"


def write_precision(result: dict, path) -> list:
    """``path`` (the JSON list of points), and beside it the plot (PNG, PDF) and tables."""
    import json
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result["points"], indent=2) + "\n")
    meta = path.with_name(path.stem + "_info.json")
    meta.write_text(json.dumps({k: v for k, v in result.items() if k != "points"},
                               indent=2) + "\n")
    table = path.with_suffix(".md")
    table.write_text(precision_markdown(result))
    figure = plot_precision(result, path.with_suffix(".png"))
    return [path, meta, table, figure, path.with_suffix(".pdf")]


def targets(result: dict) -> list[tuple[str, bool, str]]:
    """The issue's targets: (what, met, the figure)."""
    points = result["points"]
    out = []
    for case in CASES:
        beaten = dominated_by_peers(points, case)
        out.append((f"ours on the Pareto front ({case})", not beaten,
                    "no peer point is cheaper and more accurate" if not beaten else
                    f"{beaten[0][1]['engine']} {beaten[0][1]['setting']} beats "
                    f"{beaten[0][0]['setting']}"))
    what = "at 1e-4 rad closed loop, ours >= 5x cheaper than the cheapest peer (whole loop)"
    rows = [r for r in result.get("costs") or cost_comparison(points)
            if r["case"] == "closed_loop" and r["accuracy_rad"] == 1e-4
            and r["whole_loop_ratio"] is not None]
    if rows:
        worst = min(rows, key=lambda r: r["whole_loop_ratio"])
        engine = worst["engine_ratio"]
        out.append((what, worst["whole_loop_ratio"] >= 5,
                    f"{worst['whole_loop_ratio']:.3g}x ({worst['peer']} "
                    f"{worst['peer_setting']} against {worst['ours_setting']}; "
                    + ("bare engines " + f"{engine:.3g}x" if engine is not None else
                       "no bare-engine figure") + ")"))
    else:
        reached = cheapest(points, "closed_loop", "delta_pin", 1e-4) is not None
        out.append((what, reached, "no peer reaches 1e-4 rad" if reached
                    else "ours does not reach 1e-4 rad (or the case was not run)"))
    gaps = [p["max_closure_m"] for p in points if p["engine"] == "delta_pin"
            and not p["diverged"]]
    out.append(("closure <= 1e-12 m for every point of ours", max(gaps) <= 1e-12,
                f"{max(gaps):.2g} m"))
    return out

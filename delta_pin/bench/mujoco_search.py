"""A search over MuJoCo's settings, so that its best setting at each accuracy is found.

A fixed ladder answers "how good is MuJoCo at the settings we chose"; a reviewer asks "at
the settings its experts would choose". The choices a MuJoCo user has for this robot are
declared once in :data:`SEARCH_SPACE` (what each means is beside it), and every family
(one value of each choice but the timestep) is run from its coarsest timestep down, until
the error reaches the finest accuracy of the comparison: a finer step only costs more. For
each accuracy the cheapest candidate that reaches it is kept, and those winners join the
ladder's interleaved, timed rounds (:func:`delta_pin.bench.precision.run_precision`), so
that the comparison's MuJoCo figure is the search's best, measured like every other point.
The candidates' own costs come from one run each (a screen, not a measurement: the winners
are timed again).

Every candidate keeps the expert set-up's closures stiff (soft ones leave gaps of about a
millimetre, which no accuracy of the comparison survives) and has no placeholder masses.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from dataclasses import dataclass

from .mjcf import EXPERT_SETUP, MujocoSetup


def divides(period: float, dt: float) -> bool:
    """Whether a whole number (at least one) of steps ``dt`` makes ``period`` [s]."""
    n = period / dt
    return abs(n - round(n)) < 1e-9 and round(n) >= 1


#: The choices searched, each with its values and what it is.
SEARCH_SPACE: dict[str, tuple[tuple, str]] = {
    "integrator": (("Euler", "implicitfast", "RK4"),
                   "mjOption.integrator (Euler and implicitfast treat the damping implicitly)"),
    "viscous": (("damping", "callback"),
                "where the viscous friction goes (MujocoSetup.viscous)"),
    "solref_steps": ((2.0, 4.0),
                     "the stiff closures' time constant in timesteps (2 is MuJoCo's limit)"),
    "tolerance": ((1e-12, 1e-8),
                  "the constraint solver's tolerance (1e-8 is MuJoCo's default)"),
    "timestep": ((2e-3, 1e-3, 5e-4, 4e-4, 2.5e-4, 2e-4, 1e-4, 5e-5),
                 "mjOption.timestep [s], coarse to fine; those that divide the period"),
}


@dataclass(frozen=True)
class Candidate:
    """One MuJoCo setting of the search."""

    integrator: str
    timestep: float  # [s]
    setup: MujocoSetup

    @property
    def name(self) -> str:
        """The point's label: integrator, step and what the set-up changes."""
        return f"{self.integrator} {self.timestep * 1e3:g} ms, {self.setup.describe()}"


def families(period: float) -> list[list[Candidate]]:
    """Every family of the space, each its candidates coarse to fine at ``period`` [s]."""
    values = {k: v for k, (v, _) in SEARCH_SPACE.items()}
    steps = [dt for dt in values["timestep"] if divides(period, dt)]
    out = []
    for integrator, viscous, solref, tol in itertools.product(
            values["integrator"], values["viscous"], values["solref_steps"],
            values["tolerance"]):
        setup = dataclasses.replace(EXPERT_SETUP, viscous=viscous, solref_steps=solref,
                                    tolerance=tol)
        out.append([Candidate(integrator, dt, setup) for dt in steps])
    return out


def search(period: float, finest: float, accuracies: tuple[float, ...],
           measure: Callable[[Candidate], tuple[float | None, float, float]]) -> dict:
    """Screen the space at ``period``; the cheapest candidate at each accuracy.

    ``measure(candidate)`` returns (max theta error [rad] or None if diverged, cost [s per
    simulated s], closure gap [m]). A family stops at the first step that reaches
    ``finest`` [rad]. Returns the screened candidates (name, choices, figures) and, per
    accuracy, the winner's name (None if no candidate reaches it), with the Candidate
    objects of the winners under ``"winners"`` (not JSON: the caller turns them into
    settings).
    """
    screened, by_name = [], {}
    for family in families(period):
        for c in family:
            error, cost, gap = measure(c)
            screened.append({"setting": c.name, "integrator": c.integrator,
                             "timestep": c.timestep, "viscous": c.setup.viscous,
                             "solref_steps": c.setup.solref_steps,
                             "tolerance": c.setup.tolerance,
                             "max_theta_error_rad": error, "cost_s_per_sim_s": cost,
                             "max_closure_m": gap, "diverged": error is None})
            by_name[c.name] = c
            if error is not None and error <= finest:
                break
    best: dict[str, str | None] = {}
    for acc in accuracies:
        ok = [p for p in screened if not p["diverged"] and p["max_theta_error_rad"] <= acc]
        best[f"{acc:g}"] = min(ok, key=lambda p: p["cost_s_per_sim_s"])["setting"] if ok \
            else None
    winners = [by_name[n] for n in dict.fromkeys(v for v in best.values() if v)]
    return {"space": {k: {"values": list(v), "meaning": m}
                      for k, (v, m) in SEARCH_SPACE.items()},
            "candidates": screened, "best_at": best, "winners": winners}

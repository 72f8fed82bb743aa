"""Targeted mutants of the C++ plant kernel: each must be killed by the tests named with it.

mutmut mutates Python only. The kernel is the plant every study runs on, so a short list
of the changes that would matter most (a sign, a weight, a step, a stale matrix) is applied
here one at a time: the repository is copied to a temporary folder, one mutant is written
into the copy's ``_plant_kernel.cpp``, the kernel is rebuilt into a temporary cache
(``DELTA_PIN_CACHE``), and the named tests run against the copy. A mutant is killed when
they fail. About 80 s a mutant (the build), on top of the tests.

    python benchmarks/kernel_mutants.py [--only NAME ...] [--json FILE]

Exit status 1 when a mutant survives.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCE = Path("delta_pin/kernel/_plant_kernel.cpp")
SIMULATION = "tests/test_simulation.py"
MULTIRATE = "tests/test_multirate.py"
MULTISTEP = "tests/test_multistep.py"


@dataclass(frozen=True)
class Mutant:
    """One change to the kernel: ``original`` (which must occur exactly once) becomes
    ``mutated``; ``tests`` are the pytest node ids or files expected to kill it."""

    name: str
    original: str
    mutated: str
    tests: tuple[str, ...]


MUTANTS = (
    Mutant("stribeck sign",
           "t += P.g[0][i] * (tanh_abs(P.g[1][i] * w) - tanh_abs(P.g[2][i] * w));",
           "t -= P.g[0][i] * (tanh_abs(P.g[1][i] * w) - tanh_abs(P.g[2][i] * w));",
           (SIMULATION,)),
    Mutant("coulomb shape",
           "double t = P.g[3][i] * tanh_abs(P.g[4][i] * w) + P.g[5][i] * w;",
           "double t = P.g[3][i] * tanh_abs(0.5 * P.g[4][i] * w) + P.g[5][i] * w;",
           (SIMULATION,)),
    Mutant("viscous sign",
           "double t = P.g[3][i] * tanh_abs(P.g[4][i] * w) + P.g[5][i] * w;",
           "double t = P.g[3][i] * tanh_abs(P.g[4][i] * w) - P.g[5][i] * w;",
           (SIMULATION,)),
    Mutant("rk4 velocity weights",
           "Eigen::VectorXd v5 = v + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);",
           "Eigen::VectorXd v5 = v + (h / 6.0) * (2.0 * k1 + k2 + k3 + 2.0 * k4);",
           (SIMULATION, MULTIRATE)),
    Mutant("rk4 position stage",
           "acceleration(P, q + half * v2, v3, tau, k3);",
           "acceleration(P, q + half * v, v3, tau, k3);",
           (SIMULATION, MULTIRATE)),
    Mutant("half Newton step (rk4 projection)",
           "for (int k = 0; k < static_cast<int>(P.pas.size()); ++k) "
           "qq[P.pas[k]] -= dq[k];",
           "for (int k = 0; k < static_cast<int>(P.pas.size()); ++k) "
           "qq[P.pas[k]] -= 0.5 * dq[k];",
           (SIMULATION,)),
    Mutant("stale velocity map (rk4 projection)",
           "  // Velocity: the map at the corrected configuration, so that v = S(q) "
           "theta_dot exactly.\n  node_kinematics(P, qq);\n",
           "  // Velocity: the map at the corrected configuration, so that v = S(q) "
           "theta_dot exactly.\n",
           (SIMULATION,)),
    Mutant("assembly stops after one Newton step (multirate)",
           "if (residual <= kAssemblyTolerance || it == kMaxNewton || "
           "!std::isfinite(residual)) break;",
           "if (residual <= kAssemblyTolerance || it == 1 || !std::isfinite(residual)) break;",
           (SIMULATION, MULTIRATE)),
    Mutant("refinement asked for by a joint with no sharp friction (rk4)",
           "      if (P.sharp[i] > 0 && ((lo < 0 && hi > 0) || near * P.sharp[i] < band)) "
           "in_band = true;\n    }\n  }\n  q += ",
           "      if ((lo < 0 && hi > 0) || near * P.sharp[i] < band) in_band = true;\n"
           "    }\n  }\n  q += ",
           (SIMULATION,)),
    Mutant("refinement asked for by a joint with no sharp friction (multirate)",
           "      if (P.sharp[i] > 0 && ((lo < 0 && hi > 0) || near * P.sharp[i] < band)) "
           "in_band = true;\n      if (turn",
           "      if ((lo < 0 && hi > 0) || near * P.sharp[i] < band) in_band = true;\n"
           "      if (turn",
           (SIMULATION,)),
    Mutant("quadratic interpolation of the slow terms (multirate)",
           "da[2] = ((alpha[2] - alpha[1]) / (s[2] - s[1]) - da[1]) / (s[2] - s[0]);",
           "da[2] = ((alpha[2] - alpha[1]) / (s[2] - s[1]) - da[1]) / (s[2] - s[1]);",
           (SIMULATION, MULTIRATE)),
    Mutant("history kept across a change of interval (multistep)",
           "extrapolate && P.hist_valid && P.hist_h == h && P.node_valid",
           "extrapolate && P.hist_valid && P.node_valid",
           (MULTISTEP,)),
    Mutant("the oldest node placed at s = -1.5 (multistep)",
           "slow.set(0, -2.0, P, P.past[0]);",
           "slow.set(0, -1.5, P, P.past[0]);",
           (MULTISTEP,)),
    Mutant("the history not shifted (multistep)",
           "      if (P.past_count == 2) P.past[0] = P.past[1];\n",
           "",
           (MULTISTEP,)),
    Mutant("massive bodies taken for the massless ones (multirate node)",
           "N.massive[j] = P->model.inertias[j].mass() != 0.0;",
           "N.massive[j] = P->model.inertias[j].mass() == 0.0;",
           (MULTIRATE,)),
    Mutant("the last stage's slow terms at the step's middle (multirate)",
           "last(c, s0 + ds);",
           "last(c, s0 + 0.5 * ds);",
           (MULTIRATE,)),
    Mutant("rcond without the passive block's own norm",
           "? 1.0 / (norm * norm_inverse) : 0.0;",
           "? 1.0 / norm_inverse : 0.0;",
           (MULTIRATE,)),
)


def _copy_repository(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for name in files:
        if name.startswith(("out/", "mutants/")) or not (ROOT / name).is_file():
            continue
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)


def run_mutant(mutant: Mutant, timeout_s: float) -> dict:
    """Apply, rebuild, test; return the outcome (killed, survived, timeout or invalid)."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="kernel-mutant-") as tmp:
        copy = Path(tmp) / "repo"
        _copy_repository(copy)
        text = (copy / SOURCE).read_text()
        if text.count(mutant.original) != 1:
            return {"mutant": mutant.name, "outcome": "invalid",
                    "why": f"the original occurs {text.count(mutant.original)} times"}
        (copy / SOURCE).write_text(text.replace(mutant.original, mutant.mutated))
        env = {**os.environ, "DELTA_PIN_CACHE": str(Path(tmp) / "cache"),
               "PYTHONPATH": str(copy)}
        env.pop("DELTA_PIN_NO_NATIVE", None)
        build = subprocess.run([sys.executable, "-m", "delta_pin", "kernel"], cwd=copy,
                               env=env, capture_output=True, text=True)
        if build.returncode != 0:
            return {"mutant": mutant.name, "outcome": "invalid",
                    "why": "the mutant does not compile: " + build.stderr.strip()[-300:]}
        try:
            tests = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q",
                                    "-p", "no:cacheprovider", *mutant.tests], cwd=copy,
                                   env=env, capture_output=True, text=True,
                                   timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return {"mutant": mutant.name, "outcome": "timeout",
                    "seconds": time.perf_counter() - start}
        failed = [line.split(" ")[1] for line in tests.stdout.splitlines()
                  if line.startswith("FAILED ")]
        return {"mutant": mutant.name, "outcome": "killed" if tests.returncode else "survived",
                "killed_by": failed[:3], "seconds": time.perf_counter() - start}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", help="names of mutants to run (default all)")
    parser.add_argument("--json", help="also write the outcomes to this JSON file")
    parser.add_argument("--timeout", type=float, default=900.0, help="per mutant [s]")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    outcomes = []
    for mutant in chosen:
        outcome = run_mutant(mutant, args.timeout)
        outcomes.append(outcome)
        by = ", ".join(outcome.get("killed_by", [])) or outcome.get("why", "")
        print(f"{outcome['outcome']:>9}  {mutant.name}  {by}", flush=True)
    killed = sum(o["outcome"] == "killed" for o in outcomes)
    print(f"{killed} of {len(outcomes)} kernel mutants killed")
    if args.json:
        Path(args.json).write_text(json.dumps(outcomes, indent=2) + "\n")
    return 0 if killed == len(outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())

"""The plant kernel of two or more revisions side by side, on the 5 s paper scenario.

    python benchmarks/kernel_ab.py REV[:FLAG] REV[:FLAG] ... [--rounds 8] [--scheme multistep]

Each argument is a git revision whose ``_plant_kernel.cpp`` is built with that revision's
own compiler flags (its ``build.py``), or with its optimisation level replaced by FLAG
(``af5b334:-O3``). Builds are cached under the kernel cache (``ab/``), keyed by source and
flags. The revisions' kernels must export today's C functions (``dp_plant_bind`` and the
rest, as every revision since 2026-12-18 does), except the rcond floor's setter: a kernel
older than 2026-12-25 lacks it and reports the exact rcond every period. ``--scheme``
runs another plant scheme (``multistep``).

In interleaved rounds, one process, each kernel runs the virtual sensor on the paper's
circle (default settings): microseconds a sample of the whole loop and inside the kernel
(its own clock), their medians and the medians of the ratios to the first kernel's in the
same round, and whether the run ends on the first kernel's state to the bit. Then each
kernel's ``rcond`` after one period from rest at theta = (0.3, -0.2, 0.5), against numpy's exact
1 / cond_1 of the passive block there.
"""

from __future__ import annotations

import argparse
import ast
import ctypes
import hashlib
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

import delta_pin.kernel.handle as handle
from delta_pin import DeltaModel, FrictionParameters
from delta_pin.controllers import VirtualSensorController
from delta_pin.kernel import build
from delta_pin.simulation.native import NativePlant
from delta_pin.simulation.plant import ClosedChainPlant
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate
from delta_pin.trajectories import Circle, joint_reference

ROOT = Path(__file__).resolve().parents[1]


def _show(rev: str, path: str) -> str:
    return subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout


def _flags(rev: str, level: str | None) -> list[str]:
    """The revision's ``_FLAGS``, with its -O level replaced by ``level`` when given."""
    tree = ast.parse(_show(rev, "delta_pin/kernel/build.py"))
    flags = next(ast.literal_eval(node.value) for node in tree.body
                 if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "_FLAGS")
    return [level if level and f.startswith("-O") else f for f in flags]


def kernel(spec: str) -> ctypes.CDLL:
    """Build (or find in the cache) and load the kernel ``REV[:FLAG]``."""
    rev, _, level = spec.partition(":")
    # The kernel's source and the files it includes (the compiled loop, the C
    # controllers), as the revision has them, in a folder of their own so that its
    # relative includes resolve there.
    names = [build.SOURCE, *build.INCLUDED]
    relative = [str(p.relative_to(ROOT)) for p in names]
    sources = {}
    for path in relative:
        try:
            sources[path] = _show(rev, path)
        except subprocess.CalledProcessError:  # an older revision without that file
            continue
    flags = _flags(rev, level or None)
    key = hashlib.sha256(("".join(sources.values()) + " ".join(flags)).encode()
                         ).hexdigest()[:16]
    folder = build.cache_dir() / "ab"
    tree = folder / key
    for path, text in sources.items():
        target = tree / Path(path).relative_to("delta_pin/kernel")
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)
    cpp = tree / build.SOURCE.name

    def command(target: Path) -> list[str]:
        cmd = build._command(target)
        cmd[cmd.index(str(build.SOURCE))] = str(cpp)
        first = next(i for i, a in enumerate(cmd) if a in build._FLAGS)
        return cmd[:first] + flags + [a for a in cmd[first:] if a not in build._FLAGS]

    lib = ctypes.CDLL(str(build.build_library(folder / f"{key}.so", command,
                                              f"the kernel of {spec}", build.BUILD_ESTIMATE)))
    if not hasattr(lib, "dp_plant_set_rcond_floor"):  # older than 2026-12-25
        lib.dp_plant_set_rcond_floor = _always_exact
    build._declare(lib)
    return lib


def _always_exact(*_args: object) -> None:
    """An older kernel's stand-in for the floor's setter: it reports the exact rcond always."""


def plant(lib: ctypes.CDLL, model: DeltaModel, friction: FrictionParameters) -> NativePlant:
    """A NativePlant on ``lib`` rather than the installed kernel."""
    installed = handle.load_kernel
    handle.load_kernel = lambda *args, **kwargs: lib
    try:
        return NativePlant(model, friction)
    finally:
        handle.load_kernel = installed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("kernels", nargs="+", help="REV or REV:FLAG, the first the baseline")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--scheme", default=None,
                        help="the plant's scheme (default the settings' own, multirate)")
    args = parser.parse_args(argv)
    libs = {spec: kernel(spec) for spec in args.kernels}
    settings = SimulationSettings() if args.scheme is None else SimulationSettings(
        scheme=args.scheme)
    model, friction = DeltaModel.from_parameters(), FrictionParameters()
    ref = joint_reference(Circle(), model.geometry, settings.times())
    n = settings.samples
    whole: dict[str, list[float]] = {s: [] for s in libs}
    inside: dict[str, list[float]] = {s: [] for s in libs}
    ends: dict[str, np.ndarray] = {}
    for _ in range(args.rounds):
        for spec, lib in libs.items():
            p = plant(lib, model, friction)
            start = time.perf_counter()
            run = simulate(model, VirtualSensorController(model.known_inertia), ref, settings,
                           friction, plant=p)
            whole[spec].append((time.perf_counter() - start) / n * 1e6)
            inside[spec].append(p.kernel_seconds / n * 1e6)
            ends[spec] = run.theta[-1].copy()
    base = args.kernels[0]
    print(f"{'kernel':24s} {'whole [us]':>10s} {'kernel [us]':>11s} {'whole / first':>13s} "
          f"{'kernel / first':>14s}  same end")
    for spec in libs:
        w = statistics.median(a / b for a, b in zip(whole[spec], whole[base], strict=True))
        k = statistics.median(a / b for a, b in zip(inside[spec], inside[base], strict=True))
        print(f"{spec:24s} {statistics.median(whole[spec]):10.2f} "
              f"{statistics.median(inside[spec]):11.2f} {w:13.3f} {k:14.3f}  "
              f"{bool(np.array_equal(ends[spec], ends[base]))}")
    # At rest at this state Eigen's estimate of the condition number (the kernel's before
    # 2026-12-18) reads low; at the tests' usual one it is exact.
    state = model.full_state(np.array([0.3, -0.2, 0.5]))
    for spec, lib in libs.items():
        out = plant(lib, model, friction).advance_multirate(
            state.q, state.v, np.array([3.0, -2.0, 1.0]), 1e-3)
        jac = ClosedChainPlant(model, friction).closure_terms(out.q)[1]
        exact = 1.0 / np.linalg.cond(jac[:, model.idx_pas], 1)
        print(f"{spec}: rcond after one period {out.rcond:.6g}, numpy's exact 1 / cond_1 "
              f"{exact:.6g} ({out.rcond / exact - 1:+.1%})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

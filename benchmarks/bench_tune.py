"""Tuning throughput, measured side by side in one run.

1. Completed trials per minute with 1 and 2 worker processes on one SQLite storage (the
   same 20-trial tuning of the ESO's bandwidth and PD gains on the 5 s paper scenario,
   3 seeds a trial), interleaved; the best round of each.
2. `delta-pin tune` of one parameter, 30 trials of 1 s runs (3 seeds), 2 workers: the wall
   time of the whole command (issue target: under 2 minutes on a 2-core machine).

    python benchmarks/bench_tune.py
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from delta_pin.study import parse_config
from delta_pin.tuning import tune


def _config(duration: float):
    return parse_config({"study": {"name": "bench", "duration": duration, "replicates": 1,
                                   "controllers": ["pd_only", "linear_eso"]},
                         "sweep": [{"kind": "noise", "levels": [0.0]}]})


def trials_per_minute(workers: int, trials: int = 20) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result = tune(_config(5.0), "linear_eso", tmp, trials=trials, seeds=3,
                      params=("bandwidth", "kp", "kd"), workers=workers, progress=False)
        elapsed = time.perf_counter() - start
    return len(result.trials) / elapsed * 60.0


def main() -> None:
    rates = {1: [], 2: []}
    for _ in range(2):  # interleaved rounds
        for workers in (1, 2):
            rates[workers].append(trials_per_minute(workers))
    one, two = max(rates[1]), max(rates[2])
    print(f"trials per minute: 1 worker {one:.1f}, 2 workers {two:.1f}: "
          f"ratio {two / one:.2f} (rounds: {rates})")
    with tempfile.TemporaryDirectory() as tmp:
        study = Path(tmp) / "s.toml"
        study.write_text('[study]\nname = "bench"\nduration = 1.0\nreplicates = 1\n'
                         'controllers = ["linear_eso"]\n[[sweep]]\nkind = "noise"\n'
                         'levels = [0.0]\n')
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "delta_pin", "tune", "--config", str(study),
                        "--controller", "linear_eso", "--params", "bandwidth", "--trials", "30",
                        "--seeds", "3", "--workers", "2", "--out", str(Path(tmp) / "t"),
                        "--quiet"], check=True, capture_output=True)
        print(f"delta-pin tune, 1 parameter, 30 trials of 1 s runs x 3 seeds, 2 workers: "
              f"{time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()

"""The quick study with one worker and with two, side by side in one run.

Run: python benchmarks/bench_workers.py [--config studies/quick.toml]
Prints both wall times and their ratio (the target is at least 1.7 on two cores), and
checks that both give the same results.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from delta_pin.study import load_config, run_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="studies/quick.toml")
    args = parser.parse_args()
    config = load_config(args.config)
    times = {}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            start = time.perf_counter()
            records = run_study(config, Path(tmp) / f"w{workers}", workers=workers,
                                progress=False)
            times[workers] = time.perf_counter() - start
            results[workers] = [r["metrics"] for r in records]
    same = results[1] == results[2]
    print(f"{len(results[1])} runs of {args.config}")
    print(f"1 worker : {times[1]:7.1f} s")
    print(f"2 workers: {times[2]:7.1f} s")
    print(f"speed-up : {times[1] / times[2]:7.2f} x   (same results: {same})")


if __name__ == "__main__":
    main()

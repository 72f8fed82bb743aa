"""The tuned ranking with the sampler's own spread, from tuning outputs.

Each argument is a ``tuned.toml`` written by ``delta-pin tune`` (with or without
``--repeats``) or a study's fragment. Fragments of one controller are pooled by sampler
seed (a seed seen twice keeps its first file's score), so a tuning repeated under seeds 1
and 2 joins the fragment tuned under seed 0. Printed: one row per controller, by mean
tuned error, with every seed's score, mean ± SD and range, and whether the gap to the next
controller is larger than both ranges (a gap within the sampler's luck is not a ranking).

    python benchmarks/tuning_spread.py studies/tuned/*.toml out/r3/*/tuned.toml
"""

from __future__ import annotations

import argparse
import statistics
import tomllib
from pathlib import Path


def scores(path: Path) -> tuple[str, dict[int, float]]:
    """(controller label, {sampler seed: tuned error [mm]}) of one tuned.toml."""
    data = tomllib.loads(path.read_text())
    (label, table), = data["controllers"].items()
    tuned = table["tuned"]
    if "repeat_errors_mm" in tuned:
        return label, dict(zip(tuned["repeat_sampler_seeds"], tuned["repeat_errors_mm"],
                               strict=True))
    return label, {tuned["sampler_seed"]: tuned["error_mm"]}


def table(paths: list[Path]) -> str:
    """The Markdown table of the pooled scores."""
    pooled: dict[str, dict[int, float]] = {}
    for path in paths:
        label, by_seed = scores(path)
        for seed, value in by_seed.items():
            pooled.setdefault(label, {}).setdefault(seed, value)
    rows = sorted(pooled.items(), key=lambda kv: statistics.fmean(kv[1].values()))
    lines = ["| rank | controller | sampler seeds | tuned error per seed [mm] | mean ± SD [mm] "
             "| range [mm] | gap to the next beyond both ranges |",
             "|---|---|---|---|---|---|---|"]
    for k, (label, by_seed) in enumerate(rows, start=1):
        values = [by_seed[s] for s in sorted(by_seed)]
        sd = f"{statistics.stdev(values):.3f}" if len(values) > 1 else "-"
        lo, hi = min(values), max(values)
        if k < len(rows):
            following = list(rows[k][1].values())
            apart = min(following) > hi
            gap = "yes" if apart else "no (ranges overlap)"
        else:
            gap = "-"
        lines.append(f"| {k} | {label} | {', '.join(map(str, sorted(by_seed)))} | "
                     f"{', '.join(f'{v:.3f}' for v in values)} | "
                     f"{statistics.fmean(values):.3f} ± {sd} | {lo:.3f} to {hi:.3f} | "
                     f"{gap} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("tuned", nargs="+", type=Path, help="tuned.toml files or fragments")
    print(table(parser.parse_args().tuned))


if __name__ == "__main__":
    main()

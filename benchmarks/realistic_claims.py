"""The mismatch study against the realistic one, claim by claim (docs/explanation/real-robot.md).

    delta-pin compare --config studies/mismatch.toml --out out/mismatch --workers 2
    delta-pin compare --config studies/realistic.toml --out out/realistic --workers 2
    python benchmarks/realistic_claims.py out/mismatch/results.csv out/realistic/results.csv

Prints, for both studies: each controller's share of sweep runs within 5 mm, its median
last-second error and its stopped runs; the median at the nominal cell (friction factor
1), at friction 0, at the payloads, and under the paper's noise; and, for the realistic
study, its grid of encoder resolution x delay. Medians count a stopped run as infinite.
"""

from __future__ import annotations

import collections
import csv
import math
import statistics
import sys

ERROR = "ee_error_rms_last_second_mm"
SWEEPS = ("payload", "mass", "friction", "inertia", "noise", "sample_period", "trajectory")


def _error(row: dict) -> float:
    return math.inf if row["error"] or not row[ERROR] else float(row[ERROR])


def _medians(rows: list[dict], key) -> dict:
    groups = collections.defaultdict(list)
    for row in rows:
        k = key(row)
        if k is not None:
            groups[k].append(_error(row))
    return {k: statistics.median(v) for k, v in groups.items()}


def _cell(rows: list[dict], kind: str, level: float) -> dict:
    return _medians(rows, lambda r: r["controller"] if r["kind"] == kind
                    and float(r["level"]) == level else None)


def main(mismatch_csv: str, realistic_csv: str) -> None:
    studies = {"mismatch": list(csv.DictReader(open(mismatch_csv))),
               "realistic": list(csv.DictReader(open(realistic_csv)))}
    print("share of sweep runs within 5 mm, median [mm], stopped runs")
    for name, rows in studies.items():
        runs = collections.defaultdict(list)
        for row in rows:
            if row["kind"] in SWEEPS:
                runs[row["controller"]].append(row)
        print(f"  {name}")
        for ctrl, rs in sorted(runs.items(), key=lambda kv: -sum(
                _error(r) <= 5.0 for r in kv[1]) / len(kv[1])):
            errors = [_error(r) for r in rs]
            print(f"    {ctrl:28s} {sum(e <= 5.0 for e in errors) / len(rs):.2f} "
                  f"{statistics.median(errors):8.2f} {sum(bool(r['error']) for r in rs):3d}"
                  f"/{len(rs)}")
    for title, kind, level in (("nominal cell (friction 1)", "friction", 1.0),
                               ("friction 0", "friction", 0.0),
                               ("payload 0.5 kg", "payload", 0.5),
                               ("payload 1 kg", "payload", 1.0),
                               ("the paper's noise, 1e-3 rad^2", "noise", 1e-3)):
        cells = {name: _cell(rows, kind, level) for name, rows in studies.items()}
        print(f"\n{title}: median [mm], mismatch / realistic")
        for ctrl in sorted(cells["realistic"], key=cells["realistic"].get):
            print(f"    {ctrl:28s} {cells['mismatch'].get(ctrl, math.nan):8.2f} "
                  f"{cells['realistic'][ctrl]:8.2f}")
    grid = _medians(studies["realistic"], lambda r: (
        r["controller"], int(r["encoder_counts"]), int(r["measurement_delay"]))
        if r["kind"].startswith("grid") else None)
    print("\nrealistic grid: median [mm] by counts a joint revolution / samples of delay")
    for ctrl in sorted({k[0] for k in grid}):
        cells = sorted((c, d) for k, c, d in grid if k == ctrl)
        print(f"    {ctrl:28s} " + " ".join(f"{c}/{d}:{grid[(ctrl, c, d)]:.2f}"
                                            for c, d in cells))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])

"""The standing mutation run over the numerical core, and its per-module table.

mutmut (configured in pyproject.toml, ``[tool.mutmut]``) mutates the numerical core one
change at a time and runs the numerical tests that reach the mutated function, fastest
first, until one fails. It works in ``mutants/`` (git-ignored) and keeps its results there,
so an interrupted run resumes. Not in CI: a full run takes about an hour here.

    python benchmarks/mutation.py [--only GLOB ...] [--table-only] [--markdown FILE]

``--only`` limits the run, and the table, to mutant names matching the globs (e.g.
``'delta_pin.observers*'``); ``--table-only`` prints the table of the results already
stored. Survivors are listed with their diffs (``mutmut show NAME``) for triage: each is
killed by a test or explained as equivalent in the README's table.
"""

from __future__ import annotations

import argparse
import collections
import fnmatch
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTMUT = [sys.executable, "-m", "mutmut"]
STATUSES = ("killed", "survived", "timeout", "suspicious", "no tests", "skipped",
            "segfault", "not checked")


def _mutmut(*args: str, capture: bool = True) -> str:
    proc = subprocess.run([*MUTMUT, *args], cwd=ROOT, capture_output=capture, text=True)
    if proc.returncode not in (0, 1) and capture:
        raise SystemExit(f"mutmut {' '.join(args)} failed: {proc.stderr.strip()[-500:]}")
    return proc.stdout if capture else ""


def results() -> dict[str, str]:
    """Every mutant's status, by name."""
    out = {}
    for line in _mutmut("results", "--all", "true").splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and name.startswith("delta_pin."):
            out[name] = status.strip()
    return out


def module_of(name: str) -> str:
    """``delta_pin.observers.estimators.x...`` -> ``observers/estimators.py``."""
    parts = name.split(".")
    mangled = next(i for i, p in enumerate(parts) if p.startswith("x"))
    return "/".join(parts[1:mangled]) + ".py"


def _row(name: str, c: collections.Counter) -> list[str]:
    total = sum(c.values())
    checked = total - c["not checked"]
    other = checked - c["killed"] - c["survived"] - c["timeout"]
    share = f"{100 * c['survived'] / checked:.1f}%" if checked else "-"
    return [name, str(total), str(checked), str(c["killed"]), str(c["survived"]),
            str(c["timeout"]), str(other), share]


def table(statuses: dict[str, str]) -> list[list[str]]:
    """Rows: module, mutants, checked, killed, survived, timed out, other, and the
    survivors' share of the checked; a last row for all of them.
    """
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for name, status in statuses.items():
        counts[module_of(name)][status] += 1
    rows = [_row(module, counts[module]) for module in sorted(counts)]
    if len(rows) > 1:
        rows.append(_row("**all**", sum(counts.values(), collections.Counter())))
    return rows


def markdown(rows: list[list[str]]) -> str:
    header = ["module", "mutants", "checked", "killed", "survived", "timed out", "other",
              "survivors (of checked)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", default=[], help="mutant name globs")
    parser.add_argument("--table-only", action="store_true", help="run nothing")
    parser.add_argument("--markdown", help="also write the table to this file")
    parser.add_argument("--max-children", default="2", help="parallel mutants")
    args = parser.parse_args(argv)
    if not args.table_only:
        _mutmut("run", "--max-children", args.max_children, *args.only, capture=False)
    statuses = results()
    if args.only:  # the table of the modules run, not of every mutant mutmut knows
        statuses = {n: s for n, s in statuses.items()
                    if any(fnmatch.fnmatchcase(n, g) for g in args.only)}
    rows = table(statuses)
    text = markdown(rows)
    print(text)
    survivors = sorted(n for n, s in statuses.items() if s == "survived")
    print(f"{len(survivors)} survivors" + (":" if survivors else ""))
    for name in survivors:
        print("  " + name)
    if args.markdown:
        Path(args.markdown).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

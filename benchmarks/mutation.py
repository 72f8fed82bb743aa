"""The standing mutation run over the numerical core, and its per-module table.

mutmut (configured in pyproject.toml, ``[tool.mutmut]``) mutates the numerical core one
change at a time and runs the numerical tests that reach the mutated function, fastest
first, until one fails. It works in ``mutants/`` (git-ignored) and keeps its results there,
so an interrupted run resumes. Not in CI: a full run takes about an hour here.

    python benchmarks/mutation.py [--only GLOB ...] [--table-only] [--markdown FILE]

``--only`` limits the run, and the table, to mutant names matching the globs (e.g.
``'delta_pin.observers*'``); ``--table-only`` prints the table of the results already
stored. Survivors are listed with their diffs (``mutmut show NAME``) for triage: each is
killed by a test or explained as equivalent in docs/history/mutation.md's table.

A line whose every mutant is equivalent (a comparison of floats whose strict and non-strict
forms differ on a set of measure zero, for one) carries ``# pragma: no mutate (reason)``,
and mutmut makes no mutants of the expressions that start on it. The table counts them
anyway: "excluded" is how many mutants those lines would have had (mutmut's own mutation
generator run on the source with and without the pragmas), and the last column counts
them as survivors, so that marking a line cannot lower the share.
"""

from __future__ import annotations

import argparse
import collections
import fnmatch
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTMUT = [sys.executable, "-m", "mutmut"]
PRAGMA = re.compile(r"#\s*pragma:\s*no mutate[^\n]*")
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


def excluded_by_pragma(root: Path = ROOT) -> dict[str, int]:
    """Per module (``simulation/plant.py``), the mutants its ``no mutate`` lines suppress."""
    from mutmut.mutation.file_mutation import create_mutations  # mutmut 3's generator

    out = {}
    for path in sorted((root / "delta_pin").rglob("*.py")):
        code = path.read_text()
        if not PRAGMA.search(code):
            continue
        bare = PRAGMA.sub("", code)
        module = path.relative_to(root / "delta_pin").as_posix()
        out[module] = (len(create_mutations(str(path), bare)[1])
                       - len(create_mutations(str(path), code)[1]))
    return out


def _share(part: int, whole: int) -> str:
    return f"{100 * part / whole:.1f}%" if whole else "-"


def _row(name: str, c: collections.Counter, excluded: int | None) -> list[str]:
    total = sum(c.values())
    checked = total - c["not checked"]
    other = checked - c["killed"] - c["survived"] - c["timeout"]
    row = [name, str(total), str(checked), str(c["killed"]), str(c["survived"]),
           str(c["timeout"]), str(other), _share(c["survived"], checked)]
    if excluded is not None:
        row += [str(excluded), _share(c["survived"] + excluded, checked + excluded)]
    return row


def table(statuses: dict[str, str], excluded: dict[str, int] | None = None
          ) -> list[list[str]]:
    """Rows: module, mutants, checked, killed, survived, timed out, other, and the
    survivors' share of the checked; a last row for all of them. With ``excluded`` (per
    module, as :func:`excluded_by_pragma`), two more columns: the excluded mutants, and the
    share of survivors and excluded together among the checked and excluded.
    """
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for name, status in statuses.items():
        counts[module_of(name)][status] += 1
    ex = None if excluded is None else {m: excluded.get(m, 0) for m in counts}
    rows = [_row(m, counts[m], None if ex is None else ex[m]) for m in sorted(counts)]
    if len(rows) > 1:
        rows.append(_row("**all**", sum(counts.values(), collections.Counter()),
                         None if ex is None else sum(ex.values())))
    return rows


def markdown(rows: list[list[str]]) -> str:
    header = ["module", "mutants", "checked", "killed", "survived", "timed out", "other",
              "survivors (of checked)"]
    if rows and len(rows[0]) > len(header):
        header += ["excluded (no mutate)", "survivors and excluded"]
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
    rows = table(statuses, excluded_by_pragma())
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

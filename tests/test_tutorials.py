"""Every code block of the tutorials runs as written, in order, in an empty folder.

A block whose first line is ``# file: NAME`` is written to NAME; a ``bash`` block runs in
bash (``set -e``, the environment's ``delta-pin`` on the path); a ``python`` block runs in
one interpreter per page, so later blocks see what earlier ones defined.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
FENCE = re.compile(r"^```(\w+)\n(.*?)^```\s*$", re.S | re.M)


def blocks(path: Path) -> list[tuple[str, str]]:
    """(language, code) of every fenced block of ``path``, in order."""
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(path.read_text())]


def test_every_tutorial_has_code_to_run():
    assert len(TUTORIALS) >= 5
    for path in TUTORIALS:
        assert any(lang in ("python", "bash") for lang, _ in blocks(path)), path.name


#: Runs a page's steps in order in one interpreter: files written, bash blocks run, python
#: blocks executed in one namespace (a reader's session).
DRIVER = """
import json, subprocess, sys
for kind, name, code in json.load(open(sys.argv[1])):
    print(f"--- {kind} {name}", flush=True)
    if kind == "file":
        open(name, "w").write(code)
    elif kind == "bash":
        subprocess.run(["bash", "-e", "-c", code], check=True)
    else:
        exec(compile(code, name, "exec"), globals())
"""


def steps(path: Path) -> list[tuple[str, str, str]]:
    """(kind, name, code) of the page's blocks: ``file``, ``bash`` or ``python``."""
    out = []
    for k, (lang, code) in enumerate(blocks(path)):
        first = code.splitlines()[0] if code else ""
        if first.startswith("# file: "):
            out.append(("file", first.removeprefix("# file: ").strip(), code))
        elif lang in ("bash", "python"):
            out.append((lang, f"{path.name} block {k + 1}", code))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_the_tutorial_runs_as_written(path, tmp_path):
    import json

    (tmp_path / ".steps.json").write_text(json.dumps(steps(path)))
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}",
           "MPLBACKEND": "agg"}
    run = subprocess.run([sys.executable, "-c", DRIVER, ".steps.json"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, f"{path.name}:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"

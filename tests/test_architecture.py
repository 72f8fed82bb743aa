"""The layout shows the architecture: layers as folders, imports only downwards, no circle,
nothing run at import, the flat top level kept small."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "delta_pin"

#: The layers from the bottom up; a module may import from its own layer or one below.
LAYERS = (
    ("exceptions", "console", "declarations"),
    ("robot", "io"),
    ("kernel",),
    ("trajectories", "observers"),
    ("controllers",),
    ("simulation",),
    ("analysis", "reports"),
    ("identification", "study"),
    ("tuning", "export"),
    ("reproduction", "bench"),
    ("cli", "__main__", "__init__"),
)
LAYER_OF = {name: i for i, names in enumerate(LAYERS) for name in names}
#: The top level: the package's front door, its errors and terminal, the declarations.
TOP_LEVEL_MODULES = {"__init__.py", "__main__.py", "exceptions.py", "console.py",
                     "declarations.py", "trajectories.py"}


def _unit(path: Path) -> str:
    """The top-level folder or module of ``delta_pin`` a file belongs to."""
    rel = path.relative_to(PACKAGE)
    return rel.parts[0].removesuffix(".py")


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported top-level unit of delta_pin) for every import in the file."""
    tree = ast.parse(path.read_text())
    package_parts = path.relative_to(ROOT).with_suffix("").parts[:-1]
    if path.name == "__init__.py":
        package_parts = path.relative_to(ROOT).parts[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(package_parts[: len(package_parts) - (node.level - 1)])
                target = base + (node.module.split(".") if node.module else [])
                if len(target) == 1:  # `from .. import x`: x is a unit of the package
                    out += [(node.lineno, a.name) for a in node.names]
                    continue
            else:
                target = (node.module or "").split(".")
            if target[0] == "delta_pin" and len(target) > 1:
                out.append((node.lineno, target[1]))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "delta_pin" and len(parts) > 1:
                    out.append((node.lineno, parts[1]))
    return out


def test_every_unit_has_a_layer():
    units = {_unit(p) for p in PACKAGE.rglob("*.py")}
    assert units <= set(LAYER_OF) | {"py"}, sorted(units - set(LAYER_OF))


def test_imports_only_go_down_the_layers():
    """A module imports from its own layer or one below, never from one above: the robot
    knows no controller, a controller no simulation, a simulation no study."""
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        mine = LAYER_OF[_unit(path)]
        for line, unit in _imports(path):
            if unit in LAYER_OF and LAYER_OF[unit] > mine:
                upward.append(f"{path.relative_to(ROOT)}:{line} imports {unit}")
    assert upward == []


def test_the_top_level_holds_only_the_front_door():
    modules = {p.name for p in PACKAGE.glob("*.py")}
    assert modules <= TOP_LEVEL_MODULES, sorted(modules - TOP_LEVEL_MODULES)
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders == {name for names in LAYERS for name in names if "." not in name
                       and (PACKAGE / name).is_dir()}


@pytest.mark.parametrize("module", ["delta_pin", "delta_pin.cli", "delta_pin.study",
                                    "delta_pin.reports.figure", "delta_pin.tuning"])
def test_importing_changes_no_global_state(module):
    """No matplotlib backend chosen, no handler installed, nothing printed: a user's
    interactive session is left as it was."""
    code = ("import signal, sys, matplotlib\n"
            "before = (matplotlib.get_backend(), signal.getsignal(signal.SIGINT),"
            " signal.getsignal(signal.SIGTERM))\n"
            f"import {module}\n"
            "after = (matplotlib.get_backend(), signal.getsignal(signal.SIGINT),"
            " signal.getsignal(signal.SIGTERM))\n"
            "assert before == after, (before, after)\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"MPLBACKEND": "svg", "PATH": "/usr/bin:/bin"})
    assert run.returncode == 0, run.stderr
    assert run.stdout == "" and "warning" not in run.stderr.lower(), run.stderr

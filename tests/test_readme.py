from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    return [line for line in lines if line.startswith("python3 -m venv .venv")]


def test_readme_opens_with_the_two_setup_commands():
    commands = _readme_commands()
    assert len(commands) >= 2
    assert "delta-pin" in commands[0]
    assert "pytest" in commands[1]


def test_ci_runs_the_readme_test_command_verbatim():
    ci = (ROOT / ".ci" / "run").read_text()
    assert _readme_commands()[1] in ci.splitlines()


def test_the_version_has_one_source():
    """delta_pin.__version__ is the installed distribution's, i.e. pyproject.toml's."""
    import re

    import delta_pin

    text = (ROOT / "pyproject.toml").read_text()
    assert delta_pin.__version__ == re.search(r'^version = "([^"]+)"', text, re.M).group(1)


def test_the_readmes_tour_runs():
    """The five-minute tour's Python block, as written."""
    import re

    block = re.search(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    exec(compile(block, "README.md", "exec"), {})


@pytest.mark.slow
def test_the_readmes_identification_walkthrough_runs_as_written(tmp_path, monkeypatch):
    """The tour's excite-and-identify line, each command as written, in an empty folder."""
    import shlex

    from delta_pin.cli import main

    line = next(x for x in (ROOT / "README.md").read_text().splitlines()
                if x.startswith("delta-pin excite"))
    monkeypatch.chdir(tmp_path)
    for command in line.split("#")[0].split("&&"):
        words = shlex.split(command)
        assert words[0] == "delta-pin"
        assert main(words[1:]) == 0, command
    import tomllib

    robot = tomllib.loads((tmp_path / "out" / "id" / "identified.toml").read_text())
    assert robot["robot"]["parameters"]["payload_mass"] == pytest.approx(0.3, rel=0.01)

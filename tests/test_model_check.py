import json

import pytest

from delta_pin.cli import main
from delta_pin.robot import model_check


def test_model_check_passes_on_a_small_sample():
    report = model_check.run_model_check(n=12, seed=3)
    assert report.passed, report.to_markdown()
    names = {c.name for c in report.checks}
    assert {"a_M", "a_C", "a_G", "b", "closure", "ik_fk", "yourdfpy", "c_M"} <= names
    c_m = next(c for c in report.checks if c.name == "c_M")
    assert not c_m.required and c_m.value > 1e-3  # the lumped model is a real model error


@pytest.mark.slow
def test_cli_writes_json_and_figures(tmp_path):
    assert main(["model-check", "-n", "8", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "model_check.json").read_text())
    assert data["passed"] is True and data["samples"] == 8
    assert (tmp_path / "robot_poses.png").stat().st_size > 10_000
    assert (tmp_path / "workspace.png").stat().st_size > 10_000


def test_cli_exits_non_zero_when_a_check_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(model_check, "LUMPED_VS_CLOSED_FORM_REL", 0.0)
    assert main(["model-check", "-n", "4", "--no-plots", "--out", str(tmp_path)]) == 1


def test_bad_check_value_fails():
    bad = model_check.CheckResult("x", "x", float("nan"), 1.0, True)
    assert not bad.passed
    assert model_check.CheckResult("x", "x", 5.0, None, False).passed


@pytest.mark.parametrize("argv", [["--help"], ["model-check", "--help"], ["urdf", "--help"]])
def test_help(argv, capsys):
    assert main(argv) == 0
    assert "usage: delta-pin" in capsys.readouterr().out

"""Every bad invocation ends in one line naming the bad value, exit status 2, no traceback.

The table holds the invocations of the fault battery and the ones found around them. Each
row is (argv, a piece of text the message must contain): the value at fault or the thing
expected.
"""

import hashlib
import sys
from pathlib import Path

import numpy as np
import pytest

from delta_pin.cli import main
from delta_pin.io.logs import write_log
from delta_pin.robot.urdf_writer import urdf_text

QUICK = str(Path(__file__).resolve().parents[1] / "studies" / "quick.toml")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The bad inputs: a file where a folder is expected, binary files, broken logs."""
    d = tmp_path_factory.mktemp("bad")
    (d / "a_file").write_text("not a folder\n")
    noise = np.random.default_rng(0).bytes(4000)
    for name in ("binary.csv", "binary.urdf", "binary.toml", "binary.json"):
        (d / name).write_bytes(b"\xff\xfe" + noise)
    t = np.arange(200) * 1e-3
    theta = 0.1 * np.sin(np.outer(t, [1.0, 2.0, 3.0]))
    write_log(d / "good.csv", t, theta=theta, tau=np.zeros_like(theta))
    write_log(d / "in_ms.csv", t * 1e3, theta=theta, tau=np.zeros_like(theta))
    np.savez(d / "unequal.npz", t=t, theta_1=theta[:-1, 0], theta_2=theta[:, 1],
             theta_3=theta[:, 2], tau_1=t, tau_2=t, tau_3=t)
    text = urdf_text()
    first = text.index('<loop_joint name="')
    name = text[first:].split('"')[1]
    second = text.index("<loop_joint name=", first + 1)
    other = text[second:].split('"')[1]
    (d / "dup_loops.urdf").write_text(text[:second] + text[second:].replace(other, name, 1))
    (d / "bad_study.toml").write_text('[study]\ncontrollers = ["mpc"]\n[[sweep]]\n'
                                      'kind = "noise"\nlevels = [0.0]\n')
    (d / "other.toml").write_text('[study]\nname = "other"\nduration = 0.1\nreplicates = 1\n'
                                  'controllers = ["pd_only"]\n[[sweep]]\nkind = "noise"\n'
                                  'levels = [0.0]\n')
    (d / "mine.toml").write_text('[study]\nname = "mine"\nduration = 0.1\nreplicates = 1\n'
                                 'controllers = ["pd_only"]\n[[sweep]]\nkind = "noise"\n'
                                 'levels = [0.0]\n')
    assert main(["compare", "--config", str(d / "other.toml"), "--out", str(d / "taken"),
                 "--quiet"]) == 0
    (d / "lonely" / "runs").mkdir(parents=True)  # a study record without its study.json
    (d / "lonely" / "runs" / "r.json").write_text(
        next((d / "taken" / "runs").glob("*.json")).read_text())
    return d


def _cases(d: Path) -> list[tuple[list[str], str]]:
    good = str(d / "good.csv")
    return [
        (["reproduce", "--out", str(d / "a_file")], "a_file"),
        (["reproduce", "--duration", "0.001"], "0.001"),
        (["reproduce", "--seed", "-1"], "-1"),
        (["reproduce", "--noise=-1e-3"], "-1e-3"),
        (["reproduce", "--scheme", "euler"], "euler"),
        (["reproduce", "--duration", "five"], "five"),
        (["model-check", "-n", "0"], "'0'"),
        (["model-check", "--seed", "-3"], "-3"),
        (["model-check", "--out", str(d / "a_file")], "a_file"),
        (["gains", "--rho", "-5"], "-5"),
        (["gains", "--lambda1", "0"], "'0'"),
        (["gains", "--lambda2", "nan"], "nan"),
        (["gains", "--simulate", "--duration", "0"], "'0'"),
        (["compare", "--config", QUICK, "--out", str(d / "a_file")], "a_file"),
        (["compare", "--config", QUICK, "--workers", "0"], "'0'"),
        (["compare", "--config", QUICK, "--workers", "-3"], "-3"),
        (["compare", "--config", str(d / "missing.toml")], "missing.toml"),
        (["compare", "--config", str(d / "binary.toml")], "binary.toml"),
        (["compare", "--config", str(d / "bad_study.toml")], "mpc"),
        (["compare", "--config", str(d / "mine.toml"), "--out", str(d / "taken")], "other"),
        (["compare", "--config", QUICK, "--out", str(d / "empty"), "--report-only"], "empty"),
        (["compare", "--config", QUICK, "--out", str(d / "dask"), "--scheduler",
          "tcp://127.0.0.1:9"], "tcp://127.0.0.1:9"),
        (["validate", str(d / "binary.csv")], "binary.csv"),
        (["validate", str(d / "unequal.npz")], "theta_1"),
        (["validate", str(d / "in_ms.csv")], "--time-unit ms"),
        (["validate", str(d / "missing.csv")], "missing.csv"),
        (["validate", good, "--time-unit", "minutes"], "minutes"),
        (["validate", good, "--model", str(d / "binary.urdf")], "binary.urdf"),
        (["validate", good, "--model", str(d / "dup_loops.urdf")], "appears twice"),
        (["validate", good, "--model", str(d / "nowhere.urdf")], "nowhere.urdf"),
        (["validate", good, "--inertia", "abc"], "abc"),
        (["validate", good, "--inertia", "-1"], "-1"),
        (["validate", good, "--friction", str(d / "nope.json")], "nope.json"),
        (["validate", good, "--friction", str(d / "binary.json")], "binary.json"),
        (["validate", good, "--after", "-1"], "-1"),
        (["validate", good, "--out", str(d / "a_file")], "a_file"),
        (["bench", "--rounds", "0"], "'0'"),
        (["urdf", "--out", str(d / "a_file")], "a_file"),
        (["simulate"], "simulate"),
        (["validate", good, "--topic", "/joint_states"], "--topic"),
        (["validate", good, "--resample"], "--resample"),
        (["animate", str(d / "nothing")], "nothing"),
        (["animate", str(d / "lonely" / "runs" / "r.json"), "--out", str(d)], str(d)),
        (["animate", str(d / "lonely" / "runs" / "r.json"), "--out",
          str(d / "r.html")], "study.json"),
        (["animate", str(d / "binary.json"), "--out", str(d / "b.html")], "binary.json"),
        (["animate", str(d / "nothing"), "--fps", "0"], "'0'"),
        (["compare", "--config", str(d / "mine.toml"), "--out", str(d / "mine"),
          "--animate", "nosuch"], "nosuch"),
        (["identify", good, "--out", str(d / "id"), "--parameters", "payload,friction",
          "--rate-factor", "0.5"], "'0.5'"),
        (["identify", good, "--out", str(d / "id"), "--rate-factor", "2"],
         "--filter butterworth"),
        (["identify", good, "--out", str(d / "id"), "--cutoff", "20"], "--filter butterworth"),
    ]


N_CASES = len(_cases(Path("/nowhere")))  # the table only builds paths


def _folder_digest(path: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(path.rglob("*")):
        h.update(str(p.relative_to(path)).encode())
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


def test_table_covers_the_battery(files):
    assert len(_cases(files)) >= 25


@pytest.mark.slow
@pytest.mark.parametrize("index", range(N_CASES))
def test_bad_invocation_is_one_line_with_status_2(index, files, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["unrelated", "argv"])
    argv, names = _cases(files)[index]
    taken = _folder_digest(files / "taken")
    status = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()
             and not line.startswith("delta-pin: note")]
    errors = [line for line in lines if "error:" in line]
    assert status == 2, (argv, err)
    assert "Traceback" not in err, err
    assert len(errors) == 1, err
    assert names in errors[0], (names, errors[0])
    assert _folder_digest(files / "taken") == taken  # another study's folder untouched


def test_a_tree_urdf_is_not_a_delta():
    from delta_pin import DeltaModel
    from delta_pin.exceptions import ModelError
    from delta_pin.robot.serial import EXAMPLE_ARMS, example_robot_data_dir

    with pytest.raises(ModelError, match="no <loop_joint> closures: not a Delta"):
        DeltaModel.from_urdf(example_robot_data_dir() / EXAMPLE_ARMS["ur5"])


@pytest.mark.slow
def test_a_log_in_milliseconds_is_read_with_its_unit(files, tmp_path):
    """Refused without the unit; with --time-unit ms, the same figures as in seconds."""
    import json

    args = ["--friction", "none"]
    assert main(["validate", str(files / "good.csv"), "--out", str(tmp_path / "s"), *args]) == 0
    assert main(["validate", str(files / "in_ms.csv"), "--time-unit", "ms",
                 "--out", str(tmp_path / "ms"), *args]) == 0
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    ms = json.loads((tmp_path / "ms" / "summary.json").read_text())
    assert ms["rho_measured"] == pytest.approx(s["rho_measured"], rel=1e-9)


def test_version_and_defaults_in_help(capsys):
    from delta_pin import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"delta-pin {__version__}"
    assert main(["reproduce", "--help"]) == 0
    assert "(default: 5.0)" in capsys.readouterr().out


def test_keyboard_interrupt_is_one_line(monkeypatch, capsys):
    import dataclasses

    import delta_pin.cli.app as app

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(app, "COMMANDS", tuple(
        dataclasses.replace(c, run=interrupted) if c.name == "urdf" else c
        for c in app.COMMANDS))
    assert main(["urdf", "--check"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "delta-pin: interrupted" and "Traceback" not in err

"""The second fault battery: dying and hanging runs, signals in pairs, planted links,
received folders, damaged run files, bad schedulers, caches and URDF numbers.

Each fault ends in a one-line message with a stated exit status, or in a run recorded as
failed with its cause while the study goes on; nothing finished is lost.
"""

import errno
import fcntl
import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from _children import child_env, start_study, study_file, wait_for_records

from delta_pin.controllers import Controller
from delta_pin.exceptions import ModelError, ParameterError, ResultFileError
from delta_pin.study import parse_config, run_study

#: The runs of the faulty controller fail after this much simulated time [s].
FAULT_AT_S = 0.05


class Faulty(Controller):
    """A controller that, after FAULT_AT_S, does one thing a user's code may do wrong."""

    name = "faulty"

    def __init__(self, fault: str) -> None:
        super().__init__()
        self.fault = fault

    def reset(self, sample_period: float) -> None:
        pass

    def update(self, t, theta, theta_d, theta_dot_d, theta_ddot_d):
        if t >= FAULT_AT_S:
            if self.fault == "exit":
                os._exit(7)
            if self.fault == "sigkill":
                os.kill(os.getpid(), signal.SIGKILL)
            if self.fault == "hang":
                time.sleep(3600)
            if self.fault == "systemexit":
                raise SystemExit(3)
            if self.fault == "keyboardinterrupt":
                raise KeyboardInterrupt
        return 200.0 * (theta_d - theta)


def make_faulty(context, fault: str = "exit") -> Faulty:
    return Faulty(fault)


def _config(fault: str, name: str = "faults"):
    return parse_config({
        "study": {"name": name, "duration": 0.2, "replicates": 1, "seed": 1,
                  "controllers": ["pd_only", "faulty"]},
        "controllers": {"faulty": {"type": make_faulty, "fault": fault}},
        "sweep": [{"kind": "noise", "levels": [0.0, 1e-4]}]})


def _by_controller(records):
    out = {}
    for r in records:
        out.setdefault(r["task"]["controller"], []).append(r)
    return out


# --- 2, 11, 12: a run that kills its worker, hangs, or raises SystemExit ------------------


@pytest.mark.slow
@pytest.mark.parametrize("fault, cause", [("exit", "it exited with status 7"),
                                          ("sigkill", "it was killed by SIGKILL")])
def test_a_run_that_kills_its_worker_is_recorded_and_the_study_goes_on(tmp_path, fault, cause):
    records = run_study(_config(fault), tmp_path, workers=2, progress=False)
    runs = _by_controller(records)
    assert len(records) == 4
    assert all(r["metrics"] is not None for r in runs["pd_only"])
    for r in runs["faulty"]:
        assert r["error"] == f"the run's worker died: {cause}"
        assert r["spec"]["controller"]["label"] == "faulty"
    stored = sorted(p.name for p in (tmp_path / "runs").glob("*.json"))
    assert len(stored) == 4  # recorded: a resume has nothing left to do
    said = []
    run_study(_config(fault), tmp_path, workers=2, progress=False, announce=said.append)
    assert said == ["nothing to run: all 4 runs of this study are stored"]


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_a_run_past_the_timeout_is_stopped_and_recorded(tmp_path, workers):
    said = []
    start = time.monotonic()
    records = run_study(_config("hang"), tmp_path, workers=workers, progress=False,
                        announce=said.append, run_timeout=1.5)
    assert time.monotonic() - start < 60
    assert "a run past 1.5 s is stopped (--run-timeout)" in said[0]
    runs = _by_controller(records)
    assert all(r["metrics"] is not None for r in runs["pd_only"])
    for r in runs["faulty"]:
        assert r["error"].startswith("RunTimeout: the run took more than 1.5 s")


def test_the_plan_states_the_default_run_timeout_and_bad_ones_are_refused(tmp_path):
    said = []
    run_study(_config("none"), tmp_path, progress=False, announce=said.append)
    assert "a run past 60 s is stopped (--run-timeout)" in said[0]  # 10 x 0.2 s < 60 s
    said.clear()
    run_study(_config("none"), tmp_path / "b", progress=False, announce=said.append,
              run_timeout=0)
    assert "no run timeout" in said[0]
    for bad in (-1.0, float("nan"), "10"):
        with pytest.raises(ParameterError, match="--run-timeout"):
            run_study(_config("none"), tmp_path / "c", progress=False, run_timeout=bad)


@pytest.mark.slow
@pytest.mark.parametrize("fault, text", [("systemexit", "SystemExit: 3 (raised by the run)"),
                                         ("keyboardinterrupt",
                                          "KeyboardInterrupt (raised by the run)")])
@pytest.mark.parametrize("workers", [1, 2])
def test_systemexit_or_keyboardinterrupt_from_a_controller_is_the_runs_failure(
        tmp_path, fault, text, workers):
    records = run_study(_config(fault), tmp_path, workers=workers, progress=False)
    runs = _by_controller(records)
    assert len(records) == 4 and all(r["metrics"] is not None for r in runs["pd_only"])
    assert [r["error"] for r in runs["faulty"]] == [text, text]


# --- 1: two signals close together --------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("second, gap", [(signal.SIGTERM, 0.0), (signal.SIGINT, 0.0),
                                         (signal.SIGTERM, 0.05)])
def test_two_signals_close_together_end_in_one_line(tmp_path, second, gap):
    """Back to back, the second arrives while the first is handled (the pool stopping);
    50 ms apart, after the study has stopped and while the command says so.

    Sent back to back (gap 0), SIGINT and SIGTERM are simultaneous for the process: the
    kernel hands a process-directed signal to any thread not blocking it (numpy's BLAS
    threads among them), so either may be the first one handled. What must hold then is
    one line whose signal is the exit status's; 50 ms apart, the first sent decides.
    """
    out = tmp_path / "out"
    proc = start_study(study_file(tmp_path, duration=8.0), out)
    wait_for_records(out, proc)
    proc.send_signal(signal.SIGINT)
    time.sleep(gap)
    proc.send_signal(second)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    if gap == 0.0 and second != signal.SIGINT:
        decided = {130: "SIGINT", 143: "SIGTERM"}
        assert proc.returncode in decided, err
        assert f"stopped by {decided[proc.returncode]}" in last
        assert sum("stopped by SIG" in line for line in err.splitlines()) == 1, err
    else:
        assert proc.returncode == 130, err
        assert "stopped by SIGINT" in last


# --- 13, 14: planted links, two studies at once -------------------------------------------


@pytest.mark.slow
def test_planted_links_in_the_output_folder_are_never_written_through(tmp_path):
    from delta_pin.study.compare import compare_study

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".lock").symlink_to(victim)
    with pytest.raises(ParameterError, match=r"\.lock is not a link"):
        run_study(_config("none"), out, progress=False)
    (out / ".lock").unlink()
    (out / "results.csv").symlink_to(victim)
    (out / "report.md").symlink_to(victim)
    compare_study(_config("none"), out, progress=False)
    assert victim.read_text() == "precious\n"
    assert not (out / "results.csv").is_symlink() and not (out / "report.md").is_symlink()
    assert (out / "results.csv").read_text().startswith("run_id,")
    assert not list(out.glob(".*.tmp"))


def test_the_one_study_per_folder_check_is_repeated_under_the_lock(tmp_path, monkeypatch):
    import delta_pin.study.runner as runner

    other = _config("none", name="other")
    real = runner.folder_lock

    def lock_after_another_study_took_the_folder(out):
        # What a second study started at the same moment sees: the first one passed the
        # check too, took the lock first and wrote its study.json.
        (out / "study.json").write_text(runner.study_json(other, 4))
        return real(out)

    monkeypatch.setattr(runner, "folder_lock", lock_after_another_study_took_the_folder)
    with pytest.raises(ParameterError, match="other"):
        run_study(_config("none"), tmp_path, progress=False)
    assert not list((tmp_path / "runs").glob("*.json")) if (tmp_path / "runs").exists() \
        else True


# --- 15, 16: a received folder runs no code; a study's folder shadows nothing ------------


STUDY_WITH_A_MODULE = """
[study]
name = "received"
duration = 0.1
replicates = 1
controllers = ["pd_only", "mine"]
[controllers.mine]
type = "mine:make"
[[sweep]]
kind = "noise"
levels = [0.0]
"""

MODULE = """
import pathlib
pathlib.Path(__file__).with_name("imported.marker").write_text("the module ran\\n")
from delta_pin.controllers import PDController


def make(context):
    return PDController()
"""


def _cli(*argv, cwd=None):
    return subprocess.run([sys.executable, "-m", "delta_pin", *argv], capture_output=True,
                          text=True, timeout=300, cwd=cwd, env=child_env())


@pytest.mark.slow
def test_a_received_results_folder_imports_no_code_unless_trusted(tmp_path):
    study = tmp_path / "sender" / "study.toml"
    study.parent.mkdir()
    study.write_text(STUDY_WITH_A_MODULE)
    (study.parent / "mine.py").write_text(textwrap.dedent(MODULE))
    sent = tmp_path / "sender" / "out"
    done = _cli("compare", "--config", str(study), "--out", str(sent), "--quiet")
    assert done.returncode == 0, done.stderr
    marker = study.parent / "imported.marker"
    marker.unlink()
    received = tmp_path / "received"
    shutil.copytree(sent, received)
    ids = {json.loads(p.read_text())["task"]["controller"]: p
           for p in (received / "runs").glob("*.json")}
    # A built-in controller's run: nothing of the sender's is imported.
    done = _cli("animate", str(ids["pd_only"]), "--out", str(tmp_path / "a.html"))
    assert done.returncode == 0, done.stderr
    assert not marker.exists()
    # The user's controller: refused in one line, unless asked.
    done = _cli("animate", str(ids["mine"]), "--out", str(tmp_path / "b.html"))
    assert done.returncode == 2 and "--trust-code" in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not marker.exists()
    done = _cli("animate", str(ids["mine"]), "--out", str(tmp_path / "b.html"),
                "--trust-code")
    assert done.returncode == 0, done.stderr
    assert marker.exists()


def test_a_factory_is_imported_from_the_study_folder_which_shadows_nothing(tmp_path):
    from delta_pin.study import load_config

    (tmp_path / "study.toml").write_text(STUDY_WITH_A_MODULE.replace("mine", "mine_sp"))
    (tmp_path / "mine_sp.py").write_text(textwrap.dedent(MODULE))
    # A module of the standard library's name beside the study (colorsys: not imported by
    # anything here), as a matplotlib.py would be: what a later import of it finds.
    (tmp_path / "colorsys.py").write_text("raise ImportError('the shadow')\n")
    assert "colorsys" not in sys.modules
    try:
        config = load_config(tmp_path / "study.toml")
        assert config.setup.controller("mine_sp").factory.__module__ == "mine_sp"
        found = importlib.util.find_spec("colorsys")
        assert found is not None and Path(found.origin).parent != tmp_path
        assert sys.path.index(str(tmp_path)) == len(sys.path) - 1  # last: shadows nothing
    finally:
        sys.modules.pop("mine_sp", None)
        if str(tmp_path) in sys.path:
            sys.path.remove(str(tmp_path))


# --- 5: damaged run files -----------------------------------------------------------------


@pytest.fixture()
def saved_run(tmp_path):
    from delta_pin.simulation.result import SimulationResult

    result = SimulationResult.empty(5, {"label": "x"})
    result.t[:] = np.arange(5) * 1e-3
    result.save(tmp_path / "ok")
    return tmp_path


@pytest.mark.parametrize("damage, match", [
    ("truncated", "damaged or not a NumPy archive"),
    ("random", "damaged or not a NumPy archive"),
    ("missing_array", "no array 'theta_dot'"),
    ("object_array", "damaged or not a NumPy archive"),
    ("short_array", r"array 'tau' has shape \(4, 3\), not \(5, 3\)"),
    ("broken_json", "not readable as JSON"),
    ("json_list", "no 'config' table"),
])
def test_a_damaged_run_file_is_one_line_naming_it(saved_run, damage, match, capsys):
    from delta_pin.cli import main
    from delta_pin.simulation.result import ARRAYS, SimulationResult

    good = SimulationResult.load(saved_run / "ok")
    arrays = {name: getattr(good, name) for name in ARRAYS}
    npz, meta = saved_run / "bad.npz", saved_run / "bad.json"
    shutil.copy(saved_run / "ok.json", meta)
    raw = (saved_run / "ok.npz").read_bytes()
    if damage == "truncated":
        npz.write_bytes(raw[:len(raw) // 2])
    elif damage == "random":
        npz.write_bytes(np.random.default_rng(0).bytes(3000))
    elif damage == "missing_array":
        np.savez(npz, t=good.t, theta=good.theta)
    elif damage == "object_array":
        np.savez(npz, **{**arrays, "tau": np.array([object()] * 5, dtype=object)})
    elif damage == "short_array":
        np.savez(npz, **{**arrays, "tau": np.zeros((4, 3))})
    else:
        shutil.copy(saved_run / "ok.npz", npz)
        meta.write_text("{ broken" if damage == "broken_json" else "[1, 2]")
    with pytest.raises(ResultFileError, match=match):
        SimulationResult.load(npz)
    assert main(["animate", str(npz), "--out", str(saved_run / "a.html")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "bad." in err


# --- 8, 9: the kernel cache's path, URDF numbers --------------------------------------------


@pytest.mark.parametrize("value", [".", "", "relative/cache"])
def test_the_kernel_cache_path_is_always_absolute(value, monkeypatch, tmp_path):
    from delta_pin.kernel.build import cache_dir, kernel_path

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DELTA_PIN_CACHE", value)
    assert cache_dir().is_absolute() and kernel_path().is_absolute()
    expected = {".": tmp_path, "relative/cache": tmp_path / "relative" / "cache"}
    if value:
        assert cache_dir() == expected[value]
    else:
        assert cache_dir().parts[-2:] == (".cache", "delta-pin")


@pytest.mark.parametrize("text", ["nan", "0,01", "inf", ""])
def test_a_urdf_number_urdfdom_would_drop_is_refused_naming_the_link(text):
    import re

    from delta_pin import DeltaModel
    from delta_pin.robot.parameters import DeltaParameters
    from delta_pin.robot.urdf_writer import urdf_text

    urdf = urdf_text(DeltaParameters(), "distributed")
    first = re.search(r'ixx="[^"]*"', urdf).group(0)
    with pytest.raises(ModelError, match=r'<link name="upper_arm_1"> <inertial/inertia>: '
                                         r"ixx=.* is not a finite number"):
        DeltaModel(urdf.replace(first, f'ixx="{text}"', 1))
    for element in ("visual", "joint"):  # a visual's pose, a joint's
        pose = re.search(rf'<{element}[ >].*?<origin xyz="[^"]*"', urdf, re.S).group(0)
        with pytest.raises(ModelError, match=r"<(link|joint) name=.*<(visual/)?origin>: "
                                             r"xyz='0,1 0 0' is not 3 finite numbers"):
            DeltaModel(urdf.replace(pose, re.sub(r'xyz="[^"]*"', 'xyz="0,1 0 0"', pose), 1))


# --- 10: a scheduler address that is not a Dask scheduler -----------------------------------


def _server(reply: bytes):
    """A TCP server that accepts, sends ``reply`` and holds the connection."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    held = []

    def serve():
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            held.append(conn)
            if reply:
                conn.sendall(reply)

    threading.Thread(target=serve, daemon=True).start()
    return server


@pytest.mark.slow
@pytest.mark.parametrize("reply, match", [(b"", "did not speak Dask's protocol"),
                                          (b"\xff" * 64, "Dask scheduler")])
def test_a_scheduler_address_that_is_not_dask_is_one_line_in_seconds(reply, match):
    pytest.importorskip("distributed")
    from delta_pin.study.executors import (
        DASK_CONNECT_TIMEOUT_S,
        DASK_HANDSHAKE_GRACE_S,
        connect_dask,
    )

    server = _server(reply)
    start = time.monotonic()
    try:
        with pytest.raises(ParameterError, match=match):
            connect_dask(f"tcp://127.0.0.1:{server.getsockname()[1]}")
    finally:
        server.close()
    assert time.monotonic() - start < DASK_CONNECT_TIMEOUT_S + DASK_HANDSHAKE_GRACE_S + 5


# --- minor: waiting on another build, no doubled colon, no empty temporary, no warnings -----


def test_a_build_waiting_on_anothers_says_so_and_stale_temporaries_go(tmp_path, capsys):
    from delta_pin.kernel.build import build_library

    source = tmp_path / "source.so"
    source.write_bytes(b"\x7fELF not really\n")
    target = tmp_path / "cache" / "lib_0123.so"
    target.parent.mkdir()
    stale = target.parent / f".{target.name}.build-killed"
    stale.mkdir()
    lock = open(target.with_suffix(".lock"), "w")  # noqa: SIM115 (released below)
    fcntl.flock(lock, fcntl.LOCK_EX)
    thread = threading.Thread(target=build_library, args=(
        target, lambda out: ["cp", str(source), str(out)], "the test library", "no time"))
    thread.start()
    time.sleep(1.0)
    assert thread.is_alive()  # waiting on the lock this test holds
    fcntl.flock(lock, fcntl.LOCK_UN)
    lock.close()
    thread.join(30)
    err = capsys.readouterr().err
    assert "waiting for another process to finish building the test library" in err
    assert target.read_bytes() == source.read_bytes()
    assert not stale.exists()
    assert not list(target.parent.glob(".*build-*"))


def test_a_write_error_without_a_file_is_one_line_naming_the_file(tmp_path, capsys,
                                                                  monkeypatch):
    from delta_pin.cli import main
    from delta_pin.io import files

    def full(self, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files.Path, "write_bytes", full)
    out = tmp_path / "gains.toml"
    with pytest.raises(OSError) as caught:
        files.write_atomically(out, "x")
    assert caught.value.filename == str(out)
    from delta_pin.cli import app

    monkeypatch.setattr(app, "build_parser", lambda: _raising_parser(caught.value))
    status = main(["anything"])
    err = capsys.readouterr().err
    assert status == 2
    assert err == f"delta-pin: error: {out}: No space left on device\n"


def _raising_parser(exc):
    import argparse

    parser = argparse.ArgumentParser()
    parser.add_argument("x")

    def run(args):
        raise exc

    parser.set_defaults(func=run)
    return parser


@pytest.mark.slow
def test_a_controller_without_a_finished_run_warns_nothing_in_the_report(tmp_path):
    from delta_pin.study.report import ranking_summary, write_study_report

    config = _config("systemexit")
    records = run_study(config, tmp_path, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_study_report(records, config, tmp_path, "test")
        lines = ranking_summary(records, config)
    assert any("faulty" in line and "no run finished (2 stopped early)" in line
               for line in lines)

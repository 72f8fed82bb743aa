"""The fault battery: damaged kernels, signals, two writers, damaged records, huge plans.

Each fault must end in a clear message, with every finished record kept and no process
left behind. The kernel tests run in a temporary cache with a compiler that always fails
(``CXX=/bin/false``), so a damaged library can only be refused, never rebuilt or mapped.
"""

import contextlib
import json
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import psutil
import pytest
from _children import child_env, gone, run_cli, start_study, study_file, wait_for_records

from delta_pin.exceptions import ParameterError
from delta_pin.study import parse_config, run_study

#: A huge plan must be refused before any task exists: this bounds the memory it may use.
HUGE_PLAN_PEAK_BYTES = 20e6


def _cached_kernel_path(env: dict) -> Path:
    code = "from delta_pin.kernel.build import kernel_path; print(kernel_path())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    return Path(out.stdout.strip())


def _truncated_library() -> bytes:
    """The first 100 kB of a real shared library: mapping it whole dies of SIGBUS."""
    from delta_pin.kernel.build import pinocchio_prefix

    lib = sorted((pinocchio_prefix() / "lib").glob("libpinocchio_default.so*"))[0]
    return lib.read_bytes()[:100_000]


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncated", "random_bytes", "checksum_of_garbage"])
def test_a_damaged_cached_kernel_is_refused_not_loaded(damage, tmp_path):
    env = child_env(DELTA_PIN_CACHE=str(tmp_path), CXX="/bin/false")
    target = _cached_kernel_path(env)
    target.parent.mkdir(parents=True, exist_ok=True)
    data = (_truncated_library() if damage == "truncated"
            else np.random.default_rng(1).bytes(200_000))
    target.write_bytes(data)
    if damage == "checksum_of_garbage":  # a checksum that matches: the load itself fails
        import hashlib

        target.with_suffix(".sha256").write_text(hashlib.sha256(data).hexdigest() + "\n")
    check = run_cli(["kernel"], env)
    assert check.returncode == 1, check.stderr
    assert "Traceback" not in check.stderr and "unavailable" in check.stderr
    run = run_cli(["reproduce", "--duration", "0.05", "--quiet", "--out", str(tmp_path / "r")],
               env)
    assert run.returncode == 0, run.stderr  # never a bus error (exit -7 / 135)
    assert "Traceback" not in run.stderr
    notes = [line for line in run.stderr.splitlines() if "unavailable" in line]
    assert len(notes) == 1 and "Python plant" in notes[0], run.stderr  # said once
    if damage != "checksum_of_garbage":
        assert "damaged" in run.stderr
    report = (tmp_path / "r" / "report.md").read_text()
    assert "Plant backend: python because the compiled kernel was unavailable" in report
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert {m["plant_backend"] for m in metrics.values()} == {"python"}


@pytest.mark.slow
@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_a_study_cleanly(signum, status, tmp_path):
    """The parent alone gets the signal, as from `timeout` or a job scheduler. The runs are
    8 s long, so that the study (about 25 s on two workers) is still running when the
    second writer's process has started, even on a loaded machine: at 4 s the whole study
    once finished first (a second writer then finds nothing to run)."""
    study, out = study_file(tmp_path, duration=8.0), tmp_path / "out"
    proc = start_study(study, out)
    workers = wait_for_records(out, proc)
    assert workers, "the study runs on two worker processes"
    # A second writer is refused at once, naming the first one's process id.
    second = run_cli(["compare", "--config", str(study), "--out", str(out)], child_env(), 60)
    assert second.returncode == 2 and f"pid {proc.pid}" in second.stderr, second.stderr
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    stored = len(list((out / "runs").glob("*.json")))
    assert f"stopped by {signal.Signals(signum).name}: {stored} of 120 runs" in last, err
    assert "run the same command again to resume" in last
    assert gone(workers), "a worker outlived the study"
    assert not list((out / "runs").glob("*.tmp"))
    # Resuming keeps every stored record and says so.
    resumed = run_cli(["compare", "--config", str(study), "--out", str(out), "--workers", "2",
                    "--quiet"], child_env())
    assert resumed.returncode == 0, resumed.stderr
    assert f"({stored} stored runs kept)" in resumed.stderr
    assert "1. " in resumed.stdout and "report.md" in resumed.stdout


@pytest.mark.slow
def test_workers_die_with_a_killed_parent(tmp_path):
    out = tmp_path / "out"
    proc = start_study(study_file(tmp_path), out)
    workers = wait_for_records(out, proc)
    # Two local workers (the study asks for two): with none found the test would check
    # nothing, so their absence is a failure, not a pass.
    assert len(workers) >= 2 and all(w.ppid() == proc.pid for w in workers), workers
    proc.kill()
    proc.wait(timeout=30)  # not communicate(): a surviving worker would hold the pipes open
    alive = gone(workers)
    for worker in workers:  # leave nothing behind even when the test fails
        with contextlib.suppress(psutil.Error):
            worker.kill()
    assert alive, "a worker outlived its killed parent"


def _tiny_config(**study):
    data = {"study": {"name": "tiny", "duration": 0.2, "replicates": 1, "seed": 3,
                      "controllers": ["pd_only", "linear_eso"], **study},
            "sweep": [{"kind": "noise", "levels": [0.0, 1e-4]}]}
    return parse_config(data, "tiny.toml")


def test_damaged_records_are_redone_and_said(tmp_path):
    config = _tiny_config()
    first = run_study(config, tmp_path, progress=False)
    runs = sorted((tmp_path / "runs").glob("*.json"))
    runs[0].write_bytes(np.random.default_rng(2).bytes(300))
    runs[1].write_text("[1, 2, 3]\n")
    said = []
    again = run_study(config, tmp_path, progress=False, announce=said.append)
    assert "2 damaged records redone" in said[0] and "(2 stored runs kept" in said[0]
    assert [r["metrics"] for r in again] == [r["metrics"] for r in first]
    said.clear()
    run_study(config, tmp_path, progress=False, announce=said.append)
    assert said == ["nothing to run: all 4 runs of this study are stored"]


def test_a_huge_plan_needs_confirmation_and_costs_no_memory(tmp_path):
    config = parse_config({
        "study": {"name": "huge", "duration": 1.0, "replicates": 1000,
                  "controllers": ["pd_only", "linear_eso", "time_delay", "virtual_sensor"]},
        "sweep": [{"kind": "noise", "levels": [i * 1e-5 for i in range(250)]}]}, "huge.toml")
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(ParameterError, match="1000000 runs"):
        run_study(config, tmp_path / "out", progress=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < HUGE_PLAN_PEAK_BYTES
    assert time.perf_counter() - start < 5.0
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_workers_must_be_at_least_one(tmp_path):
    for bad in (0, -3, 1.5):
        with pytest.raises(ParameterError, match="workers"):
            run_study(_tiny_config(), tmp_path, workers=bad, progress=False)


def test_progress_in_a_log_is_a_few_plain_lines(capsys):
    from delta_pin.console import LOG_FRACTIONS, Progress

    with Progress("runs", 200, enabled=True, unit="run") as bar:
        for k in range(200):
            bar.advance(failed=k == 3)
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = err.strip().splitlines()
    assert len(lines) == len(LOG_FRACTIONS)
    assert lines[-1].startswith("runs: 200/200 done") and "1 stopped early" in lines[-1]

"""Child processes for the fault batteries: a study started, watched, signalled, reaped."""

import os
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

#: How long a child study may take to store its first records on a loaded CI machine [s].
FIRST_RECORDS_TIMEOUT_S = 120.0
#: How long dead workers may take to disappear after their parent ended [s].
REAP_TIMEOUT_S = 10.0


def child_env(**extra: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "DELTA_PIN_NO_NATIVE"}
    env.update(extra)
    return env


def run_cli(args: list[str], env: dict, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "delta_pin", *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


def study_file(tmp_path: Path, replicates: int = 12, duration: float = 4.0) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(f'[study]\nname = "battery"\nduration = {duration}\n'
                    f'replicates = {replicates}\ncontrollers = ["pd_only", "linear_eso"]\n'
                    '[[sweep]]\nkind = "payload"\nlevels = [0.0, 0.2, 0.4, 0.6, 0.8]\n')
    return path


def start_study(study: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "delta_pin", "compare", "--config",
                             str(study), "--out", str(out), "--workers", "2"],
                            env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def wait_for_records(out: Path, proc: subprocess.Popen, n: int = 2) -> list:
    start = time.perf_counter()
    while time.perf_counter() - start < FIRST_RECORDS_TIMEOUT_S:
        assert proc.poll() is None, proc.communicate()
        if len(list((out / "runs").glob("*.json"))) >= n:
            return psutil.Process(proc.pid).children(recursive=True)
        time.sleep(0.1)
    proc.kill()
    pytest.fail("the study stored no records in time")


def gone(processes: list) -> bool:
    _, alive = psutil.wait_procs(processes, timeout=REAP_TIMEOUT_S)
    return not alive

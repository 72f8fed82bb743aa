import json
import re
import sys

import pytest
from _markdown import assert_tables_parse, links

from delta_pin.cli import main

REQUIRED_RUNS = ("pd_only", "virtual_sensor", "computed_torque_exact")
REQUIRED_KEYS = ("joint_error_rms", "joint_error_rms_last_second", "ee_error_rms_mm",
                 "torque_rms", "zeta_error_rms", "config")


@pytest.mark.slow
def test_reproduce_writes_figures_metrics_and_reports(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["someone-else", "--their", "args"])
    assert main(["reproduce", "--duration", "0.4", "--out", str(tmp_path), "--quiet"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for run in REQUIRED_RUNS:
        for key in REQUIRED_KEYS:
            assert key in metrics[run], (run, key)
        assert len(metrics[run]["joint_error_rms"]) == 3
    assert metrics["pd_only"]["zeta_error_rms"] is None
    assert metrics["virtual_sensor"]["config"]["controller"]["observer"]["z2_form"] == "as_printed"
    for k in range(4, 10):
        assert (tmp_path / f"fig{k}.png").stat().st_size > 5000
        assert (tmp_path / f"fig{k}.pdf").exists()
    report = (tmp_path / "report.md").read_text()
    assert "## Claims" in report and "holds" in report
    page = (tmp_path / "report.html").read_text()
    # The virtual-sensor run in 3D, inline (its page has scripts of its own: set aside).
    assert page.count("<iframe title=") == 1
    assert "[the virtual-sensor run in 3D](virtual_sensor_animation.html)" in report
    page = re.sub(r'srcdoc="[^"]*"', "", page)
    assert page.count("data:image/png;base64,") == 6
    # The report names the command main() was given, not the process's sys.argv.
    assert f"`delta-pin reproduce --duration 0.4 --out {tmp_path} --quiet`" in report
    assert "--their" not in report
    # Every table parses with its header's column count (a bare | in a cell splits it).
    assert assert_tables_parse(report) == 3
    # Inline code is rendered, not shown as backticks; the figures resolve.
    assert "<code>delta-pin reproduce" in page and "`" not in page.split("<body>")[1]
    for target in links(report):
        assert (tmp_path / target).is_file(), target
    assert "Plant backend: " in report
    # The same run as a ROS 2 bag beside its CSV (tests/test_bags.py checks its content).
    assert (tmp_path / "runs" / "virtual_sensor_log.mcap").stat().st_size > 1000
    assert {m["plant_backend"] for m in metrics.values()} <= {"native", "python"}


def test_reproduce_runs_on_either_scheme():
    from delta_pin.reproduction import run_reproduction

    for scheme in ("multirate", "rk4"):
        rep = run_reproduction(duration=0.1, progress=False, only=["pd_only"], scheme=scheme)
        assert rep.runs["pd_only"].result.config["integration"]["scheme"] == scheme


#: Compensation must cut PD's last-second platform error at least this much on the paper's
#: scenario (measured over 2 s: 0.05 noiseless, 0.3 with the paper's noise; the bars leave
#: room for the plant's round-off, and a flipped compensation sign is far above them).
COMPENSATION_GAIN_NOISELESS = 0.2
COMPENSATION_GAIN_NOISY = 0.6


@pytest.mark.slow
def test_compensation_beats_pd_alone():
    """The paper's central claim, as a bar: the virtual sensor tracks, PD alone does not."""
    from delta_pin.reproduction import run_reproduction

    rep = run_reproduction(duration=2.0, progress=False,
                           only=["pd_only", "virtual_sensor", "pd_only_noiseless",
                                 "virtual_sensor_noiseless"])
    err = {n: r.metrics.ee_error_rms_last_second_mm for n, r in rep.runs.items()}
    assert err["virtual_sensor_noiseless"] < COMPENSATION_GAIN_NOISELESS * err["pd_only_noiseless"]
    assert err["virtual_sensor"] < COMPENSATION_GAIN_NOISY * err["pd_only"]

"""The subcommands' good paths not run elsewhere: urdf, kernel, gains, tune, animate's
screenshot, bench's precision guard."""

import shutil

import pytest

from delta_pin.cli import main
from delta_pin.io.browser import find_chromium

TINY = ("[study]\nname = 'tiny'\nduration = 0.3\nreplicates = 1\ncontrollers = ['pd_only']\n"
        "[[sweep]]\nkind = 'payload'\nlevels = [0.0]\n")


def test_urdf_writes_and_checks_the_generated_files(tmp_path, capsys):
    assert main(["urdf", "--out", str(tmp_path)]) == 0
    written = sorted(p.name for p in tmp_path.glob("*.urdf"))
    assert written == ["delta.urdf", "delta_lumped.urdf"]
    assert main(["urdf", "--check", "--out", str(tmp_path)]) == 0
    (tmp_path / "delta.urdf").write_text((tmp_path / "delta.urdf").read_text() + "\n")
    capsys.readouterr()
    assert main(["urdf", "--check", "--out", str(tmp_path)]) == 1
    assert "delta.urdf differs from the generator's output" in capsys.readouterr().err


def test_kernel_reports_whether_the_compiled_kernel_can_be_had(capsys):
    from delta_pin.kernel.build import check_kernel

    status = main(["kernel"])
    out = capsys.readouterr()
    if check_kernel()[0]:  # the library's own verdict (DELTA_PIN_NO_NATIVE aside)
        assert status == 0 and out.out.startswith("plant kernel ready: ")
    else:
        assert status == 1 and "runs will use the Python plant" in out.err


def test_gains_measures_rho_on_a_log_and_on_a_simulation(tmp_path, capsys):
    from delta_pin.reproduction import run_reproduction

    run = run_reproduction(duration=0.3, progress=False, only=["virtual_sensor"])
    log = run.runs["virtual_sensor"].result.write_joint_log(tmp_path / "log.csv")
    assert main(["gains", "--log", str(log)]) == 0
    assert f"measured on {log}" in capsys.readouterr().out
    assert main(["gains", "--simulate", "--duration", "0.3"]) == 0
    text = capsys.readouterr().out
    assert "measured on the paper's scenario (0.3 s, virtual sensor)" in text
    assert "paper_eq15" in text and "davila_2005" in text


@pytest.mark.slow
def test_tune_from_the_command_line(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(TINY)
    out = tmp_path / "tune"
    assert main(["tune", "--config", str(study), "--controller", "pd_only", "--trials", "2",
                 "--seeds", "1", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "pd_only: 2 trials; last-second error" in text
    assert (out / "tuned.toml").is_file() and (out / "trials.csv").is_file()


@pytest.mark.skipif(find_chromium() is None, reason="headless Chromium is not installed")
def test_animate_takes_a_screenshot(tmp_path, capsys):
    from delta_pin.reproduction import run_reproduction

    run = run_reproduction(duration=0.3, progress=False, only=["virtual_sensor"])
    run.runs["virtual_sensor"].result.save(tmp_path / "vs")
    png = tmp_path / "vs.png"
    assert main(["animate", str(tmp_path / "vs"), "--out", str(tmp_path / "vs.html"),
                 "--screenshot", str(png)]) == 0
    assert png.stat().st_size > 5000
    assert "(headless Chromium)" in capsys.readouterr().out


def test_precision_needs_a_json_file(capsys):
    assert main(["bench", "--precision"]) == 2
    assert "--json FILE for the points" in capsys.readouterr().err


@pytest.mark.slow
def test_a_payload_needs_a_robot_given_by_parameters(tmp_path, capsys):
    urdf = tmp_path / "delta.urdf"
    assert main(["urdf", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main(["excite", "--model", str(urdf), "--iterations", "0", "--duration", "2",
                 "--out", str(tmp_path / "e.csv"), "--simulate", str(tmp_path / "log.csv"),
                 "--payload", "0.2"]) == 2
    assert "--payload=0.2 is invalid: expected a model given by parameters" in \
        capsys.readouterr().err
    # Refused before the design is computed: nothing is written, no work is lost.
    assert not (tmp_path / "log.csv").exists() and not (tmp_path / "e.json").exists()
    shutil.rmtree(tmp_path)

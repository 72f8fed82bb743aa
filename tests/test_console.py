"""A silent child (the kernel's compiler) is shown with its elapsed time."""

import sys

from delta_pin.console import run_showing_elapsed


def test_a_long_silent_child_is_shown_running_and_its_output_kept(capsys):
    script = "import sys, time; time.sleep(0.8); print('out'); sys.exit(3)"
    done = run_showing_elapsed([sys.executable, "-c", script], "building x", every=0.1)
    assert (done.returncode, done.stdout) == (3, "out\n")
    lines = capsys.readouterr().err.splitlines()
    assert lines and all(line.startswith("delta-pin: building x: ") and
                         line.endswith(" elapsed") for line in lines)


def test_nothing_is_shown_when_disabled(capsys):
    run_showing_elapsed([sys.executable, "-c", "import time; time.sleep(0.5)"], "x",
                        enabled=False, every=0.05)
    assert capsys.readouterr().err == ""

"""The mutation run's table (benchmarks/mutation.py) from statuses given by hand."""

import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "mutation.py"


def _module():
    spec = importlib.util.spec_from_file_location("mutation_bench", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_table_counts_per_module_and_shares_of_the_checked():
    m = _module()
    statuses = {
        "delta_pin.analysis.metrics.x__rms__mutmut_1": "killed",
        "delta_pin.analysis.metrics.x__rms__mutmut_2": "survived",
        "delta_pin.analysis.metrics.x_compute_metrics__mutmut_1": "not checked",
        "delta_pin.simulation.plant.xǁRK4Plantǁstep__mutmut_1": "killed",
        "delta_pin.simulation.plant.xǁRK4Plantǁstep__mutmut_2": "timeout",
        "delta_pin.simulation.plant.xǁRK4Plantǁstep__mutmut_3": "no tests",
    }
    rows = m.table(statuses)
    assert rows == [
        ["analysis/metrics.py", "3", "2", "1", "1", "0", "0", "50.0%"],
        ["simulation/plant.py", "3", "3", "1", "0", "1", "1", "0.0%"],
        ["**all**", "6", "5", "2", "1", "1", "1", "20.0%"],
    ]
    text = m.markdown(rows)
    assert text.splitlines()[0].startswith("| module | mutants | checked |")
    assert m.table({"delta_pin.analysis.metrics.x__rms__mutmut_1": "not checked"}) == [
        ["analysis/metrics.py", "1", "0", "0", "0", "0", "0", "-"]]


def test_excluded_mutants_count_as_survivors_in_the_last_column():
    m = _module()
    statuses = {"delta_pin.analysis.metrics.x__rms__mutmut_1": "killed",
                "delta_pin.analysis.metrics.x__rms__mutmut_2": "survived",
                "delta_pin.robot.model.x_f__mutmut_1": "killed"}
    rows = m.table(statuses, {"analysis/metrics.py": 2, "robot/kinematics.py": 5})
    assert rows == [
        ["analysis/metrics.py", "2", "2", "1", "1", "0", "0", "50.0%", "2", "75.0%"],
        ["robot/model.py", "1", "1", "1", "0", "0", "0", "0.0%", "0", "0.0%"],
        ["**all**", "3", "3", "2", "1", "0", "0", "33.3%", "2", "60.0%"],
    ]
    assert "| excluded (no mutate) | survivors and excluded |" in m.markdown(rows)


@pytest.mark.slow
def test_every_no_mutate_line_gives_its_reason_and_suppresses_mutants():
    """A line is kept from mutmut only with a reason in parentheses, and each such file's
    count of suppressed mutants (mutmut's generator with and without the pragmas) is
    positive: a pragma that suppresses nothing is a stale one."""
    import re

    m = _module()
    root = SCRIPT.parents[1] / "delta_pin"
    marked = {}
    for path in root.rglob("*.py"):
        for k, line in enumerate(path.read_text().splitlines(), 1):
            if m.PRAGMA.search(line):
                assert re.search(r"# pragma: no mutate \(\S[^)]*\)$", line), f"{path}:{k}"
                marked[path.relative_to(root).as_posix()] = True
    assert marked
    excluded = m.excluded_by_pragma()
    assert set(excluded) == set(marked)
    assert all(n > 0 for n in excluded.values()), excluded

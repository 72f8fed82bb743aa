"""The mutation run's table (benchmarks/mutation.py) from statuses given by hand."""

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "mutation.py"


def _module():
    spec = importlib.util.spec_from_file_location("mutation_bench", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_table_counts_per_module_and_shares_of_the_checked():
    m = _module()
    statuses = {
        "delta_pin.metrics.x__rms__mutmut_1": "killed",
        "delta_pin.metrics.x__rms__mutmut_2": "survived",
        "delta_pin.metrics.x_compute_metrics__mutmut_1": "not checked",
        "delta_pin.simulation.plant.xǁRK4Plantǁstep__mutmut_1": "killed",
        "delta_pin.simulation.plant.xǁRK4Plantǁstep__mutmut_2": "timeout",
        "delta_pin.simulation.plant.xǁRK4Plantǁstep__mutmut_3": "no tests",
    }
    rows = m.table(statuses)
    assert rows == [
        ["metrics.py", "3", "2", "1", "1", "0", "0", "50.0%"],
        ["simulation/plant.py", "3", "3", "1", "0", "1", "1", "0.0%"],
        ["**all**", "6", "5", "2", "1", "1", "1", "20.0%"],
    ]
    text = m.markdown(rows)
    assert text.splitlines()[0].startswith("| module | mutants | checked |")
    assert m.table({"delta_pin.metrics.x__rms__mutmut_1": "not checked"}) == [
        ["metrics.py", "1", "0", "0", "0", "0", "0", "-"]]

"""The tuned ranking with the sampler's spread (benchmarks/tuning_spread.py), by hand."""

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "tuning_spread.py"


def _module():
    spec = importlib.util.spec_from_file_location("tuning_spread", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fragment(path, label, **tuned):
    lines = [f"[controllers.{label}]", 'type = "pd"', f"[controllers.{label}.tuned]"]
    lines += [f"{k} = {v!r}".replace("'", '"') for k, v in tuned.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_fragments_pool_by_sampler_seed_and_the_ranking_says_when_gaps_are_luck(tmp_path):
    m = _module()
    files = [
        _fragment(tmp_path / "a0.toml", "a", error_mm=2.0, sampler_seed=0),
        _fragment(tmp_path / "a12.toml", "a", error_mm=1.9, sampler_seed=1,
                  repeat_sampler_seeds=[0, 1, 2], repeat_errors_mm=[2.5, 1.9, 2.1]),
        _fragment(tmp_path / "b.toml", "b", error_mm=2.05, sampler_seed=0,
                  repeat_sampler_seeds=[0, 1], repeat_errors_mm=[2.05, 2.15]),
        _fragment(tmp_path / "c.toml", "c", error_mm=3.0, sampler_seed=0),
    ]
    rows = m.table(files).splitlines()[2:]
    # a: seed 0 from its first file (2.0, not the repeat's 2.5), then 1.9 and 2.1:
    # mean 2.0, SD 0.1 (by hand), range 1.9 to 2.1, overlapping b's 2.05 to 2.15.
    assert rows[0] == ("| 1 | a | 0, 1, 2 | 2.000, 1.900, 2.100 | 2.000 ± 0.100 | "
                       "1.900 to 2.100 | no (ranges overlap) |")
    assert rows[1].startswith("| 2 | b | 0, 1 | 2.050, 2.150 | 2.100 ± 0.071 |")
    assert rows[1].endswith("| yes |")  # c's 3.0 lies beyond b's 2.15
    assert rows[2] == "| 3 | c | 0 | 3.000 | 3.000 ± - | 3.000 to 3.000 | - |"

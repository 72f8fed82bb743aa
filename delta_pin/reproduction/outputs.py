"""What ``delta-pin reproduce`` writes: Figs. 4-9, metrics.json, the reports, the runs."""

from __future__ import annotations

import json
from pathlib import Path

from ..exceptions import ParameterError
from ..reports.animation import write_animation
from ..simulation.result import json_default
from .figures import write_paper_figures
from .report import write_reports
from .scenario import ANIMATION_FILE, Reproduction


def write_reproduction(rep: Reproduction, out: str | Path,
                       command: str = "delta-pin reproduce") -> list[Path]:
    """Figures, ``metrics.json``, ``report.md``, ``report.html`` and the runs' data.

    ``command`` is the command line the report names as its origin.

    Raises:
        ParameterError: when ``out`` is a file, before anything is written.

    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError("out", str(out), "a folder to write into (this is a file)")
    out.mkdir(parents=True, exist_ok=True)
    paths = write_paper_figures(rep, out)
    metrics = out / "metrics.json"
    metrics.write_text(json.dumps(rep.metrics_json(), indent=2, default=json_default) + "\n")
    paths.append(metrics)
    for name, rec in rep.runs.items():
        paths += list(rec.result.save(out / "runs" / name))
    view = None
    if "virtual_sensor" in rep.runs:  # example inputs for `delta-pin validate`, and a view
        result = rep.runs["virtual_sensor"].result
        model = result.plant_model()
        paths.append(result.write_joint_log(out / "runs" / "virtual_sensor_log.csv"))
        paths.append(result.write_joint_bag(out / "runs" / "virtual_sensor_log.mcap",
                                            model.actuated_names))
        view = write_animation(result, model, out / ANIMATION_FILE,
                               label="virtual sensor, the paper's scenario")
        paths.append(view)
    paths += write_reports(rep, out, command, view=None if view is None else view.name)
    return paths


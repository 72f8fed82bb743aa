"""The comparison study under parameter mismatch: its file, tasks, runs and report.

:mod:`.config` reads a study file (with :mod:`.trajectory_tables`, :mod:`.factor_tables`,
:mod:`.includes`), :mod:`.sweeps` declares the factors, :mod:`.tasks` makes the grid's
tasks, :mod:`.execute` runs one, :mod:`.runner` runs them all (:mod:`.executors`,
:mod:`.records`) and :mod:`.report` writes what they found.
"""

from .config import CONTROLLERS, SWEEP_KINDS, ConfigError, StudyConfig, load_config, parse_config
from .execution import execute
from .report import write_study_report
from .runner import run_study
from .tasks import RunTask, count_tasks, expand, iter_tasks

__all__ = ["CONTROLLERS", "SWEEP_KINDS", "ConfigError", "RunTask", "StudyConfig", "count_tasks",
           "execute", "expand", "iter_tasks", "load_config", "parse_config", "run_study",
           "write_study_report"]

"""The comparison study under parameter mismatch: config, grid, runner, report."""

from .config import CONTROLLERS, SWEEP_KINDS, ConfigError, StudyConfig, load_config, parse_config
from .grid import RunTask, count_tasks, execute, expand, iter_tasks
from .report import write_study_report
from .runner import run_study

__all__ = ["CONTROLLERS", "SWEEP_KINDS", "ConfigError", "RunTask", "StudyConfig", "count_tasks",
           "execute", "iter_tasks",
           "expand", "load_config", "parse_config", "run_study", "write_study_report"]

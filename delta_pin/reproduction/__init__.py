"""The paper's scenario on the exact plant: its runs, Figs. 4-9 and the report."""

from ..controllers.catalogue import HIGH_KT
from .outputs import write_reproduction
from .scenario import MIN_DURATION_S, Reproduction, RunRecord, RunSpec, paper_runs, run_reproduction

__all__ = ["HIGH_KT", "MIN_DURATION_S", "Reproduction", "RunRecord", "RunSpec", "paper_runs",
           "run_reproduction", "write_reproduction"]

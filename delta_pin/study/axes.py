"""A study's axes: each a sweep of one factor or a grid of crossed factors, cell by cell."""

from __future__ import annotations

from dataclasses import dataclass

from .sweeps import SWEEPS

# A factor of a cell: (sweep kind, level, target "label.parameter" of a gain axis or "").
Factor = tuple[str, float, str]


@dataclass(frozen=True)
class Sweep:
    """One axis of the study: its name in run ids and its cells.

    Attributes:
        kind: the axis name (a sweep kind, ``gain-<label>-<parameter>`` or ``grid<i>``).
        levels: one number per cell: the level of a one-factor sweep, else the cell's index.
        jitter: the relative jitter of the mismatch draws (mass and inertia) [-].
        cells: per cell the factors it sets; empty for a one-factor sweep of ``kind``.
        labels: per cell its label in reports (empty: the level).
        meaning: the axis label in reports.

    """

    kind: str
    levels: tuple[float, ...]
    jitter: float = 0.05
    cells: tuple[tuple[Factor, ...], ...] = ()
    labels: tuple[str, ...] = ()
    meaning: str = ""

    def factors(self, index: int) -> tuple[Factor, ...]:
        """The factors of cell ``index``."""
        if self.cells:
            return self.cells[index]
        return ((self.kind, self.levels[index], ""),)

    def label(self, index: int) -> str:
        """Cell ``index`` in a report."""
        return self.labels[index] if self.labels else f"{self.levels[index]:g}"

    @property
    def is_grid(self) -> bool:
        """True for a ``[[grid]]`` of crossed factors."""
        return bool(self.cells) and bool(self.labels)

    @property
    def axis_label(self) -> str:
        """What the axis means (with units)."""
        return self.meaning or SWEEPS[self.kind].meaning

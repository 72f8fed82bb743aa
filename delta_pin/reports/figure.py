"""Figures without pyplot: no global state, no backend to choose, nothing done at import.

Library code draws on :class:`matplotlib.figure.Figure` objects directly (matplotlib's advice
for code that only writes files); :func:`subplots` is ``pyplot.subplots`` without the
pyplot state machine, so figures need no closing and a user's interactive backend is left
alone.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from ..io.files import write_with


def subplots(nrows: int = 1, ncols: int = 1, **kwargs: object):
    """``(figure, axes)`` as ``pyplot.subplots`` returns them; ``figsize`` in inches."""
    fig_keys = {k: kwargs.pop(k) for k in ("figsize", "layout", "dpi") if k in kwargs}
    fig = Figure(**fig_keys)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def save(fig: Figure, out: Path, name: str, formats: tuple[str, ...] = ("png", "pdf"),
         dpi: int = 120) -> list[Path]:
    """Lay out ``fig`` and write it as ``out/name.<format>`` for each format."""
    fig.tight_layout()
    return [save_as(fig, Path(out) / f"{name}.{fmt}", dpi) for fmt in formats]


def save_as(fig: Figure, path: Path, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (its format from the suffix).

    Whole or not at all, never through a link (:func:`delta_pin.io.files.write_with`).
    """
    fmt = Path(path).suffix.lstrip(".")
    return write_with(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt))

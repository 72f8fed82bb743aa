"""The visible-series check: a figure's every labelled series changes what it shows.

Each labelled line or collection is hidden in turn and the figure drawn again: the
pixels that change are the ones only that series put there. A series drawn under another
of the same shape, or off its axes, or in the background's colour, changes none.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg


def _pixels(fig) -> np.ndarray:
    """The figure's pixels, drawn without antialiasing.

    Antialiased, a line drawn twice darkens its own edges: a series drawn exactly over
    another of the same style would change those pixels when hidden, and pass.
    """
    artists = [a for ax in fig.axes for a in (*ax.lines, *ax.collections, *ax.patches)]
    before = [a.get_antialiased() for a in artists]
    for a in artists:
        a.set_antialiased(False)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    pixels = np.asarray(canvas.buffer_rgba())[..., :3].astype(int)
    for a, aa in zip(artists, before, strict=True):
        a.set_antialiased(aa)
    return pixels


def series(fig) -> list[tuple[str, list]]:
    """Every labelled series of ``fig`` (the legend's entries) with the artists drawing it.

    An error-bar plot is one series of several artists (points, bars, caps).
    """
    found = []
    for ax in fig.axes:
        for container in ax.containers:
            label = container.get_label()
            if label and not label.startswith("_"):
                parts = [a for a in container.get_children() if a is not None]
                found.append((label, parts))
        for artist in (*ax.lines, *ax.collections, *ax.patches):
            label = artist.get_label()
            if label and not label.startswith("_"):
                found.append((label, [artist]))
    return found


def hidden_pixels(fig) -> dict[str, int]:
    """For each labelled series, how many pixels change when it alone is hidden."""
    full = _pixels(fig)
    out = {}
    for label, artists in series(fig):
        for artist in artists:
            artist.set_visible(False)
        changed = np.any(np.abs(_pixels(fig) - full) > 24, axis=-1)
        for artist in artists:
            artist.set_visible(True)
        out[label if label not in out else f"{label} ({len(out)})"] = int(changed.sum())
    return out

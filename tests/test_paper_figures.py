"""Figs. 4-9 of the reproduction draw every series they declare, visibly (tests/_figures.py)."""

import pytest
from _figures import hidden_pixels

from delta_pin.reproduction import run_reproduction
from delta_pin.reproduction.figures import paper_figures

pytestmark = pytest.mark.slow  # every paper run, and each figure drawn once per series


@pytest.fixture(scope="module")
def figures():
    return paper_figures(run_reproduction(duration=1.0, progress=False))


EXPECTED = {
    "fig4": {"standard z2, no noise", "z2 as printed, noise on", "z2 as printed, no noise"},
    "fig5": {"z2 as printed, no noise", "standard z2, no noise", "z2 as printed, noise on"},
    "fig6": {"reference", "platform", "e1", "e2", "e3", "|p − p_d|"},
    "fig7": {"reference", "platform", "e1", "e2", "e3", "|p − p_d|"},
    "fig8": {f"k{i}, {kind}" for i in (1, 2, 3) for kind in ("every sample", "50 ms mean")},
    "fig9": {"reference", "platform", "e1", "e2", "e3", "|p − p_d|"},
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_series_of_a_paper_figure_is_visible(figures, name):
    shown = hidden_pixels(figures[name])
    names = {label.split(" (")[0] if label.endswith(")") and label[-2].isdigit() else label
             for label in shown}
    assert EXPECTED[name] <= names, shown
    assert min(shown.values()) > 30, shown


def test_fig8_gives_each_joint_and_each_kt_a_panel_of_its_own(figures):
    axes = figures["fig8"].axes
    assert len(axes) == 6
    for ax in axes:  # one joint per panel: its every-sample trace and its mean
        assert len({line.get_color() for line in ax.lines}) == 1

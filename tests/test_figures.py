"""Every figure kind of a study report draws every series it declares, visibly.

Each labelled series is hidden in turn and the figure drawn again (tests/_figures.py); a
series that changes no pixels is hidden under another, off its axes or not drawn.
"""

import numpy as np
import pytest
from _figures import hidden_pixels
from matplotlib.backends.backend_agg import FigureCanvasAgg

from delta_pin.study import parse_config, run_study, write_study_report

pytestmark = pytest.mark.slow  # a study is run and every figure drawn several times

STUDY = {
    "study": {"name": "figures", "duration": 0.3, "replicates": 3, "seed": 3,
              "tolerance_mm": 50.0, "controllers": ["pd_only", "virtual_sensor", "linear_eso"]},
    "nominal": {"noise_variance": 1e-3},
    "sweep": [{"kind": "mass", "levels": [-0.2, 0.0, 0.2]},  # continuous: lines and bands
              {"kind": "trajectory", "levels": [0, 1]}],  # categorical: dots and bars
}


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    """The report's figures as drawn, by file name (their saving replaced by a capture)."""
    import delta_pin.study.report as report
    import delta_pin.study.statistics_report as statistics_report

    captured = {}
    real = report.save

    def capture(fig, out, name, formats=("png",), dpi=110):
        captured[name] = fig
        return real(fig, out, name, formats, dpi)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(report, "save", capture)
        patch.setattr(statistics_report, "save", capture)
        config = parse_config(STUDY, "figures.toml")
        out = tmp_path_factory.mktemp("figures")
        write_study_report(run_study(config, out, progress=False), config, out)
    return captured


@pytest.mark.parametrize("name", ["error_mass", "error_trajectory", "cost", "profiles"])
def test_every_series_of_a_figure_kind_is_visible(figures, name):
    shown = hidden_pixels(figures[name])
    controllers = STUDY["study"]["controllers"]
    assert set(controllers) <= set(shown), shown  # every controller is a series
    assert min(shown.values()) > 30, shown


def test_a_categorical_factor_is_dots_with_no_line_across_categories(figures):
    ax = figures["error_trajectory"].axes[0]
    points = [c[0] for c in ax.containers if c.get_label() in STUDY["study"]["controllers"]]
    assert len(points) == 3
    assert all(line.get_linestyle() in ("None", "none", "") for line in points)


def _overlaps(boxes) -> list[tuple[int, int]]:
    return [(i, j) for i in range(len(boxes)) for j in range(i + 1, len(boxes))
            if boxes[i].overlaps(boxes[j])]


def test_the_heat_map_labels_are_readable_and_every_cell_is_named(figures):
    fig = figures["heatmap"]
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    ax = fig.axes[0]
    for labels in (ax.get_xticklabels(), ax.get_yticklabels()):
        boxes = [t.get_window_extent(renderer) for t in labels if t.get_text()]
        assert boxes and not _overlaps(boxes)
    assert [t.get_text() for t in ax.get_yticklabels()] == STUDY["study"]["controllers"]
    cells = ax.images[0].get_array()
    texts = [t for t in ax.texts if t.get_text()]
    assert len(texts) == int(np.isfinite(cells).sum()) == cells.size  # every cell has its value
    width = ax.get_window_extent(renderer).width / cells.shape[1]
    assert all(t.get_window_extent(renderer).width < width for t in texts)

"""process_bag's plan view readable for long tracks, one colour per source in both panels (issue 28
item 8): sins_ukf_ros.bags.plots on a drawn series (matplotlib, Agg)."""

from __future__ import annotations

import numpy as np
import pytest

from sins_ukf_ros.bags.plots import COLOURS, _trajectory_figure, plan_view_to_scale
from sins_ukf_ros.bags.report import SeriesRecorder


@pytest.mark.parametrize(("east_m", "north_m", "to_scale"), [
    (100.0, 60.0, True),     # a loop: to scale
    (1000.0, 250.0, True),   # 4:1, still readable to scale
    (1000.0, 20.0, False),   # a 1 km drive with a 20 m swerve: a sliver to scale
    (1000.0, 0.0, False),    # dead straight
    (0.0, 0.0, True),        # standing still
    (0.02, 0.001, False),    # centimetres of drift: the same rule
])
def test_the_plan_view_is_to_scale_only_when_its_extents_are_comparable(east_m, north_m, to_scale):
    t = np.linspace(0.0, 1.0, 50)
    xy = np.column_stack([east_m * t, north_m * np.sin(np.pi * t)])
    assert plan_view_to_scale(xy) is to_scale


def _series(east_m: float, north_m: float) -> SeriesRecorder:
    series = SeriesRecorder(True)
    t = np.linspace(0.0, 60.0, 200)
    track = np.column_stack([east_m * t / 60.0, north_m * np.sin(t / 10.0), 0.1 * t])
    series.t, series.p, series.sigma = list(t), [tuple(p) for p in track], [np.full(3, 0.5)] * len(t)
    series.truth_t, series.truth_p = list(t), list(track + 0.2)
    series.fixes_t, series.fixes_p = list(t[::10]), list(track[::10] + 1.0)
    return series


@pytest.mark.parametrize(("east_m", "equal"), [(1000.0, False), (80.0, True)])
def test_the_trajectory_figure_colours_each_source_alike_and_says_when_not_to_scale(east_m, equal):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_hex

    series = _series(east_m, 40.0 if equal else 10.0)
    t = np.array(series.t)
    fig = _trajectory_figure(plt, series, t - t[0], np.array(series.p), np.array(series.sigma), t[0])
    try:
        ax_xy, ax_z = fig.axes
        colours = [{line.get_label(): to_hex(line.get_color()) for line in ax.get_lines()}
                   for ax in (ax_xy, ax_z)]
        for label, key in (("estimate", "estimate"), ("truth", "truth"), ("GNSS fixes (raw)", "fixes")):
            assert colours[0][label] == colours[1][label] == to_hex(COLOURS[key]), (label, colours)
        assert (ax_xy.get_aspect() == 1.0) is equal
        assert ("NOT to the same scale" in ax_xy.get_title()) is not equal
    finally:
        plt.close(fig)

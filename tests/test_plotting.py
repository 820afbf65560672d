"""Behaviour of infocontrol.plotting: what is drawn, not only that a figure appears."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from infocontrol.plotting import plot_control_vs_learning, plot_learning_curves, plot_ranking


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_learning_curves_draw_the_mean_over_runs():
    values = np.random.default_rng(0).random((2, 5, 4))
    ds = xr.Dataset(
        {"mean_return": (("frame", "run", "checkpoint"), values)},
        coords={"frame": ["a", "b"], "step": ("checkpoint", [0, 10, 20, 30])},
    )
    ax = plot_learning_curves(ds, by="frame")
    assert [line.get_label() for line in ax.lines] == ["a", "b"]
    np.testing.assert_allclose(ax.lines[1].get_ydata(), values[1].mean(axis=0))
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), [0, 10, 20, 30])
    assert ax.get_xlabel() == "learning steps"


def test_ranking_bars_are_sorted_by_mean():
    ds = xr.Dataset(
        {"expected_mutual_information": (("action_set", "run"), [[0.5, 0.7], [1.0, 1.2]])},
        coords={"action_set": ["low", "high"]},
    )
    ax = plot_ranking(ds)
    heights = [p.get_height() for p in ax.patches]
    np.testing.assert_allclose(heights, [1.1, 0.6])
    assert [t.get_text() for t in ax.get_xticklabels()] == ["high", "low"]


def test_labels_of_coinciding_points_do_not_overlap():
    control = [(1.0, 0.01), (1.0005, 0.01), (2.0, 0.01)]
    learning = [(100.0, 5.0), (100.5, 5.0), (700.0, 5.0)]
    ax = plot_control_vs_learning(control, learning, labels=["a", "b", "c"])
    offsets = {t.get_text(): t.xyann for t in ax.texts}
    assert offsets["b"] == offsets["c"] == (4, 4)  # the higher of the pair, and a lone point
    assert offsets["a"][1] < offsets["b"][1]  # the lower of the tied pair is stacked below


def test_control_vs_learning_rejects_mismatched_input():
    with pytest.raises(ValueError, match="'control' and 'learning'"):
        plot_control_vs_learning([(1.0, 0.1)], [(1.0, 0.1), (2.0, 0.1)])
    with pytest.raises(ValueError, match="'labels'"):
        plot_control_vs_learning([(1.0, 0.1)], [(1.0, 0.1)], labels=["a", "b"])

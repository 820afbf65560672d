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


def _label_boxes(ax):
    from matplotlib.text import Text  # an annotation's own box, without its leader line

    ax.figure.canvas.draw()
    r = ax.figure.canvas.get_renderer()
    return {t.get_text(): Text.get_window_extent(t, r) for t in ax.texts}


def _overlap(a, b):
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_labels_of_coinciding_points_do_not_overlap():
    control = [(1.0, 0.01), (1.0005, 0.01), (2.0, 0.01)]
    learning = [(100.0, 5.0), (100.5, 5.0), (700.0, 5.0)]
    ax = plot_control_vs_learning(control, learning, labels=["a", "b", "c"])
    boxes = _label_boxes(ax)
    assert not _overlap(boxes["a"], boxes["b"])
    assert boxes["a"].y1 <= boxes["b"].y0  # the lower of the tied pair is stacked below


def test_long_labels_stay_inside_the_axes_and_apart():
    # The paper-scale plug-in panel: two close pairs, one of them at the right edge.
    control = [(1.5477, 0.0025), (1.5519, 0.0027), (1.5870, 0.0025), (1.5506, 0.0026),
               (1.6126, 0.0016), (1.6074, 0.0021)]  # fmt: skip
    learning = [(724.1, 1.6), (716.1, 4.9), (429.3, 7.3), (94.5, 1.5), (89.1, 3.6), (87.2, 1.2)]
    names = ["goal_hook_fixpoint", "disc_hook_goal", "disc_hook_fixpoint", "world",
             "centroid_fixpoint", "fixpoint_fixpoint"]  # fmt: skip
    _, ax = plt.subplots(figsize=(4.6, 3.8))
    plot_control_vs_learning(control, learning, labels=names, ax=ax)
    boxes = list(_label_boxes(ax).values())
    frame = ax.get_window_extent()
    for i, box in enumerate(boxes):
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 <= frame.y1
        assert not any(_overlap(box, other) for other in boxes[i + 1 :])


def test_control_vs_learning_rejects_mismatched_input():
    with pytest.raises(ValueError, match="'control' and 'learning'"):
        plot_control_vs_learning([(1.0, 0.1)], [(1.0, 0.1), (2.0, 0.1)])
    with pytest.raises(ValueError, match="'labels'"):
        plot_control_vs_learning([(1.0, 0.1)], [(1.0, 0.1)], labels=["a", "b"])

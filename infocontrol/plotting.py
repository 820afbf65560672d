"""Plots of control and learning results. matplotlib is imported lazily, inside each function.

Every function draws on ``ax`` (a new figure only when ``ax is None``) and returns the Axes; none
calls ``plt.show``, ``savefig`` or changes rcParams.
"""

from __future__ import annotations

import numpy as np


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def _mean_sem(da, dim):
    n = da.sizes[dim]
    mean = da.mean(dim)
    sem = da.std(dim, ddof=1) / np.sqrt(n) if n > 1 else mean * 0.0
    return mean, sem


def plot_learning_curves(ds, *, var="mean_return", by="action_set", run_dim="run", ax=None, **kw):
    """Mean learning curve (+- standard error over runs) of each member of ``by``.

    Parameters
    ----------
    ds : xarray.Dataset
        Holds ``var`` with dims (``by``, ``run_dim``, "checkpoint") and a coordinate "step" on
        "checkpoint" (environment steps at which the policy was evaluated) or, failing that, the
        checkpoint index is used as abscissa.
    var : str
        The variable to plot, e.g. "mean_return" (the paper's <R>) or "success_rate".
    by : str
        One line per value of this dimension (e.g. "action_set" or "frame").
    run_dim : str
        The dimension averaged over; the band is the standard error of the mean.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; a new figure is made when None.
    **kw
        Passed to ``Axes.plot``.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import numpy as np, xarray as xr, matplotlib
    >>> matplotlib.use("Agg")
    >>> ds = xr.Dataset({"mean_return": (("action_set", "run", "checkpoint"),
    ...                                  np.random.default_rng(0).random((2, 3, 4)))},
    ...                 coords={"action_set": ["a", "b"], "step": ("checkpoint", [0, 10, 20, 30])})
    >>> ax = plot_learning_curves(ds)
    >>> len(ax.lines)
    2
    """
    ax = _axes(ax)
    da = ds[var]
    x = ds["step"].values if "step" in ds.coords else np.arange(da.sizes["checkpoint"])
    for label in da[by].values:
        mean, sem = _mean_sem(da.sel({by: label}), run_dim)
        (line,) = ax.plot(x, mean.values, label=str(label), **kw)
        ax.fill_between(
            x,
            (mean - sem).values,
            (mean + sem).values,
            alpha=0.2,
            color=line.get_color(),
            linewidth=0,
        )
    ax.set_xlabel("learning steps" if "step" in ds.coords else "checkpoint")
    ax.set_ylabel(da.attrs.get("long_name", var))
    ax.legend(fontsize="small")
    return ax


def plot_control_vs_learning(control, learning, *, labels=None, ax=None, **kw):
    """Scatter of control information against learning performance, with error bars.

    Parameters
    ----------
    control, learning : sequence of (mean, sem) pairs, or two arrays of shape (n, 2)
        One point per action set: x = control information (nats), y = learning score
        (e.g. R_global).
    labels : sequence of str, optional
        Annotates each point.
    ax : matplotlib.axes.Axes, optional
    **kw
        Passed to ``Axes.errorbar``.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> ax = plot_control_vs_learning([(1.8, 0.01), (1.7, 0.01)], [(1100, 30), (130, 9)],
    ...                               labels=["dhg", "world"])
    >>> len(ax.texts)
    2
    """
    ax = _axes(ax)
    c = np.asarray(control, dtype=float).reshape(-1, 2)
    r = np.asarray(learning, dtype=float).reshape(-1, 2)
    if c.shape != r.shape:
        raise ValueError(
            f"'control' and 'learning' must describe the same action sets; got {len(c)} and "
            f"{len(r)} points."
        )
    if labels is not None and len(labels) != len(c):
        raise ValueError(f"'labels' must have one entry per point ({len(c)}); got {len(labels)}.")
    kw = {"fmt": "o", "capsize": 3, **kw}
    ax.errorbar(c[:, 0], r[:, 0], xerr=c[:, 1], yerr=r[:, 1], **kw)
    if labels is not None:
        _place_labels(ax, c[:, 0], r[:, 0], [str(label) for label in labels])
    ax.set_xlabel("expected mutual information M [nats]")
    ax.set_ylabel("learning performance")
    return ax


def _place_labels(ax, x, y, labels, fontsize="small"):
    """Annotate points with labels that stay inside the axes and never overlap.

    A label goes right of its point in the left half of the axes and left of it in the right
    half (so it never runs past the frame); labels are spread vertically at least one line
    apart and start beyond any point on their line (a thin line then joins a moved label to
    its point).
    """
    from matplotlib.font_manager import FontProperties

    ax.margins(0.1, 0.12)
    ax.autoscale_view()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fx = (np.asarray(x) - x0) / ((x1 - x0) or 1.0)
    fy = (np.asarray(y) - y0) / ((y1 - y0) or 1.0)
    size_pt = FontProperties(size=fontsize).get_size_in_points()
    height_px = max(ax.get_window_extent().height, 1.0)
    gap = 1.35 * size_pt * ax.figure.dpi / 72 / height_px  # one line, in axes fraction
    ty = fy.copy()
    right = fx > 0.5
    # Every label on its own line (left and right labels of a close pair would meet).
    idx = [int(i) for i in np.argsort(-fy, kind="stable")]
    for prev, i in zip(idx, idx[1:], strict=False):  # top down: push each below the last
        ty[i] = min(ty[i], ty[prev] - gap)
    floor = 0.5 * gap
    for i in idx[::-1]:  # bottom up: back inside the axes
        ty[i] = max(ty[i], floor)
        floor = ty[i] + gap
    for i, label in enumerate(labels):
        # Start beyond every point that shares the label's line on its side (a close pair).
        band = np.abs(fy - ty[i]) < 0.6 * gap  # the point would sit inside the text
        if right[i]:
            tx = min(fx[band & (fx <= fx[i]) & (fx > fx[i] - 0.3)], default=fx[i]) - 0.025
        else:
            tx = max(fx[band & (fx >= fx[i]) & (fx < fx[i] + 0.3)], default=fx[i]) + 0.025
        moved = abs(ty[i] - fy[i]) > 0.25 * gap or abs(tx - fx[i]) > 0.03
        ax.annotate(
            label,
            (x[i], y[i]),
            xytext=(tx, ty[i]),
            textcoords="axes fraction",
            ha="right" if right[i] else "left",
            va="center",
            fontsize=fontsize,
            arrowprops=dict(arrowstyle="-", lw=0.5, color="0.5") if moved else None,
        )


def plot_ranking(
    ds, *, var="expected_mutual_information", dim="action_set", run_dim="run", ax=None, **kw
):
    """Bar chart of a control measure per action set: mean +- standard error over runs.

    Parameters
    ----------
    ds : xarray.Dataset
        Holds ``var`` with dims (``dim``, ``run_dim``), as returned by ``rank_action_sets``.
    ax : matplotlib.axes.Axes, optional
    **kw
        Passed to ``Axes.bar``.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import numpy as np, xarray as xr, matplotlib
    >>> matplotlib.use("Agg")
    >>> ds = xr.Dataset({"expected_mutual_information": (("action_set", "run"),
    ...                  np.array([[1.0, 1.1], [0.5, 0.6]]))},
    ...                 coords={"action_set": ["a", "b"]})
    >>> len(plot_ranking(ds).patches)
    2
    """
    ax = _axes(ax)
    mean, sem = _mean_sem(ds[var], run_dim)
    order = np.argsort(-mean.values)
    names = [str(v) for v in mean[dim].values[order]]
    ax.bar(names, mean.values[order], yerr=sem.values[order], capsize=3, **kw)
    ax.set_ylabel(ds[var].attrs.get("long_name", var))
    ax.tick_params(axis="x", rotation=30)
    return ax

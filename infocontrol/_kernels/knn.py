"""Counting kernels of the k-nearest-neighbour control information (numba, private).

A static KD-tree over the points of one exact-match group (median splits on the widest
dimension, a bounding box per node and, per node, how many of its points carry each label).
The count kernel answers, for every query point, how many tree points lie strictly inside the
max-norm ball (an axis-aligned box) of the query's own radius, and how many of those share the
query's label: nodes inside the box add their totals without visiting their points, nodes
outside it are skipped. Memory is linear in the points (the per-node label histogram has
n_nodes x n_labels entries with n_nodes <= 4 n / leaf_size + 3).
"""

import numpy as np
from numba import njit

from infocontrol._kernels import JIT


@njit(**JIT)
def build_tree(X, labels, n_labels, leaf_size):
    """KD-tree over the rows of X (float64[:, ::1]) with labels in [0, n_labels).

    Returns (points, point_labels, start, stop, left, lo, hi, hist): the rows reordered so that
    node ``v`` holds points[start[v]:stop[v]]; ``left[v]`` is its first child (the second is
    ``left[v] + 1``) or -1 for a leaf; lo/hi its bounding box; hist[v, c] its points of label c.
    """
    n, d = X.shape
    max_nodes = 4 * (n // leaf_size) + 3
    order = np.arange(n)
    start = np.empty(max_nodes, dtype=np.int64)
    stop = np.empty(max_nodes, dtype=np.int64)
    left = np.full(max_nodes, -1, dtype=np.int64)
    lo = np.empty((max_nodes, d))
    hi = np.empty((max_nodes, d))
    start[0] = 0
    stop[0] = n
    n_nodes = 1
    stack = np.empty(max_nodes, dtype=np.int64)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        v = stack[top]
        a, b = start[v], stop[v]
        for t in range(d):
            lo[v, t] = np.inf
            hi[v, t] = -np.inf
        for j in range(a, b):
            row = order[j]
            for t in range(d):
                x = X[row, t]
                if x < lo[v, t]:
                    lo[v, t] = x
                if x > hi[v, t]:
                    hi[v, t] = x
        if b - a <= leaf_size:
            continue
        dim = 0
        width = -1.0
        for t in range(d):
            if hi[v, t] - lo[v, t] > width:
                width = hi[v, t] - lo[v, t]
                dim = t
        if width <= 0.0:  # identical points: one leaf
            continue
        seg = order[a:b]
        values = np.empty(b - a)
        for j in range(b - a):
            values[j] = X[seg[j], dim]
        order[a:b] = seg[np.argsort(values, kind="mergesort")]
        mid = (a + b) // 2
        c = n_nodes
        left[v] = c
        start[c], stop[c] = a, mid
        start[c + 1], stop[c + 1] = mid, b
        n_nodes += 2
        stack[top] = c
        stack[top + 1] = c + 1
        top += 2
    points = np.empty((n, d))
    point_labels = np.empty(n, dtype=np.int64)
    for j in range(n):
        points[j] = X[order[j]]
        point_labels[j] = labels[order[j]]
    hist = np.zeros((n_nodes, n_labels), dtype=np.int64)
    for v in range(n_nodes):
        for j in range(start[v], stop[v]):
            hist[v, point_labels[j]] += 1
    return (
        points,
        point_labels,
        start[:n_nodes].copy(),
        stop[:n_nodes].copy(),
        left[:n_nodes].copy(),
        lo[:n_nodes].copy(),
        hi[:n_nodes].copy(),
        hist,
    )


@njit(**JIT)
def count_in_boxes(tree, queries, query_labels, radii, out_all, out_same, first, last):
    """For queries[first:last]: tree points strictly within ``radii`` in the max norm.

    ``out_all[i]`` counts them all, ``out_same[i]`` those with label ``query_labels[i]``
    (a query point that is itself in the tree counts itself).
    """
    points, point_labels, start, stop, left, lo, hi, hist = tree
    d = points.shape[1]
    stack = np.empty(256, dtype=np.int64)
    for i in range(first, last):
        r = radii[i]
        lab = query_labels[i]
        n_all = 0
        n_same = 0
        stack[0] = 0
        top = 1
        while top > 0:
            top -= 1
            v = stack[top]
            outside = False
            inside = True
            # differences, as in the leaf test, so that rounding cannot disagree with it
            for t in range(d):
                q = queries[i, t]
                if lo[v, t] - q >= r or q - hi[v, t] >= r:
                    outside = True
                    break
                if q - lo[v, t] >= r or hi[v, t] - q >= r:
                    inside = False
            if outside:
                continue
            if inside:
                n_all += stop[v] - start[v]
                n_same += hist[v, lab]
                continue
            if left[v] < 0:
                for j in range(start[v], stop[v]):
                    within = True
                    for t in range(d):
                        if abs(points[j, t] - queries[i, t]) >= r:
                            within = False
                            break
                    if within:
                        n_all += 1
                        if point_labels[j] == lab:
                            n_same += 1
                continue
            stack[top] = left[v]
            stack[top + 1] = left[v] + 1
            top += 2
        out_all[i] = n_all
        out_same[i] = n_same


@njit(**JIT)
def digamma_int(n):
    """psi(n) for integer n >= 1: -gamma + sum_{j<n} 1/j, asymptotic series above 64."""
    if n < 64:
        acc = -0.5772156649015329
        for j in range(1, n):
            acc += 1.0 / j
        return acc
    x = float(n)
    inv2 = 1.0 / (x * x)
    return (
        np.log(x)
        - 0.5 / x
        - inv2 * (1.0 / 12 - inv2 * (1.0 / 120 - inv2 * (1.0 / 252 - inv2 * (1.0 / 240))))
    )


@njit(**JIT)
def frenzel_pompe_terms(k, m, n_same_state, n_state):
    """Per-point psi(k_i) - psi(m_i) - psi(n_{a,s,i}) + psi(n_{s,i}) (all counts include i)."""
    out = np.empty(k.size)
    for i in range(k.size):
        out[i] = (
            digamma_int(k[i])
            - digamma_int(m[i])
            - digamma_int(n_same_state[i])
            + digamma_int(n_state[i])
        )
    return out

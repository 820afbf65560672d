"""Counting kernels of the k-nearest-neighbour control information (numba, private).

A static KD-tree over the samples of one exact-match group of states, split on the state
columns only (median splits on the widest one, a bounding box per node on those columns and, per
node, how many of its points carry each action); the displacement columns ride along with their
rows. The count kernel answers, for every sample in the tree, the three Frenzel-Pompe counts in
one traversal: the samples strictly inside the max-norm ball of its own radius projected on the
state (an axis-aligned box: nodes inside it add their totals without visiting their points,
nodes outside it are skipped), those of its action, and, among them, those of its categories of
(s, s') whose displacement is within the radius too (the joint ball lies in the projection's
cylinder, so they are found by checking the displacement of the points already inside). Memory
is linear in the points (the per-node label histogram has n_nodes x n_labels entries with
n_nodes <= 4 n / leaf_size + 3).
"""

import numpy as np
from numba import njit

from infocontrol._kernels import JIT


@njit(**JIT)
def build_tree(X, n_split, labels, n_labels, groups, leaf_size):
    """KD-tree over the rows of X (float64[:, ::1]), split on its first ``n_split`` columns.

    The other columns (the displacement) ride along with their rows; every node has a
    bounding box on all columns. ``labels`` (the action, in [0, n_labels)) are counted per node;
    ``groups`` (the categories of (s, s'), any int64) are only recorded as a node's single
    group, or -1 if it holds several. Returns (points, point_labels, point_groups, order,
    start, stop, left, lo, hi, hist, pure): the rows reordered, ``points = X[order]``, so that
    node ``v`` holds points[start[v]:stop[v]]; ``left[v]`` is its first child (the second is
    ``left[v] + 1``) or -1 for a leaf; lo/hi its bounding box; hist[v, c] its points of label
    c; pure[v] its group or -1.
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
        for t in range(n_split):
            if hi[v, t] - lo[v, t] > width:
                width = hi[v, t] - lo[v, t]
                dim = t
        if width <= 0.0:  # identical states: one leaf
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
    point_groups = np.empty(n, dtype=np.int64)
    for j in range(n):
        points[j] = X[order[j]]
        point_labels[j] = labels[order[j]]
        point_groups[j] = groups[order[j]]
    hist = np.zeros((n_nodes, n_labels), dtype=np.int64)
    pure = np.empty(n_nodes, dtype=np.int64)
    for v in range(n_nodes):
        pure[v] = point_groups[start[v]]
        for j in range(start[v], stop[v]):
            hist[v, point_labels[j]] += 1
            if point_groups[j] != pure[v]:
                pure[v] = -1
    return (
        points,
        point_labels,
        point_groups,
        order,
        start[:n_nodes].copy(),
        stop[:n_nodes].copy(),
        left[:n_nodes].copy(),
        lo[:n_nodes].copy(),
        hi[:n_nodes].copy(),
        hist,
        pure,
    )


@njit(**JIT)
def _box(lo, hi, v, q, r, first, last):
    """Node v against the box of half-width r around q on columns [first, last): 0 outside,
    1 overlapping, 2 inside. Differences, as in the point test, so rounding cannot disagree."""
    inside = True
    for t in range(first, last):
        if lo[v, t] - q[t] >= r or q[t] - hi[v, t] >= r:
            return 0
        if q[t] - lo[v, t] >= r or hi[v, t] - q[t] >= r:
            inside = False
    return 2 if inside else 1


@njit(**JIT)
def _within(points, j, q, r, first, last):
    """Whether point j is strictly within r of q on columns [first, last) (no early exit)."""
    within = True
    for t in range(first, last):
        within &= abs(points[j, t] - q[t]) < r
    return within


@njit(**JIT)
def count_balls(tree, n_split, rows, radii, out_joint, out_all, out_same, first, last):
    """The three Frenzel-Pompe counts of the tree's own points ``rows[first:last]``.

    For the point at tree position ``row = rows[i]`` and radius ``r = radii[i]``, with counts
    that include the point itself and use strict inequalities in the max norm:
    ``out_all[i]``: points within r on the first ``n_split`` columns (the state ball);
    ``out_same[i]``: those with the point's label; ``out_joint[i]``: those with the point's
    group that are also within r on the other columns (the joint ball). One traversal serves
    all three: the joint ball is a subset of the state ball, so below a node inside the state
    ball only the other columns are tested, node by node (a node of one group inside the
    joint box adds its size). The point tests have no early exit (faster here).
    """
    points, point_labels, point_groups, _, start, stop, left, lo, hi, hist, pure = tree
    d = points.shape[1]
    stack = np.empty(256, dtype=np.int64)
    inner = np.empty(256, dtype=np.int64)
    q = np.empty(d)
    for i in range(first, last):
        row = rows[i]
        r = radii[i]
        for t in range(d):
            q[t] = points[row, t]
        lab = point_labels[row]
        grp = point_groups[row]
        n_joint = 0
        n_all = 0
        n_same = 0
        stack[0] = 0
        top = 1
        while top > 0:
            top -= 1
            v = stack[top]
            where = _box(lo, hi, v, q, r, 0, n_split)
            if where == 0:
                continue
            if where == 2:
                n_all += stop[v] - start[v]
                n_same += hist[v, lab]
                # the joint ball below v: only the displacement columns decide
                inner[0] = v
                n_inner = 1
                while n_inner > 0:
                    n_inner -= 1
                    u = inner[n_inner]
                    if pure[u] >= 0 and pure[u] != grp:
                        continue
                    where = _box(lo, hi, u, q, r, n_split, d)
                    if where == 0:
                        continue
                    if where == 2 and pure[u] == grp:
                        n_joint += stop[u] - start[u]
                        continue
                    if left[u] < 0:
                        for j in range(start[u], stop[u]):
                            if point_groups[j] == grp:
                                n_joint += _within(points, j, q, r, n_split, d)
                        continue
                    inner[n_inner] = left[u]
                    inner[n_inner + 1] = left[u] + 1
                    n_inner += 2
                continue
            if left[v] < 0:
                for j in range(start[v], stop[v]):
                    if _within(points, j, q, r, 0, n_split):
                        n_all += 1
                        n_same += point_labels[j] == lab
                        if point_groups[j] == grp:
                            n_joint += _within(points, j, q, r, n_split, d)
                continue
            stack[top] = left[v]
            stack[top + 1] = left[v] + 1
            top += 2
        out_joint[i] = n_joint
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

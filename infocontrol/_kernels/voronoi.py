"""Kernels of the Voronoi discretizer: k-means++ seeding on a KD-tree and bounded Lloyd steps.

Private: no validation here (``infocontrol.discretize`` validates and converts first). Arrays are
C-contiguous float64 (points, centres, bounds) and int64 (labels). No kernel allocates anything of
size n_samples x n_cells: memory stays linear in the data.
"""

import numpy as np
from numba import njit

from infocontrol._kernels import JIT


@njit(**JIT)
def node_boxes(X, n_start, n_stop):
    """Bounding box of the rows [n_start[b], n_stop[b]) of every node: row b holds the lower
    corner in its first d entries and the upper corner in its last d (one cache-friendly row)."""
    d = X.shape[1]
    box = np.empty((n_start.size, 2 * d))
    for b in range(n_start.size):
        for t in range(d):
            box[b, t] = X[n_start[b], t]
            box[b, d + t] = X[n_start[b], t]
        for i in range(n_start[b], n_stop[b]):
            for t in range(d):
                v = X[i, t]
                box[b, t] = min(box[b, t], v)
                box[b, d + t] = max(box[b, d + t], v)
    return box


@njit(**JIT)
def _box_distance2(X, i, box, b):
    """Squared distance from row i to the box of node b (0 inside)."""
    d = X.shape[1]
    acc = 0.0
    for t in range(d):
        v = X[i, t]
        # Branch-free distance to the interval [lo, hi]: the pruning tests run in tight loops.
        gap = max(max(box[b, t] - v, v - box[b, d + t]), 0.0)
        acc += gap * gap
    return acc


@njit(**JIT)
def _may_improve(X, p, box, b, max_dist):
    """Can row p be closer than sqrt(max_dist) to any row in the box of node b?"""
    return _box_distance2(X, p, box, b) < max_dist


@njit(**JIT)
def _improvement(X, p, dist, start, stop, apply, nearest, j):
    """Decrease of sum(dist[start:stop]) if p became seed j; applied in place when ``apply``."""
    d = X.shape[1]
    gain = 0.0
    for i in range(start, stop):
        # No early exit over the coordinates: with few of them the branch costs more than it saves.
        acc = 0.0
        for t in range(d):
            diff = X[i, t] - X[p, t]
            acc += diff * diff
        if acc < dist[i]:
            gain += dist[i] - acc
            if apply:
                dist[i] = acc
                nearest[i] = j
    return gain


@njit(**JIT)
def _leaf_sum_max(dist, start, stop):
    """Sum and maximum of dist[start:stop], in row order."""
    s, m = 0.0, 0.0
    for i in range(start, stop):
        s += dist[i]
        m = max(m, dist[i])
    return s, m


@njit(**JIT)
def kmeanspp_seed(X, n_centers, first, uniforms, n_start, n_stop, n_right, max_depth):
    """Indices of ``n_centers`` greedy k-means++ seeds (D^2 sampling, Arthur & Vassilvitskii).

    The rows of ``X`` are in the leaf order of a binary space-partitioning tree (a KD-tree)
    whose nodes are given in pre-order: node b covers rows [n_start[b], n_stop[b]), its left
    child is b + 1 and its right child n_right[b] (-1 for a leaf); ``max_depth`` bounds the
    depth. Every node keeps a bounding box and the sum and maximum of the squared distances of
    its rows to their nearest seed, so D^2 sampling walks down the sums and a candidate seed
    only visits the boxes it can improve. ``first`` is the index of the first seed;
    ``uniforms[j, trial]`` in [0, 1) draws candidate ``trial`` of seed j; of the candidates, the
    one that lowers the potential most is kept (scikit-learn's greedy variant). All randomness
    comes from the caller. Memory O(n). Returns the seed indices (-1 from the first seed that
    found no point with positive distance left), the nearest seed (0..n_centers-1) of every
    row and the squared distance to it.
    """
    n, d = X.shape
    n_nodes = n_start.size
    n_trials = uniforms.shape[1]
    box = node_boxes(X, n_start, n_stop)
    dist = np.empty(n)
    nearest = np.zeros(n, dtype=np.int64)
    for i in range(n):
        acc = 0.0
        for t in range(d):
            diff = X[i, t] - X[first, t]
            acc += diff * diff
        dist[i] = acc
    node_sum = np.zeros(n_nodes)
    node_max = np.zeros(n_nodes)
    for b in range(n_nodes - 1, -1, -1):  # pre-order: children come after their parent
        r = n_right[b]
        if r < 0:
            node_sum[b], node_max[b] = _leaf_sum_max(dist, n_start[b], n_stop[b])
        else:
            node_sum[b] = node_sum[b + 1] + node_sum[r]
            node_max[b] = max(node_max[b + 1], node_max[r])
    # Depth-first, left child first: leaves are visited in row order, so the gains sum the
    # same way whatever the tree prunes.
    stack = np.empty(max_depth + 2, dtype=np.int64)
    touched = np.empty(n_nodes, dtype=np.int64)
    chosen = np.empty(n_centers, dtype=np.int64)
    chosen[0] = first
    for j in range(1, n_centers):
        total = node_sum[0]
        best, best_gain = -1, -1.0
        for trial in range(n_trials):
            if total <= 0.0:
                break
            target = uniforms[j, trial] * total
            b = 0
            while n_right[b] >= 0:
                if target >= node_sum[b + 1]:
                    target -= node_sum[b + 1]
                    b = n_right[b]
                else:
                    b += 1
            pick = n_stop[b] - 1
            for i in range(n_start[b], n_stop[b]):
                if target < dist[i]:
                    pick = i
                    break
                target -= dist[i]
            if dist[pick] <= 0.0:
                # Rounding landed on an existing seed: take the farthest row of the leaf.
                for i in range(n_start[b], n_stop[b]):
                    if dist[i] > dist[pick]:
                        pick = i
                if dist[pick] <= 0.0:
                    continue
            gain = 0.0
            stack[0] = 0
            top = 1
            while top:
                top -= 1
                b = stack[top]
                if not _may_improve(X, pick, box, b, node_max[b]):
                    continue
                r = n_right[b]
                if r < 0:
                    gain += _improvement(X, pick, dist, n_start[b], n_stop[b], False, nearest, j)
                else:
                    stack[top] = r
                    stack[top + 1] = b + 1
                    top += 2
            if gain > best_gain:
                best, best_gain = pick, gain
        if best < 0:
            # Every point coincides with a seed: fewer distinct points than seeds.
            chosen[j:] = -1
            return chosen, nearest, dist
        chosen[j] = best
        n_touched = 0
        stack[0] = 0
        top = 1
        while top:
            top -= 1
            b = stack[top]
            if not _may_improve(X, best, box, b, node_max[b]):
                continue
            r = n_right[b]
            if r < 0:
                if _improvement(X, best, dist, n_start[b], n_stop[b], True, nearest, j):
                    node_sum[b], node_max[b] = _leaf_sum_max(dist, n_start[b], n_stop[b])
            else:
                touched[n_touched] = b
                n_touched += 1
                stack[top] = r
                stack[top + 1] = b + 1
                top += 2
        # Children before parents: the reverse of the pre-order in which they were touched.
        for k in range(n_touched - 1, -1, -1):
            b = touched[k]
            r = n_right[b]
            node_sum[b] = node_sum[b + 1] + node_sum[r]
            node_max[b] = max(node_max[b + 1], node_max[r])
    return chosen, nearest, dist


@njit(**JIT)
def filter_candidates(
    X, centers, labels, upper, lower, drift, local_drift, list_radius, half_separation, start, stop
):
    """Move the bounds by the centre drifts, then return the points that may change cell.

    ``upper[i]`` bounds the distance to the own centre c from above (grows by drift[c];
    tightened in place to the exact distance when the cheap test fails). ``lower[i]`` bounds the
    distance to every other centre from below. Hamerly's update subtracts the largest drift of
    all centres, which with thousands of centres flags nearly every point; here a centre c'
    among the old neighbour list of c can have come closer by at most ``local_drift[c]`` (the
    largest drift in that list), and one outside the list was at least
    ``list_radius[c] - upper`` away and moved by at most the largest drift overall. A point
    with upper <= max(lower, half_separation[c]) keeps its label. Only rows [start, stop) are
    visited; returns their sorted indices.
    """
    d = X.shape[1]
    d_top = 0.0
    for c in range(drift.size):
        d_top = max(d_top, drift[c])
    flagged = np.empty(stop - start, dtype=np.int64)
    n_flagged = 0
    for i in range(start, stop):
        c = labels[i]
        outside = list_radius[c] - upper[i] - d_top
        upper[i] += drift[c]
        lower[i] = min(lower[i] - local_drift[c], outside)
        bound = lower[i]
        if half_separation[c] > bound:
            bound = half_separation[c]
        if upper[i] <= bound:
            continue
        acc = 0.0
        for t in range(d):
            diff = X[i, t] - centers[c, t]
            acc += diff * diff
        upper[i] = np.sqrt(acc)
        if upper[i] > bound:
            flagged[n_flagged] = i
            n_flagged += 1
    return flagged[:n_flagged].copy()


@njit(**JIT)
def cluster_sums(X, labels, n_centers):
    """Per-cell coordinate sums and counts (one pass; memory n_cells x n_features)."""
    n, d = X.shape
    sums = np.zeros((n_centers, d))
    counts = np.zeros(n_centers, dtype=np.int64)
    for i in range(n):
        c = labels[i]
        counts[c] += 1
        for t in range(d):
            sums[c, t] += X[i, t]
    return sums, counts


@njit(**JIT)
def squared_distance_to_assigned(X, centers, labels):
    """Squared Euclidean distance from every point to its assigned centre."""
    n, d = X.shape
    out = np.empty(n)
    for i in range(n):
        c = labels[i]
        acc = 0.0
        for t in range(d):
            diff = X[i, t] - centers[c, t]
            acc += diff * diff
        out[i] = acc
    return out


@njit(**JIT)
def _distance2(X, i, centers, c):
    """Squared distance from row i to centre c."""
    acc = 0.0
    for t in range(X.shape[1]):
        diff = X[i, t] - centers[c, t]
        acc += diff * diff
    return acc


@njit(**JIT)
def _tree_search(X, i, centers, tree, stack, bound, best, best_d, second):
    """Exact nearest centre of row i and a lower bound on the distance to every other centre,
    pruning a KD-tree over the centres with the distances already known (``best`` at
    ``best_d``, another centre at ``second``).

    ``tree`` is (box, start, stop, right, order): nodes in pre-order as in ``kmeanspp_seed``,
    over the centres ``order[start:stop]``, with boxes around their current positions. The
    nearer child is searched first; ``stack`` and ``bound`` are scratch space. Subtrees that
    cannot hold a nearer centre are skipped, and the nearest of their boxes bounds the rest.
    """
    box, start, stop, right, order = tree
    stack[0] = 0
    bound[0] = _box_distance2(X, i, box, 0)
    top = 1
    skipped = np.inf
    while top:
        top -= 1
        b = stack[top]
        if bound[top] >= best_d * best_d:
            skipped = min(skipped, bound[top])
            continue
        r = right[b]
        if r >= 0:
            near, far = b + 1, r
            d_near, d_far = _box_distance2(X, i, box, near), _box_distance2(X, i, box, far)
            if d_far < d_near:
                near, far, d_near, d_far = far, near, d_far, d_near
            stack[top], bound[top] = far, d_far
            stack[top + 1], bound[top + 1] = near, d_near
            top += 2
            continue
        for s in range(start[b], stop[b]):
            cc = order[s]
            if cc == best:  # a centre measured twice is harmless, the best one is not
                continue
            dd = np.sqrt(_distance2(X, i, centers, cc))
            if dd < best_d:
                second = best_d
                best, best_d = cc, dd
            elif dd < second:
                second = dd
    return best, best_d, min(second, np.sqrt(skipped))


@njit(**JIT)
def assign_with_neighbours(X, centers, points, labels, upper, lower, lists, tree):
    """Reassign ``points`` by searching only the centres near each point's own centre.

    For the point x in centre c (exact distance ``upper``), the nearest centre c* satisfies
    d(c, c*) <= 2 d(x, c), so only neighbours closer than 2 d(x, c) can win, and every centre
    beyond the list is at least radius[c] - d(x, c) away (``neighbours[c]``: the nearest other
    centres of c by increasing distance; ``radius[c]``: a lower bound on the distance from c to
    any centre outside its list). When that does not settle x, the few centres that moved most
    (``fast``) are measured exactly, and every other centre outside the list is at least
    radius_slow[c] - d(x, c) away; ``lists`` is (neighbours, neighbour_dist, radius, fast,
    radius_slow). Points still not settled get an exact search of ``tree`` (see
    ``_tree_search``). Labels and bounds are updated in place; returns the number of labels
    changed.
    """
    neighbours, neighbour_dist, radius, fast, radius_slow = lists
    m = neighbours.shape[1]
    stack = np.empty(tree[0].shape[0], dtype=np.int64)
    bound = np.empty(tree[0].shape[0])
    n_changed = 0
    for k in range(points.size):
        i = points[k]
        c = labels[i]
        u = upper[i]
        # Squared distances in the scans: one square root per point, not per centre.
        best, best2, second2 = c, u * u, np.inf
        cut = np.inf
        for j in range(m):
            if neighbour_dist[c, j] >= 2.0 * u:
                # Sorted rows: this and every further listed centre is at least u away.
                cut = neighbour_dist[c, j] - u
                break
            cc = neighbours[c, j]
            acc = _distance2(X, i, centers, cc)
            if acc < best2:
                second2 = best2
                best, best2 = cc, acc
            elif acc < second2:
                second2 = acc
        rest = min(radius[c] - u, cut)
        best_d = u if best == c else np.sqrt(best2)
        if best_d > rest and fast.size:
            for cc in fast:
                if cc == best:  # a listed centre measured twice is harmless, the best is not
                    continue
                acc = _distance2(X, i, centers, cc)
                if acc < best2:
                    second2 = best2
                    best, best2 = cc, acc
                elif acc < second2:
                    second2 = acc
            rest = min(radius_slow[c] - u, cut)
            best_d = u if best == c else np.sqrt(best2)
        second = np.sqrt(second2)
        if best_d > rest:
            best, best_d, second = _tree_search(
                X, i, centers, tree, stack, bound, best, best_d, second
            )
            rest = np.inf
        if best != c:
            n_changed += 1
        labels[i] = best
        upper[i] = best_d
        lower[i] = min(second, rest)
    return n_changed


@njit(**JIT)
def refresh_neighbour_distances(centers, neighbours, neighbour_dist):
    """Recompute the distances of each centre's listed neighbours and re-sort every row."""
    k, m = neighbours.shape
    d = centers.shape[1]
    for c in range(k):
        for j in range(m):
            cc = neighbours[c, j]
            acc = 0.0
            for t in range(d):
                diff = centers[c, t] - centers[cc, t]
                acc += diff * diff
            neighbour_dist[c, j] = np.sqrt(acc)
        for j in range(1, m):  # insertion sort: rows are nearly sorted already
            dj, nj = neighbour_dist[c, j], neighbours[c, j]
            t = j - 1
            while t >= 0 and neighbour_dist[c, t] > dj:
                neighbour_dist[c, t + 1] = neighbour_dist[c, t]
                neighbours[c, t + 1] = neighbours[c, t]
                t -= 1
            neighbour_dist[c, t + 1] = dj
            neighbours[c, t + 1] = nj

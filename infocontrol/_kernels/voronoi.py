"""Kernels of the Voronoi discretizer: k-means++ seeding and Hamerly-bounded Lloyd steps.

Private: no validation here (``infocontrol.discretize`` validates and converts first). Arrays are
C-contiguous float64 (points, centres, bounds) and int64 (labels). No kernel allocates anything of
size n_samples x n_cells: memory stays linear in the data.
"""

import numpy as np
from numba import njit

from infocontrol._kernels import JIT


@njit(**JIT)
def _bounding_spheres(X, starts, stops):
    """Centre and radius of the ball around each contiguous row range [starts[b], stops[b])."""
    d = X.shape[1]
    n_blocks = starts.size
    centre = np.zeros((n_blocks, d))
    radius = np.zeros(n_blocks)
    for b in range(n_blocks):
        m = stops[b] - starts[b]
        for i in range(starts[b], stops[b]):
            for t in range(d):
                centre[b, t] += X[i, t]
        for t in range(d):
            centre[b, t] /= m
        r = 0.0
        for i in range(starts[b], stops[b]):
            acc = 0.0
            for t in range(d):
                diff = X[i, t] - centre[b, t]
                acc += diff * diff
            if acc > r:
                r = acc
        radius[b] = np.sqrt(r)
    return centre, radius


@njit(**JIT)
def _may_improve(X, p, centre, radius, b, max_dist):
    """Can point p be closer than sqrt(max_dist) to any row of the ball b?"""
    acc = 0.0
    for t in range(X.shape[1]):
        diff = X[p, t] - centre[b, t]
        acc += diff * diff
    gap = np.sqrt(acc) - radius[b]
    return gap <= 0.0 or gap * gap < max_dist


@njit(**JIT)
def _improvement(X, p, dist, start, stop, apply, nearest, j):
    """Decrease of sum(dist[start:stop]) if p became seed j; applied in place when ``apply``."""
    d = X.shape[1]
    gain = 0.0
    for i in range(start, stop):
        di = dist[i]
        acc = 0.0
        for t in range(d):
            diff = X[i, t] - X[p, t]
            acc += diff * diff
            if acc >= di:
                break
        if acc < di:
            gain += di - acc
            if apply:
                dist[i] = acc
                nearest[i] = j
    return gain


@njit(**JIT)
def _ranges(n_items, fanout):
    """Start and stop of consecutive runs of ``fanout`` items."""
    n_runs = (n_items + fanout - 1) // fanout
    start = np.arange(n_runs) * fanout
    return start, np.minimum(start + fanout, n_items)


@njit(**JIT)
def _walk(target, sums, lo, hi):
    """Node in [lo, hi) where the running sum passes ``target``; returns (node, remainder)."""
    node = lo
    while node < hi - 1 and target >= sums[node]:
        target -= sums[node]
        node += 1
    return node, target


@njit(**JIT)
def _refresh(values, start, stop, sums, maxima, node, leaf):
    """Recompute the sum and maximum of a node from its children (never decremented)."""
    s, m = 0.0, 0.0
    for c in range(start, stop):
        if leaf:
            s += values[c]
            m = max(m, values[c])
        else:
            s += sums[c]
            m = max(m, maxima[c])
    return s, m


@njit(**JIT)
def kmeanspp_seed(X, n_centers, first, uniforms, b_start, b_stop, fanout):
    """Indices of ``n_centers`` greedy k-means++ seeds (D^2 sampling, Arthur & Vassilvitskii).

    ``X`` must be in a spatially coherent row order (the leaf order of a KD-tree): rows are
    cut into blocks [b_start[b], b_stop[b]) (the tree's leaves), consecutive blocks into groups
    and groups into super-groups of ``fanout`` each. Every node keeps a bounding ball and the
    sum and maximum of the squared distances to the nearest seed below it, so a new seed only
    visits the balls it can improve. ``first`` is the index of the first seed;
    ``uniforms[j, trial]`` in [0, 1) draws candidate ``trial`` of seed j; of the candidates, the
    one that lowers the potential most is kept (scikit-learn's greedy variant). All randomness
    comes from the caller. Memory O(n). Returns the seed indices (-1 from the first seed that
    found no point with positive distance left), the nearest seed (0..n_centers-1) of every
    row and the squared distance to it.
    """
    n, d = X.shape
    n_trials = uniforms.shape[1]
    g_start, g_stop = _ranges(b_start.size, fanout)
    s_start, s_stop = _ranges(g_start.size, fanout)
    b_centre, b_radius = _bounding_spheres(X, b_start, b_stop)
    g_rows = b_start[g_start], b_stop[g_stop - 1]
    g_centre, g_radius = _bounding_spheres(X, g_rows[0], g_rows[1])
    s_centre, s_radius = _bounding_spheres(X, g_rows[0][s_start], g_rows[1][s_stop - 1])
    n_b, n_g, n_s = b_start.size, g_start.size, s_start.size

    dist = np.empty(n)
    nearest = np.zeros(n, dtype=np.int64)
    for i in range(n):
        acc = 0.0
        for t in range(d):
            diff = X[i, t] - X[first, t]
            acc += diff * diff
        dist[i] = acc
    b_sum, b_max = np.zeros(n_b), np.zeros(n_b)
    g_sum, g_max = np.zeros(n_g), np.zeros(n_g)
    s_sum, s_max = np.zeros(n_s), np.zeros(n_s)
    for b in range(n_b):
        b_sum[b], b_max[b] = _refresh(dist, b_start[b], b_stop[b], b_sum, b_max, b, True)
    for g in range(n_g):
        g_sum[g], g_max[g] = _refresh(dist, g_start[g], g_stop[g], b_sum, b_max, g, False)
    for u in range(n_s):
        s_sum[u], s_max[u] = _refresh(dist, s_start[u], s_stop[u], g_sum, g_max, u, False)

    chosen = np.empty(n_centers, dtype=np.int64)
    chosen[0] = first
    for j in range(1, n_centers):
        total = s_sum.sum()
        best, best_gain = -1, -1.0
        for trial in range(n_trials):
            if total <= 0.0:
                break
            su, target = _walk(uniforms[j, trial] * total, s_sum, 0, n_s)
            g, target = _walk(target, g_sum, s_start[su], s_stop[su])
            b, target = _walk(target, b_sum, g_start[g], g_stop[g])
            pick = b_stop[b] - 1
            for i in range(b_start[b], b_stop[b]):
                if target < dist[i]:
                    pick = i
                    break
                target -= dist[i]
            if dist[pick] <= 0.0:
                # Rounding landed on an existing seed: take the farthest row of the block.
                for i in range(b_start[b], b_stop[b]):
                    if dist[i] > dist[pick]:
                        pick = i
                if dist[pick] <= 0.0:
                    continue
            gain = 0.0
            for su in range(n_s):
                if not _may_improve(X, pick, s_centre, s_radius, su, s_max[su]):
                    continue
                for g in range(s_start[su], s_stop[su]):
                    if not _may_improve(X, pick, g_centre, g_radius, g, g_max[g]):
                        continue
                    for b in range(g_start[g], g_stop[g]):
                        if _may_improve(X, pick, b_centre, b_radius, b, b_max[b]):
                            gain += _improvement(
                                X, pick, dist, b_start[b], b_stop[b], False, nearest, j
                            )
            if gain > best_gain:
                best, best_gain = pick, gain
        if best < 0:
            # Every point coincides with a seed: fewer distinct points than seeds.
            chosen[j:] = -1
            return chosen, nearest, dist
        chosen[j] = best
        for su in range(n_s):
            if not _may_improve(X, best, s_centre, s_radius, su, s_max[su]):
                continue
            for g in range(s_start[su], s_stop[su]):
                if not _may_improve(X, best, g_centre, g_radius, g, g_max[g]):
                    continue
                for b in range(g_start[g], g_stop[g]):
                    if _may_improve(X, best, b_centre, b_radius, b, b_max[b]):
                        if _improvement(X, best, dist, b_start[b], b_stop[b], True, nearest, j):
                            b_sum[b], b_max[b] = _refresh(
                                dist, b_start[b], b_stop[b], b_sum, b_max, b, True
                            )
                g_sum[g], g_max[g] = _refresh(dist, g_start[g], g_stop[g], b_sum, b_max, g, False)
            s_sum[su], s_max[su] = _refresh(dist, s_start[su], s_stop[su], g_sum, g_max, su, False)
    return chosen, nearest, dist


@njit(**JIT)
def filter_candidates(
    X, centers, labels, upper, lower, drift, local_drift, list_radius, half_separation
):
    """Move the bounds by the centre drifts, then return the points that may change cell.

    ``upper[i]`` bounds the distance to the own centre c from above (grows by drift[c];
    tightened in place to the exact distance when the cheap test fails). ``lower[i]`` bounds the
    distance to every other centre from below. Hamerly's update subtracts the largest drift of
    all centres, which with thousands of centres flags nearly every point; here a centre c'
    among the old neighbour list of c can have come closer by at most ``local_drift[c]`` (the
    largest drift in that list), and one outside the list was at least
    ``list_radius[c] - upper`` away and moved by at most the largest drift overall. A point
    with upper <= max(lower, half_separation[c]) keeps its label. Returns sorted indices.
    """
    n, d = X.shape
    d_top = 0.0
    for c in range(drift.size):
        d_top = max(d_top, drift[c])
    flagged = np.empty(n, dtype=np.int64)
    n_flagged = 0
    for i in range(n):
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
def assign_with_neighbours(
    X, centers, points, labels, upper, lower, neighbours, neighbour_dist, radius
):
    """Reassign ``points`` by searching only the centres near each point's own centre.

    For the point x in centre c (exact distance ``upper``), the nearest centre c* satisfies
    d(c, c*) <= 2 d(x, c), so only neighbours closer than 2 d(x, c) can win, and every centre
    beyond the list is at least radius[c] - d(x, c) away (``neighbours[c]``: the nearest other
    centres of c by increasing distance; ``radius[c]``: a lower bound on the distance from c to
    any centre outside its list). Points the list does not settle are
    flagged for an exact search.
    Labels and bounds are updated in place; returns (flagged mask over ``points``, labels
    changed).
    """
    d = X.shape[1]
    m = neighbours.shape[1]
    flagged = np.zeros(points.size, dtype=np.bool_)
    n_changed = 0
    for k in range(points.size):
        i = points[k]
        c = labels[i]
        r = c
        u = upper[i]
        best, best_d, second = c, u, np.inf
        rest = radius[r] - u
        for j in range(m):
            if neighbour_dist[r, j] >= 2.0 * u:
                # Sorted rows: this and every further listed centre is at least u away.
                rest = min(rest, neighbour_dist[r, j] - u)
                break
            cc = neighbours[r, j]
            acc = 0.0
            for t in range(d):
                diff = X[i, t] - centers[cc, t]
                acc += diff * diff
            dd = np.sqrt(acc)
            if dd < best_d:
                second = best_d
                best, best_d = cc, dd
            elif dd < second:
                second = dd
        if best_d > rest:
            flagged[k] = True
            continue
        if best != c:
            n_changed += 1
        labels[i] = best
        upper[i] = best_d
        lower[i] = min(second, rest)
    return flagged, n_changed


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

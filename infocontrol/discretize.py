"""Turn continuous states into integer cell labels: Voronoi cells (k-means) and a uniform grid.

The estimators take integer labels and know nothing of cells; this module knows nothing of
entropy. Both discretizers follow scikit-learn's ``KBinsDiscretizer(encode="ordinal")`` and
``KMeans``: ``transform`` gives an (n_samples, 1) int64 column (pipelines, ``set_output``,
``get_feature_names_out``), ``predict`` / ``fit_predict`` the same labels 1-D, and
``sklearn.utils.estimator_checks.check_estimator`` passes whole (tests/test_discretize.py).
"""

from __future__ import annotations

import numbers
import os
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.spatial import cKDTree
from sklearn.base import BaseEstimator, ClassNamePrefixFeaturesOutMixin, TransformerMixin
from sklearn.utils.validation import validate_data

from infocontrol._kernels import voronoi as _kern
from infocontrol._random import as_generator
from infocontrol._validation import check_finite_2d, check_float, check_int, check_not_masked
from infocontrol.exceptions import NotFittedError

__all__ = ["VoronoiDiscretizer", "GridDiscretizer"]

_OWNER = "VoronoiDiscretizer"
# Leaf size of the KD-tree the k-means++ seeding kernel prunes with (8-24 cost the same).
_SEED_LEAF = 16
# Nearest other centres searched per point before falling back to an exact KD-tree query.
_N_NEIGHBOURS = 48
# Neighbour lists are rebuilt once the centres have moved by this fraction of their radius.
_REFRESH = 0.2
# Centres that moved most since the lists were built, measured exactly instead of bounded.
_N_FAST = 16
_NO_CENTRES = np.zeros(0, dtype=np.int64)
# Fewest rows per thread: below this a thread's hand-off costs more than it saves.
_MIN_ROWS_PER_THREAD = 2048


class _RowChunks:
    """Run a kernel over contiguous chunks of rows on up to ``n_threads`` threads.

    The kernels release the GIL, each chunk writes only its own rows, and the results come back
    in chunk order: the outcome is the same for any number of threads. Threads live only as
    long as the ``with`` block, so none is left running when a process forks later.
    """

    def __init__(self, n_threads: int):
        self.n_threads = n_threads
        self._pool = None

    def __enter__(self):
        if self.n_threads > 1:
            self._pool = ThreadPoolExecutor(self.n_threads - 1)
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def map(self, kernel, n_rows: int, *args) -> list:
        """``[kernel(*args, start, stop) for each chunk]``, the first on the calling thread."""
        n_chunks = max(1, min(self.n_threads, n_rows // _MIN_ROWS_PER_THREAD))
        if n_chunks == 1 or self._pool is None:
            return [kernel(*args, 0, n_rows)]
        edges = np.linspace(0, n_rows, n_chunks + 1).astype(np.int64)
        rest = [
            self._pool.submit(kernel, *args, a, b)
            for a, b in zip(edges[1:-1], edges[2:], strict=True)
        ]
        return [kernel(*args, edges[0], edges[1])] + [f.result() for f in rest]


def _assign_chunk(X, centers, candidates, labels, upper, lower, lists, tree, start, stop):
    return _kern.assign_with_neighbours(
        X, centers, candidates[start:stop], labels, upper, lower, lists, tree
    )


def _resolve_n_jobs(n_jobs, owner: str = _OWNER) -> int:
    """Threads for ``n_jobs``: a positive int, or -1 for every core this process may use."""
    if (
        not isinstance(n_jobs, numbers.Integral)
        or isinstance(n_jobs, bool)
        or not (n_jobs == -1 or n_jobs >= 1)
    ):
        raise ValueError(
            f"The 'n_jobs' parameter of {owner} must be a positive int or -1 (every core). "
            f"Got {n_jobs!r} instead."
        )
    if n_jobs == -1:
        return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return int(n_jobs)


def _check_X(estimator, X, *, reset: bool) -> np.ndarray:
    """``X`` as C-contiguous float64 of shape (n_samples, n_features), with scikit-learn's own
    checks and messages: 1-D, empty, complex, sparse or non-finite input, and (``reset=False``)
    a number of features other than ``n_features_in_``."""
    check_not_masked(X, "X", owner=type(estimator).__name__)  # validate_data drops a mask
    X = validate_data(
        estimator, X, reset=reset, dtype=np.float64, accept_sparse=False, ensure_all_finite=True
    )
    return np.ascontiguousarray(X)


# Data whose largest magnitude lies outside [2**-400, 2**400] is fitted scaled by a power of two
# (exact: the same labels, and centres that are the same numbers times 2**k): squared distances
# of raw values near 1e154 overflow and those of values near 1e-170 underflow. Inside the
# range nothing is scaled, so ordinary results are unchanged bit for bit.
_SAFE_EXPONENT = 400
# A row farther than this many times the centres' reach from their mean is labelled by the
# exact identity |x - c|^2 - |x - m|^2 = |c - m|^2 - 2 (x - m).(c - m), divided by |x - m|:
# its direct squared distances would all round to the same number.
_FAR = 2.0**20
_FAR_BLOCK = 1 << 20  # entries of one block of far rows x centres


def _scale_exponent(X: np.ndarray) -> int:
    """0 for data inside the safe range, else k such that max |X| * 2**-k lies in [0.5, 1)."""
    top = float(np.abs(X).max()) if X.size else 0.0
    if top == 0.0 or 2.0**-_SAFE_EXPONENT <= top <= 2.0**_SAFE_EXPONENT:
        return 0
    return int(np.frexp(top)[1])


def _nearest_centres(tree: cKDTree, X_scaled: np.ndarray, X: np.ndarray, exponent: int):
    """Index of the nearest centre of ``tree`` (built on centres * 2**-exponent) for each row of
    ``X`` (given also as ``X_scaled`` = X * 2**-exponent, possibly inf where that overflows)."""
    centres = tree.data
    mid = centres.mean(axis=0)
    reach = float(np.sqrt(((centres - mid) ** 2).sum(axis=1)).max())
    with np.errstate(over="ignore", invalid="ignore"):
        far = ~(np.abs(X_scaled - mid).max(axis=1) <= _FAR * max(reach, np.finfo(float).tiny))
    if not far.any():
        return np.ascontiguousarray(tree.query(X_scaled, workers=-1)[1], dtype=np.int64)
    labels = np.empty(X.shape[0], dtype=np.int64)
    near = ~far
    if near.any():
        labels[near] = tree.query(X_scaled[near], workers=-1)[1]
    # Far rows: direction u and distance of x - m without overflow (halved, then normalised).
    half = X[far] / 2 - np.ldexp(mid, exponent) / 2
    big = np.abs(half).max(axis=1, keepdims=True)
    w = half / big
    norm = np.sqrt((w * w).sum(axis=1, keepdims=True))
    u = w / norm
    with np.errstate(over="ignore"):
        distance = np.ldexp(2.0 * big[:, 0] * norm[:, 0], -exponent)  # |x - m|, scaled units
    offsets = centres - mid
    spread = (offsets * offsets).sum(axis=1)
    step = max(1, _FAR_BLOCK // centres.shape[0])
    out = np.empty(u.shape[0], dtype=np.int64)
    for i in range(0, u.shape[0], step):
        score = spread[None, :] / distance[i : i + step, None] - 2.0 * (u[i : i + step] @ offsets.T)
        out[i : i + step] = np.argmin(score, axis=1)
    labels[far] = out
    return labels


class _CellLabels(ClassNamePrefixFeaturesOutMixin, TransformerMixin):
    """The scikit-learn face of a discretizer, as ``KBinsDiscretizer(encode="ordinal")`` and
    ``KMeans``: ``transform`` gives a 2-D (n_samples, 1) ordinal column (so a Pipeline can go on
    after it, and ``set_output`` works), ``predict`` the same labels 1-D."""

    @property
    def _n_features_out(self):
        return 1

    def _not_fitted(self, attribute: str) -> None:
        if not hasattr(self, attribute):
            name = type(self).__name__
            raise NotFittedError(
                f"This {name} instance is not fitted yet. Call 'fit' before using this estimator."
            )

    def transform(self, X):
        """Cell label of every row of ``X`` as an int64 column of shape (n_samples, 1)."""
        return self.predict(X)[:, None]

    def fit_predict(self, X, y=None):
        """Fit to ``X`` and return the cell labels of its rows, shape (n_samples,)."""
        return self.fit(X).predict(X)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        # The output is int64 cell labels whatever the input's float dtype: none is preserved.
        tags.transformer_tags.preserves_dtype = []
        return tags


def _categorical_mask(categorical, n_features: int, owner: str = _OWNER) -> np.ndarray:
    mask = np.zeros(n_features, dtype=bool)
    if categorical is None:
        return mask
    values = np.asarray(categorical)
    if values.size == 0:
        return mask
    if values.dtype == bool:
        if values.shape != (n_features,):
            raise ValueError(
                f"The 'categorical' parameter of {owner} must be a boolean mask of length "
                f"n_features={n_features} or a list of column indices. Got a mask of shape "
                f"{values.shape} instead."
            )
        return values.copy()
    if values.ndim != 1 or not np.issubdtype(values.dtype, np.integer):
        raise TypeError(
            f"The 'categorical' parameter of {owner} must be None, a list of column indices or "
            f"a boolean mask. Got {categorical!r} instead."
        )
    if values.size and (values.min() < -n_features or values.max() >= n_features):
        raise ValueError(
            f"The 'categorical' parameter of {owner} holds column indices outside "
            f"[0, {n_features}). Got {values.tolist()} instead."
        )
    mask[values] = True
    return mask


def _allocate_cells(group_sizes: np.ndarray, n_cells: int) -> np.ndarray:
    """Cells per group in proportion to its size (largest remainder), at least one each."""
    n_groups = group_sizes.size
    share = group_sizes / group_sizes.sum() * (n_cells - n_groups)
    alloc = 1 + np.floor(share).astype(np.int64)
    remainder = share - np.floor(share)
    # Stable order: ties go to the earlier group, so allocation is deterministic.
    for g in np.argsort(-remainder, kind="stable")[: n_cells - int(alloc.sum())]:
        alloc[g] += 1
    return alloc


def _tree_nodes(tree: cKDTree):
    """Nodes of a KD-tree in pre-order: row ranges (in the order of ``tree.indices``), the
    index of each right child (-1 for a leaf; the left child of node b is b + 1), and the
    depth of the tree."""
    starts, stops, rights = [], [], []
    depth = 0
    stack = [(tree.tree, -1, 0)]
    while stack:
        node, parent, level = stack.pop()
        index = len(starts)
        if parent >= 0:  # pushed as a right child: tell its parent where it went
            rights[parent] = index
        starts.append(node.start_idx)
        stops.append(node.end_idx)
        rights.append(-1)
        depth = max(depth, level)
        if node.split_dim != -1:
            stack.append((node.greater, index, level + 1))
            stack.append((node.lesser, -1, level + 1))
    return (
        np.asarray(starts, dtype=np.int64),
        np.asarray(stops, dtype=np.int64),
        np.asarray(rights, dtype=np.int64),
        depth,
    )


def _kmeans_plusplus(X: np.ndarray, n_cells: int, gen: np.random.Generator) -> np.ndarray:
    # Leaf order of a KD-tree makes consecutive rows neighbours, so the seeding kernel can skip
    # whole subtrees of rows that a new seed cannot bring closer.
    tree = cKDTree(X, leafsize=_SEED_LEAF, balanced_tree=False)
    order = tree.indices
    ordered = np.ascontiguousarray(X[order])
    n_start, n_stop, n_right, depth = _tree_nodes(tree)
    n_trials = 2 + int(np.log(n_cells))  # scikit-learn's greedy k-means++
    first = int(gen.integers(X.shape[0]))
    uniforms = gen.random((n_cells, n_trials))
    chosen, nearest, dist2 = _kern.kmeanspp_seed(
        ordered, n_cells, first, uniforms, n_start, n_stop, n_right, depth
    )
    if chosen[-1] < 0:
        n_distinct = np.unique(X, axis=0).shape[0]
        if n_distinct >= n_cells:
            raise ValueError(
                f"'X' has {n_distinct} distinct points, but fewer than n_cells={n_cells} of them "
                "are apart in float64 squared distances: some coordinates differ by less than "
                "~1e-154 of the largest one, and their squares vanish. Rescale those features."
            )
        raise ValueError(
            f"The 'n_cells' parameter of {_OWNER} must not exceed the number of distinct points "
            f"({n_distinct}). Got {n_cells} instead."
        )
    labels = np.empty(X.shape[0], dtype=np.int64)
    labels[order] = nearest
    distance = np.empty(X.shape[0])
    distance[order] = np.sqrt(dist2)
    return ordered[chosen], (labels, distance)


def _random_subset(X: np.ndarray, n_cells: int, gen: np.random.Generator) -> np.ndarray:
    distinct = np.unique(X, axis=0)
    if distinct.shape[0] < n_cells:
        raise ValueError(
            f"The 'n_cells' parameter of {_OWNER} must not exceed the number of distinct points "
            f"({distinct.shape[0]}). Got {n_cells} instead."
        )
    return distinct[np.sort(gen.choice(distinct.shape[0], size=n_cells, replace=False))], None


def _nearest_two(tree: cKDTree, X: np.ndarray, n_centers: int, workers: int):
    if n_centers == 1:
        d, i = tree.query(X, k=1, workers=workers)
        return i.astype(np.int64), d, np.full(X.shape[0], np.inf)
    d, i = tree.query(X, k=2, workers=workers)
    return np.ascontiguousarray(i[:, 0], dtype=np.int64), d[:, 0].copy(), d[:, 1].copy()


def _neighbour_lists(tree: cKDTree, centers: np.ndarray, workers: int):
    """Nearest other centres of every centre (by distance), and the radius the list covers."""
    m = min(centers.shape[0] - 1, _N_NEIGHBOURS)
    k = centers.shape[0]
    dist, index = tree.query(centers, k=m + 1, workers=workers)
    # Drop each centre itself by index, not by position: a coincident centre may come first.
    drop = index == np.arange(k)[:, None]
    drop[~drop.any(axis=1), -1] = True
    neighbours = np.ascontiguousarray(index[~drop].reshape(k, m), dtype=np.int64)
    neighbour_dist = np.ascontiguousarray(dist[~drop].reshape(k, m))
    # Every centre outside the list is at least as far as the last one queried; with every
    # other centre in the list, nothing lies outside it.
    radius = np.full(k, np.inf) if m == k - 1 else dist[:, -1]
    return neighbours, neighbour_dist, np.ascontiguousarray(radius)


def _lloyd(
    X: np.ndarray,
    centers: np.ndarray,
    max_iter: int,
    tol: float,
    assignment=None,
    chunks: _RowChunks | None = None,
):
    """Lloyd iterations with drift bounds and neighbour-list search; KD-tree only as fallback.

    ``assignment`` optionally gives (labels, distances) to the initial centres (the seeding
    computes them); ``chunks`` spreads the per-point steps over threads. Returns centres,
    labels, inertia, the number of iterations and the inertia after seeding and after each
    iteration. Labels always belong to the returned centres (every iteration ends with an
    assignment step).
    """
    chunks = _RowChunks(1) if chunks is None else chunks
    n_centers = centers.shape[0]
    centers = np.ascontiguousarray(centers, dtype=np.float64)
    tree = cKDTree(centers)
    if assignment is None:
        labels, upper, lower = _nearest_two(tree, X, n_centers, chunks.n_threads)
    else:
        labels, upper = assignment[0].copy(), assignment[1].copy()
        lower = np.zeros(X.shape[0])  # unknown: every point gets checked once
    if n_centers > 1:
        neighbours, neighbour_dist, list_radius = _neighbour_lists(tree, centers, chunks.n_threads)
        c_start, c_stop, c_right, _ = _tree_nodes(tree)
        c_order = tree.indices
        radius, list_centers = list_radius, centers
    path = [float(_kern.squared_distance_to_assigned(X, centers, labels).sum())]
    n_iter = 0
    for n_iter in range(1, max_iter + 1):  # noqa: B007 - n_iter is reported after the loop
        sums, counts = _kern.cluster_sums(X, labels, n_centers)
        empty = np.flatnonzero(counts == 0)
        if empty.size:
            # As scikit-learn: move each empty centre onto the point farthest from its centre.
            dist2 = _kern.squared_distance_to_assigned(X, centers, labels)
            for c in empty:
                order = np.argsort(-dist2, kind="stable")
                p = next(int(p) for p in order if counts[labels[p]] > 1)
                old = labels[p]
                counts[old] -= 1
                sums[old] -= X[p]
                counts[c] = 1
                sums[c] = X[p]
                labels[p] = c
                dist2[p] = 0.0
                upper[p] = 0.0
                lower[p] = 0.0
        new_centers = sums / counts[:, None]
        drift = np.sqrt(((new_centers - centers) ** 2).sum(axis=1))
        centers = new_centers
        if n_iter > 1 and not np.any(drift) and not empty.size:
            path.append(path[-1])
            break
        n_changed = 0
        if n_centers > 1:
            local_drift = drift[neighbours].max(axis=1)
            old_radius = radius
            # Displacement since the lists were made (not the path length: centres that
            # oscillate keep their lists useful).
            moved = np.sqrt(((centers - list_centers) ** 2).sum(axis=1))
            moved_most = moved.max()
            fast = _NO_CENTRES
            if moved_most > _REFRESH * np.median(list_radius):
                tree = cKDTree(centers)
                neighbours, neighbour_dist, list_radius = _neighbour_lists(
                    tree, centers, chunks.n_threads
                )
                c_start, c_stop, c_right, _ = _tree_nodes(tree)
                c_order = tree.indices
                radius = radius_slow = list_radius
                list_centers = centers
            else:
                # Keep the lists; a centre outside c's list can have come closer to c by at
                # most the displacement of c plus the largest displacement of any centre
                # (``radius``), or of any centre but the fastest few (``radius_slow``).
                _kern.refresh_neighbour_distances(centers, neighbours, neighbour_dist)
                radius = radius_slow = list_radius - moved - moved_most
                if n_centers > _N_FAST + 1:
                    # Usually a handful of centres move far more than the rest: measured
                    # exactly in the assignment, they need not loosen every other bound.
                    by_moved = np.argpartition(moved, n_centers - _N_FAST - 1)
                    slow_most = moved[by_moved[n_centers - _N_FAST - 1]]
                    if slow_most < moved_most:
                        fast = np.sort(by_moved[n_centers - _N_FAST :])
                        radius_slow = list_radius - moved - slow_most
            half_separation = 0.5 * np.minimum(neighbour_dist[:, 0], radius)
            candidates = np.concatenate(
                chunks.map(
                    _kern.filter_candidates,
                    X.shape[0],
                    X,
                    centers,
                    labels,
                    upper,
                    lower,
                    drift,
                    local_drift,
                    old_radius,
                    half_separation,
                )
            )
            if candidates.size:
                # Boxes around the centres' current positions, on the tree's fixed partition.
                box = _kern.node_boxes(centers[c_order], c_start, c_stop)
                lists = (neighbours, neighbour_dist, radius, fast, radius_slow)
                tree_arrays = (box, c_start, c_stop, c_right, c_order)
                n_changed = sum(
                    chunks.map(
                        _assign_chunk,
                        candidates.size,
                        X,
                        centers,
                        candidates,
                        labels,
                        upper,
                        lower,
                        lists,
                        tree_arrays,
                    )
                )
        path.append(float(_kern.squared_distance_to_assigned(X, centers, labels).sum()))
        if n_changed == 0 or float((drift**2).sum()) <= tol:
            break
    return centers, labels, path[-1], n_iter, np.asarray(path)


class VoronoiDiscretizer(_CellLabels, BaseEstimator):
    """Tessellate a continuous state space into Voronoi cells by k-means (Lloyd's algorithm).

    Parameters
    ----------
    n_cells : int, default=1000
        Number of cells (k-means centres), at most the number of distinct points.
    init : {"k-means++", "random"} or array of shape (n_cells, n_features), default="k-means++"
        Seeding: D^2 sampling (Arthur & Vassilvitskii 2007), a random subset of the distinct
        points, or given centres.
    max_iter : int, default=300
        Maximum number of Lloyd iterations.
    tol : float, default=1e-4
        Stop when the sum of squared centre shifts is at most ``tol`` times the mean per-feature
        variance of the data (scikit-learn's criterion); iterations also stop as soon as no label
        changes. ``tol=0`` runs to that strict convergence.
    categorical : None, list of int, or boolean mask, default=None
        Columns holding categories (e.g. a one-hot of the current pick). Rows with different
        values in these columns never share a cell: each combination is clustered on its own,
        with cells allotted in proportion to its number of rows (at least one each).
    n_jobs : int, default=1
        Threads for the per-point steps of the Lloyd iterations and the KD-tree queries; -1
        uses every core this process may use. The result is the same for any value. Keep 1
        inside a pool of worker processes, which already fills the cores.
    rng : None, int, SeedSequence or Generator, default=None
        Source of the seeding randomness.

    Attributes
    ----------
    cluster_centers_ : ndarray of shape (n_cells, n_features)
        Cell centres (the categorical columns hold their group's values).
    labels_ : ndarray of shape (n_samples,), int64
        Cell of every training point.
    inertia_ : float
        Sum of squared distances from each training point to its centre.
    n_iter_ : int
        Lloyd iterations run (summed over categorical groups).
    inertia_path_ : ndarray
        Inertia after seeding and after each iteration (non-increasing); for categorical data,
        of the largest group.
    n_features_in_ : int
        Number of columns seen in ``fit``.

    Raises
    ------
    ValueError
        NaN/inf, complex, 1-D or empty ``X`` and a number of columns other than in ``fit``
        (scikit-learn's messages); ``n_cells`` larger than the number of distinct points (per
        categorical group: larger than their total).
    TypeError
        Sparse ``X`` (not supported; scikit-learn's message).
    NotFittedError
        ``transform`` before ``fit``.

    Notes
    -----
    Seeding is scikit-learn's greedy k-means++ (2 + ln k candidates per centre, the best
    kept); a KD-tree over the points keeps, per node, a bounding box and the sum and maximum of
    the squared distances to the nearest seed, so D^2 sampling walks down the sums and a
    candidate visits only the nodes it can bring closer. Each Lloyd iteration moves every
    centre to the mean of its cell and reassigns points: drift bounds (an upper bound on the
    distance to the own centre, a lower bound on the distance to any other, moved by each
    centre's drift and by the largest drift among its neighbours) skip the points that cannot
    change cell; the rest search the 48 nearest centres of their own centre and the 16 centres
    that moved most, and the few that this does not settle search a KD-tree of the centres.
    Labels are exactly the nearest centres (tested against brute force). Memory is
    O(n_samples + n_cells) times n_features: no n_samples x n_cells matrix is ever formed. In
    data without low-dimensional structure (e.g. a 7-D Gaussian cloud) the pruning saves
    little and the cost approaches O(n_samples n_cells n_features) per pass, like
    scikit-learn's. Distances are Euclidean in the units of ``X``: standardise features with
    different units first. Labels are int64 in [0, n_cells).

    Any finite ``X`` works: data whose largest magnitude is outside [2**-400, 2**400] (e.g.
    near 1e154, where squared distances overflow, or 1e-170, where they underflow) is fitted
    scaled by a power of two, which is exact (the same labels, the centres times 2**k);
    ``predict`` labels a row far from every centre (beyond 2**20 times their spread) by the
    exact identity |x - c|^2 - |x - m|^2 = |c - m|^2 - 2 (x - m).(c - m). ``inertia_`` is inf
    (with a RuntimeWarning) only when it exceeds float64's range in the units of ``X``.

    References
    ----------
    .. [1] S. Lloyd, "Least squares quantization in PCM", IEEE Trans. Inf. Theory 28 (1982).
    .. [2] D. Arthur, S. Vassilvitskii, "k-means++: the advantages of careful seeding", SODA 2007.
    .. [3] G. Hamerly, "Making k-means even faster", SDM 2010.

    Examples
    --------
    >>> import numpy as np
    >>> import infocontrol as ic
    >>> X = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 5.0], [5.1, 5.0]])
    >>> disc = ic.VoronoiDiscretizer(n_cells=2, rng=0).fit(X)
    >>> labels = disc.predict(X)          # 1-D; disc.transform(X) is the (4, 1) column
    >>> bool(labels[0] == labels[1] != labels[2] == labels[3])
    True
    >>> disc.transform(X).shape, disc.get_feature_names_out().tolist()
    ((4, 1), ['voronoidiscretizer0'])
    >>> round(disc.inertia_, 3)
    0.01
    """

    def __init__(
        self,
        n_cells=1000,
        *,
        init="k-means++",
        max_iter=300,
        tol=1e-4,
        categorical=None,
        n_jobs=1,
        rng=None,
    ):
        self.n_cells = n_cells
        self.init = init
        self.max_iter = max_iter
        self.tol = tol
        self.categorical = categorical
        self.n_jobs = n_jobs
        self.rng = rng

    def _seed(self, X, n_cells, gen, exponent=0):
        if isinstance(self.init, str):
            if self.init == "k-means++":
                return _kmeans_plusplus(X, n_cells, gen)
            if self.init == "random":
                return _random_subset(X, n_cells, gen)
        if isinstance(self.init, str) or self.init is None:
            raise ValueError(
                f"The 'init' parameter of {_OWNER} must be 'k-means++', 'random' or an array of "
                f"shape (n_cells, n_features). Got {self.init!r} instead."
            )
        centers = np.ldexp(check_finite_2d(self.init, "init"), -exponent)
        if centers.shape != (n_cells, X.shape[1]):
            raise ValueError(
                f"The 'init' parameter of {_OWNER} must have shape (n_cells, n_features) = "
                f"({n_cells}, {X.shape[1]}). Got {centers.shape} instead."
            )
        return centers, None

    def fit(self, X, y=None):
        """Fit the cells to ``X`` of shape (n_samples, n_features); ``y`` is ignored."""
        X = _check_X(self, X, reset=True)
        n_cells = check_int(self.n_cells, "n_cells", low=1, owner=_OWNER)
        max_iter = check_int(self.max_iter, "max_iter", low=1, owner=_OWNER)
        tol = check_float(self.tol, "tol", low=0.0, owner=_OWNER)
        n_threads = _resolve_n_jobs(self.n_jobs)
        if n_cells > X.shape[0]:
            raise ValueError(
                f"The 'n_cells' parameter of {_OWNER} must not exceed the number of samples "
                f"(n_samples = {X.shape[0]}). Got {n_cells} instead."
            )
        mask = _categorical_mask(self.categorical, X.shape[1])
        if mask.any() and not isinstance(self.init, str):
            raise ValueError(
                f"The 'init' parameter of {_OWNER} must be 'k-means++' or 'random' when "
                "'categorical' columns are given."
            )
        gen = as_generator(self.rng, _OWNER)
        exponent = _scale_exponent(X)
        if exponent:
            X = np.ldexp(X, -exponent)
        tol_abs = tol * float(np.mean(np.var(X, axis=0)))
        self._categorical_mask = mask
        self._exponent = exponent
        if not mask.any():
            centers, assignment = self._seed(X, n_cells, gen, exponent)
            with _RowChunks(n_threads) as chunks:
                centers, labels, inertia, n_iter, path = _lloyd(
                    X, centers, max_iter, tol_abs, assignment, chunks
                )
            self.cluster_centers_ = centers
            self.labels_ = labels
            self.inertia_ = inertia
            self.n_iter_ = n_iter
            self.inertia_path_ = path
            self._group_keys = np.zeros((1, 0))
            self._group_offsets = np.array([0, n_cells], dtype=np.int64)
            self._trees = [cKDTree(centers)]
        else:
            with _RowChunks(n_threads) as chunks:
                self._fit_categorical(X, n_cells, max_iter, tol_abs, mask, gen, chunks)
        if exponent:  # back to the units of X (exact); the trees stay in the scaled units
            self.cluster_centers_ = np.ldexp(self.cluster_centers_, exponent)
            with np.errstate(over="ignore"):
                self.inertia_ = float(np.ldexp(self.inertia_, 2 * exponent))
                self.inertia_path_ = np.ldexp(self.inertia_path_, 2 * exponent)
            if not np.isfinite(self.inertia_):
                warnings.warn(
                    f"The inertia of {_OWNER} exceeds the float64 range (1.8e308) in the units of "
                    "X and is reported as inf; the cells and labels are exact.",
                    RuntimeWarning,
                    stacklevel=2,
                )
        return self

    def _fit_categorical(self, X, n_cells, max_iter, tol_abs, mask, gen, chunks):
        cont = ~mask
        keys, inverse, sizes = np.unique(
            X[:, mask], axis=0, return_inverse=True, return_counts=True
        )
        inverse = inverse.ravel()
        if n_cells < keys.shape[0]:
            raise ValueError(
                f"The 'n_cells' parameter of {_OWNER} must be at least the number of distinct "
                f"categorical combinations ({keys.shape[0]}). Got {n_cells} instead."
            )
        rows = [np.flatnonzero(inverse == g) for g in range(keys.shape[0])]
        parts = [np.ascontiguousarray(X[r][:, cont]) for r in rows]
        capacity = np.array([np.unique(p, axis=0).shape[0] for p in parts], dtype=np.int64)
        if capacity.sum() < n_cells:
            raise ValueError(
                f"The 'n_cells' parameter of {_OWNER} must not exceed the number of distinct "
                f"points ({int(capacity.sum())}). Got {n_cells} instead."
            )
        alloc = _allocate_cells(sizes.astype(np.float64), n_cells)
        # A group with fewer distinct points than its share gives the surplus to the others.
        alloc = np.minimum(alloc, capacity)
        while alloc.sum() < n_cells:
            room = np.flatnonzero(alloc < capacity)
            alloc[room[np.argmax(sizes[room] / alloc[room])]] += 1
        offsets = np.concatenate([[0], np.cumsum(alloc)]).astype(np.int64)
        centers = np.empty((n_cells, X.shape[1]))
        labels = np.empty(X.shape[0], dtype=np.int64)
        inertia, n_iter_total, trees, path = 0.0, 0, [], None
        for g, (r, part) in enumerate(zip(rows, parts, strict=True)):
            if part.shape[1] == 0:
                c = np.zeros((1, 0))
                lab, inert, n_it, p = np.zeros(r.size, dtype=np.int64), 0.0, 0, np.zeros(1)
            else:
                seed, assignment = self._seed(part, int(alloc[g]), gen, self._exponent)
                c, lab, inert, n_it, p = _lloyd(part, seed, max_iter, tol_abs, assignment, chunks)
            sl = slice(offsets[g], offsets[g + 1])
            block = centers[sl]
            block[:, mask] = keys[g]
            block[:, cont] = c
            centers[sl] = block
            labels[r] = lab + offsets[g]
            inertia += inert
            n_iter_total += n_it
            trees.append(cKDTree(c) if part.shape[1] else None)
            if g == int(np.argmax(sizes)):
                path = p
        self.cluster_centers_ = centers
        self.labels_ = labels
        self.inertia_ = float(inertia)
        self.n_iter_ = n_iter_total
        self.inertia_path_ = path
        self._group_keys = keys
        self._group_offsets = offsets
        self._trees = trees
        return self

    def predict(self, X):
        """Cell label (int64 in [0, n_cells)) of every row of ``X``, its nearest centre, as a
        1-D array of shape (n_samples,) (``transform`` gives the same as a column)."""
        self._not_fitted("cluster_centers_")
        X = _check_X(self, X, reset=False)
        exponent = getattr(self, "_exponent", 0)
        X_scaled = X
        if exponent:
            with np.errstate(over="ignore"):
                X_scaled = np.ldexp(X, -exponent)
        mask = self._categorical_mask
        if not mask.any():
            return _nearest_centres(self._trees[0], X_scaled, X, exponent)
        labels = np.full(X.shape[0], -1, dtype=np.int64)
        cat, cont, cont_scaled = X_scaled[:, mask], X[:, ~mask], X_scaled[:, ~mask]
        for g, key in enumerate(self._group_keys):
            rows = np.flatnonzero(np.all(cat == key, axis=1))
            if rows.size == 0:
                continue
            tree = self._trees[g]
            local = (
                0
                if tree is None
                else _nearest_centres(tree, cont_scaled[rows], cont[rows], exponent)
            )
            labels[rows] = self._group_offsets[g] + local
        unseen = np.flatnonzero(labels < 0)
        if unseen.size:
            raise ValueError(
                f"'X' row {int(unseen[0])} has categorical values "
                f"{cat[unseen[0]].tolist()} not seen in fit ({unseen.size} such rows)."
            )
        return labels

    def fit_predict(self, X, y=None):
        """Fit to ``X`` and return the training labels (``labels_``), shape (n_samples,)."""
        return self.fit(X).labels_.copy()

    def fit_transform(self, X, y=None):
        """Fit to ``X`` and return the training labels as a column of shape (n_samples, 1)."""
        return self.fit(X).labels_[:, None].copy()


class GridDiscretizer(_CellLabels, BaseEstimator):
    """Uniform bins per dimension: the simple baseline to the Voronoi tessellation.

    Parameters
    ----------
    n_bins : int or sequence of int, default=10
        Bins per feature (one value for all, or one per feature).
    bounds : None or array of shape (n_features, 2), default=None
        Lower and upper edge per feature; by default the range of the training data. Values
        outside fall into the first or last bin.

    Attributes
    ----------
    n_cells_ : int
        Number of grid cells, the product of the bins.
    bin_edges_ : ndarray of shape (n_features, 2)
        Lower and upper edge used per feature.
    n_features_in_ : int
        Number of columns seen in ``fit``.

    Raises
    ------
    ValueError
        NaN/inf, complex, 1-D or empty ``X`` and a number of columns other than in ``fit``
        (scikit-learn's messages); bad ``n_bins`` or ``bounds``, more than 2**62 cells.
    TypeError
        Sparse ``X`` (not supported; scikit-learn's message).
    NotFittedError
        ``transform`` before ``fit``.

    Notes
    -----
    The label is the row-major (C order) index of the bin tuple, int64 in ``[0, n_cells_)``. The
    number of cells grows as n_bins ** n_features, most of them empty in more than a few
    dimensions; labels need not be contiguous. Cost O(n_samples x n_features).

    Examples
    --------
    >>> import numpy as np
    >>> import infocontrol as ic
    >>> grid = ic.GridDiscretizer(n_bins=2, bounds=[[0, 1], [0, 1]])
    >>> grid.fit_predict(np.array([[0.1, 0.1], [0.1, 0.9], [0.9, 0.1], [0.9, 0.9]])).tolist()
    [0, 1, 2, 3]
    >>> grid.predict([[1e18, -5.0]]).tolist()   # outside the bounds: the edge bins
    [2]
    """

    def __init__(self, n_bins=10, *, bounds=None):
        self.n_bins = n_bins
        self.bounds = bounds

    def fit(self, X, y=None):
        """Fix the bin edges from ``bounds`` or from the range of ``X``; ``y`` is ignored."""
        X = _check_X(self, X, reset=True)
        n_features = X.shape[1]
        if isinstance(self.n_bins, numbers.Integral) and not isinstance(self.n_bins, bool):
            bins = np.full(n_features, check_int(self.n_bins, "n_bins", low=1, owner="Grid"))
        else:
            bins = np.asarray(self.n_bins)
            if bins.shape != (n_features,) or not np.issubdtype(bins.dtype, np.integer):
                raise ValueError(
                    "The 'n_bins' parameter of GridDiscretizer must be an int or a sequence of "
                    f"{n_features} ints. Got {self.n_bins!r} instead."
                )
            if bins.min() < 1:
                raise ValueError(
                    "The 'n_bins' parameter of GridDiscretizer must hold ints in the range "
                    f"[1, inf). Got {bins.tolist()} instead."
                )
        if float(np.prod(bins.astype(np.float64))) > 2.0**62:
            raise ValueError(
                "The 'n_bins' parameter of GridDiscretizer gives more than 2**62 cells; "
                "use fewer bins or the VoronoiDiscretizer."
            )
        if self.bounds is None:
            edges = np.column_stack([X.min(axis=0), X.max(axis=0)])
        else:
            edges = np.asarray(self.bounds, dtype=np.float64)
            if edges.shape != (n_features, 2) or not np.all(np.isfinite(edges)):
                raise ValueError(
                    "The 'bounds' parameter of GridDiscretizer must be a finite array of shape "
                    f"(n_features, 2) = ({n_features}, 2). Got {self.bounds!r} instead."
                )
            if np.any(edges[:, 1] < edges[:, 0]):
                raise ValueError(
                    "The 'bounds' parameter of GridDiscretizer must have lower <= upper edges."
                )
        self.bin_edges_ = edges
        self.n_bins_ = bins.astype(np.int64)
        self.n_cells_ = int(np.prod(self.n_bins_))
        return self

    def predict(self, X):
        """Row-major grid-cell index (int64) of every row of ``X``, shape (n_samples,)
        (``transform`` gives the same as a column)."""
        self._not_fitted("bin_edges_")
        X = _check_X(self, X, reset=False)
        lo, hi = self.bin_edges_[:, 0], self.bin_edges_[:, 1]
        with np.errstate(over="ignore", invalid="ignore"):
            width = np.where(hi > lo, hi - lo, 1.0)
            position = (X - lo) / width * self.n_bins_
        if not np.all(np.isfinite(width)) or not np.all(np.isfinite(position)):
            # Edges or values near the float64 limit: the same ratio on halved values, which
            # cannot overflow (|x/2 - lo/2| <= max|float|); infinities land in the edge bins.
            with np.errstate(over="ignore"):
                half = np.where(hi > lo, hi / 2 - lo / 2, 1.0)
                position = (X / 2 - lo / 2) / half * self.n_bins_
        # Clipped as floats, then cast: a cast of 1e19 to int64 would wrap to a negative index.
        idx = np.clip(np.floor(position), 0, self.n_bins_ - 1).astype(np.int64)
        strides = np.concatenate([np.cumprod(self.n_bins_[::-1])[::-1][1:], [1]])
        return np.ascontiguousarray(idx @ strides, dtype=np.int64)

"""VoronoiDiscretizer and GridDiscretizer against brute-force references and their promises."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from sklearn.base import clone
from sklearn.cluster import KMeans

from infocontrol import GridDiscretizer, VoronoiDiscretizer, discretize
from infocontrol._kernels import voronoi as kern
from infocontrol.discretize import _tree_nodes
from infocontrol.exceptions import NotFittedError


def naive_nearest(X, centres):
    """Obviously correct assignment: argmin over the full distance matrix (small inputs only)."""
    d2 = ((X[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    return d2.argmin(axis=1), d2.min(axis=1)


def clustered(n, d, k, rng, spread=0.3):
    centres = rng.uniform(-5, 5, size=(k, d))
    return centres[rng.integers(k, size=n)] + spread * rng.normal(size=(n, d))


@settings(max_examples=25)
@given(
    n=st.integers(20, 300),
    d=st.integers(1, 5),
    k=st.integers(1, 40),
    seed=st.integers(0, 2**16),
    init=st.sampled_from(["k-means++", "random"]),
)
def test_fit_labels_are_nearest_centres_and_centres_are_cell_means(n, d, k, seed, init):
    rng = np.random.default_rng(seed)
    X = clustered(n, d, max(1, k // 2), rng)
    k = min(k, n)
    disc = VoronoiDiscretizer(k, init=init, tol=0.0, max_iter=500, rng=seed).fit(X)
    labels = disc.labels_
    assert labels.dtype == np.int64
    assert labels.min() >= 0 and labels.max() < k
    nearest, d2 = naive_nearest(X, disc.cluster_centers_)
    # Ties aside, the bounds never let a point keep a wrong cell.
    np.testing.assert_allclose(
        ((X - disc.cluster_centers_[labels]) ** 2).sum(axis=1), d2, rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(disc.inertia_, d2.sum(), rtol=1e-9, atol=1e-12)
    # Strict convergence: every centre is the mean of its cell, and no cell is empty.
    counts = np.bincount(labels, minlength=k)
    assert counts.min() >= 1
    for c in range(k):
        np.testing.assert_allclose(disc.cluster_centers_[c], X[labels == c].mean(axis=0))
    np.testing.assert_array_equal(disc.predict(X), nearest if k > 0 else labels)


@settings(max_examples=25)
@given(n=st.integers(50, 400), k=st.integers(2, 60), seed=st.integers(0, 2**16))
def test_inertia_never_increases_over_iterations(n, k, seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    disc = VoronoiDiscretizer(min(k, n), tol=0.0, init="random", rng=seed).fit(X)
    path = disc.inertia_path_
    assert path.size == disc.n_iter_ + 1
    assert np.all(np.diff(path) <= 1e-9 * path[0])
    assert path[-1] == pytest.approx(disc.inertia_)


def test_many_iterations_match_brute_force_on_larger_problem():
    # Enough cells and points that the neighbour lists, the drift bounds and the KD-tree
    # fallback are all exercised.
    rng = np.random.default_rng(3)
    X = np.tanh(rng.uniform(-1, 1, size=(6000, 3)) @ rng.normal(size=(3, 5)))
    disc = VoronoiDiscretizer(300, tol=0.0, rng=1).fit(X)
    _, d2 = naive_nearest(X, disc.cluster_centers_)
    d_assigned = ((X - disc.cluster_centers_[disc.labels_]) ** 2).sum(axis=1)
    np.testing.assert_allclose(d_assigned, d2, rtol=1e-9, atol=1e-12)
    assert disc.n_iter_ > 3


def test_assignment_kernel_finds_the_nearest_centre_through_every_path():
    # Short neighbour lists, loose bounds and random starting labels: most points are settled
    # by the scan of the fast centres or by the search of the centre tree, not by the lists.
    rng = np.random.default_rng(8)
    centres = np.ascontiguousarray(rng.normal(size=(200, 3)))
    X = np.ascontiguousarray(rng.normal(size=(2000, 3)))
    between = np.sqrt(((centres[:, None] - centres[None]) ** 2).sum(axis=2))
    np.fill_diagonal(between, np.inf)
    by_distance = np.argsort(between, axis=1)
    neighbours = np.ascontiguousarray(by_distance[:, :3])
    neighbour_dist = np.take_along_axis(between, neighbours, axis=1)
    outside = np.take_along_axis(between, by_distance[:, 3:4], axis=1).ravel()
    fast = np.sort(rng.choice(200, size=5, replace=False))
    lists = (neighbours, neighbour_dist, 0.5 * outside, fast, outside)
    tree = cKDTree(centres, leafsize=4)
    start, stop, right, _ = _tree_nodes(tree)
    box = kern.node_boxes(np.ascontiguousarray(centres[tree.indices]), start, stop)
    # A third of the points start in their own cell, a third next door, a third anywhere.
    ranked = np.argsort(((X[:, None] - centres[None]) ** 2).sum(axis=2), axis=1)
    labels = np.where(np.arange(2000) % 3 == 0, ranked[:, 0], ranked[:, 1])
    labels[np.arange(2000) % 3 == 2] = rng.integers(200, size=666)
    start_labels = labels.copy()
    upper = np.sqrt(((X - centres[labels]) ** 2).sum(axis=1))
    lower = np.zeros(2000)
    n_changed = kern.assign_with_neighbours(
        X,
        centres,
        np.arange(2000),
        labels,
        upper,
        lower,
        lists,
        (box, start, stop, right, tree.indices),
    )
    nearest, d2 = naive_nearest(X, centres)
    np.testing.assert_array_equal(labels, nearest)
    np.testing.assert_allclose(upper, np.sqrt(d2), rtol=1e-12)
    assert n_changed == np.count_nonzero(labels != start_labels)
    all_d = np.sqrt(((X[:, None] - centres[None]) ** 2).sum(axis=2))
    all_d[np.arange(2000), nearest] = np.inf
    assert np.all(lower <= all_d.min(axis=1) * (1 + 1e-12))
    assert np.all(lower >= upper * (1 - 1e-12))  # never looser than the distance it guards


def test_inertia_close_to_scikit_learn_kmeans():
    rng = np.random.default_rng(0)
    X = np.tanh(rng.uniform(-1, 1, size=(4000, 4)) @ rng.normal(size=(4, 6)))
    ours = [VoronoiDiscretizer(200, rng=s).fit(X).inertia_ for s in range(3)]
    theirs = [KMeans(200, n_init=1, random_state=s).fit(X).inertia_ for s in range(3)]
    assert np.mean(ours) <= 1.01 * np.mean(theirs)


def test_recovers_well_separated_points_exactly():
    rng = np.random.default_rng(1)
    points = 10.0 * np.array([[i, j] for i in range(4) for j in range(3)], dtype=float)
    X = points[rng.integers(len(points), size=2000)] + 0.01 * rng.normal(size=(2000, 2))
    labels = VoronoiDiscretizer(len(points), rng=0).fit_predict(X)
    truth = naive_nearest(X, points)[0]
    # Same partition up to relabelling: a bijection between cells and points.
    pairs = set(zip(labels.tolist(), truth.tolist(), strict=True))
    assert len(pairs) == len(points)


def test_same_rng_same_cells_and_clone_round_trips():
    X = np.random.default_rng(0).normal(size=(500, 3))
    a = VoronoiDiscretizer(20, rng=7).fit(X)
    b = clone(a).fit(X)
    np.testing.assert_array_equal(a.cluster_centers_, b.cluster_centers_)
    assert clone(a).get_params() == a.get_params()
    assert not hasattr(clone(a), "cluster_centers_")
    c = VoronoiDiscretizer(20, rng=8).fit(X)
    assert not np.array_equal(a.cluster_centers_, c.cluster_centers_)


def test_threads_change_nothing_but_the_time(monkeypatch):
    # Small chunks, so that every per-point step (filter and assignment) is split.
    monkeypatch.setattr(discretize, "_MIN_ROWS_PER_THREAD", 64)
    rng = np.random.default_rng(11)
    X = clustered(12_000, 4, 60, rng, spread=0.6)
    one = VoronoiDiscretizer(300, n_jobs=1, rng=3).fit(X)
    two = VoronoiDiscretizer(300, n_jobs=2, rng=3).fit(X)
    every = VoronoiDiscretizer(300, n_jobs=-1, rng=3).fit(X)
    for other in (two, every):
        np.testing.assert_array_equal(one.cluster_centers_, other.cluster_centers_)
        np.testing.assert_array_equal(one.labels_, other.labels_)
        np.testing.assert_array_equal(one.inertia_path_, other.inertia_path_)
    assert one.n_iter_ > 2
    nearest, _ = naive_nearest(X[:2000], two.cluster_centers_)
    np.testing.assert_array_equal(two.labels_[:2000], nearest)
    # Categorical groups share the threads.
    Xc = np.column_stack([X, rng.integers(2, size=X.shape[0])])
    a = VoronoiDiscretizer(200, categorical=[4], n_jobs=1, rng=0).fit(Xc)
    b = VoronoiDiscretizer(200, categorical=[4], n_jobs=2, rng=0).fit(Xc)
    np.testing.assert_array_equal(a.labels_, b.labels_)


@pytest.mark.parametrize("n_jobs", [0, -2, 1.5, True, "all"])
def test_bad_n_jobs_is_named(n_jobs):
    with pytest.raises(ValueError, match="'n_jobs' parameter of VoronoiDiscretizer.*-1"):
        VoronoiDiscretizer(2, n_jobs=n_jobs).fit(np.eye(3))


def test_array_init_is_used():
    X = np.array([[0.0], [0.1], [10.0], [10.1]])
    disc = VoronoiDiscretizer(2, init=np.array([[0.0], [10.0]])).fit(X)
    np.testing.assert_allclose(disc.cluster_centers_.ravel(), [0.05, 10.05])


def test_categorical_values_never_share_a_cell_and_cells_are_proportional():
    rng = np.random.default_rng(2)
    n = 3000
    pick = rng.choice(3, size=n, p=[0.6, 0.3, 0.1])
    X = np.column_stack([rng.normal(size=(n, 2)), np.eye(3)[pick]])
    disc = VoronoiDiscretizer(30, categorical=[2, 3, 4], rng=0).fit(X)
    labels = disc.predict(X)
    np.testing.assert_array_equal(labels, disc.labels_)
    for c in np.unique(labels):
        assert len(np.unique(pick[labels == c])) == 1
    cells_per_pick = [len(np.unique(labels[pick == p])) for p in range(3)]
    assert sum(cells_per_pick) == 30
    assert cells_per_pick[0] > cells_per_pick[1] > cells_per_pick[2] >= 1
    # Centres carry their group's categorical values.
    centres = disc.cluster_centers_
    assert set(map(tuple, centres[:, 2:].tolist())) == {tuple(r) for r in np.eye(3).tolist()}
    # A boolean mask says the same.
    mask = np.array([False, False, True, True, True])
    again = VoronoiDiscretizer(30, categorical=mask, rng=0).fit(X)
    np.testing.assert_array_equal(again.labels_, disc.labels_)
    with pytest.raises(ValueError, match="categorical values"):
        disc.predict(np.array([[0.0, 0.0, 1.0, 1.0, 0.0]]))


def test_bad_input_is_named():
    X = np.random.default_rng(0).normal(size=(10, 2))
    with pytest.raises(ValueError, match="'n_cells' parameter of VoronoiDiscretizer"):
        VoronoiDiscretizer(0).fit(X)
    with pytest.raises(TypeError, match="'n_cells'"):
        VoronoiDiscretizer(2.5).fit(X)
    with pytest.raises(ValueError, match="Input X contains NaN"):
        VoronoiDiscretizer(2).fit(np.array([[0.0, np.nan], [1.0, 1.0]]))
    with pytest.raises(ValueError, match="distinct points \\(3\\)"):
        VoronoiDiscretizer(4).fit(np.repeat(np.eye(3), 5, axis=0))
    with pytest.raises(ValueError, match="distinct points \\(3\\)"):
        VoronoiDiscretizer(4, init="random").fit(np.repeat(np.eye(3), 5, axis=0))
    with pytest.raises(ValueError, match="number of samples"):
        VoronoiDiscretizer(11).fit(X)
    with pytest.raises(NotFittedError, match="not fitted"):
        VoronoiDiscretizer(2).transform(X)
    with pytest.raises(
        ValueError, match="X has 3 features, but VoronoiDiscretizer is expecting 2 features"
    ):
        VoronoiDiscretizer(2, rng=0).fit(X).transform(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="'init' parameter"):
        VoronoiDiscretizer(2, init="nonsense").fit(X)
    with pytest.raises(ValueError, match="'init' parameter.*shape"):
        VoronoiDiscretizer(2, init=np.zeros((3, 2))).fit(X)
    with pytest.raises(ValueError, match="'tol'"):
        VoronoiDiscretizer(2, tol=-1.0).fit(X)
    with pytest.raises(ValueError, match="'categorical'"):
        VoronoiDiscretizer(2, categorical=[5]).fit(X)


def naive_greedy_kmeanspp(X, n_centers, first, uniforms):
    """Greedy k-means++ with full distance vectors: D^2 sampling by a cumulative sum over the
    rows in order, then the candidate that lowers the potential most (small inputs only)."""
    dist = ((X - X[first]) ** 2).sum(axis=1)
    chosen = [first]
    for j in range(1, n_centers):
        best, best_gain, best_dist = -1, -1.0, None
        for u in uniforms[j]:
            pick = int(np.searchsorted(np.cumsum(dist), u * dist.sum(), side="right"))
            candidate = np.minimum(dist, ((X - X[pick]) ** 2).sum(axis=1))
            gain = dist.sum() - candidate.sum()
            if gain > best_gain:
                best, best_gain, best_dist = pick, gain, candidate
        chosen.append(best)
        dist = best_dist
    return np.array(chosen), dist


def halving_tree(n, leaf):
    """Pre-order binary tree over row ranges, halved down to ``leaf`` rows: the kernel's
    node arrays for rows in any order."""
    starts, stops, rights = [], [], []

    def build(lo, hi, level):
        index = len(starts)
        starts.append(lo), stops.append(hi), rights.append(-1)
        if hi - lo <= leaf:
            return level
        mid = (lo + hi) // 2
        depth = build(lo, mid, level + 1)
        rights[index] = len(starts)
        return max(depth, build(mid, hi, level + 1))

    depth = build(0, n, 0)
    return (np.array(starts), np.array(stops), np.array(rights), depth)


def test_seeding_kernel_matches_naive_greedy_kmeanspp_on_a_kdtree():
    rng = np.random.default_rng(3)
    X = clustered(600, 3, 12, rng, spread=0.5)
    tree = cKDTree(X, leafsize=8, balanced_tree=False)
    ordered = np.ascontiguousarray(X[tree.indices])
    uniforms = rng.random((40, 5))
    chosen, nearest, dist = kern.kmeanspp_seed(ordered, 40, 7, uniforms, *_tree_nodes(tree))
    ref_chosen, ref_dist = naive_greedy_kmeanspp(ordered, 40, 7, uniforms)
    np.testing.assert_array_equal(chosen, ref_chosen)
    np.testing.assert_allclose(dist, ref_dist, rtol=1e-12, atol=1e-12)
    idx, _ = naive_nearest(ordered, ordered[chosen])
    np.testing.assert_array_equal(chosen[nearest], chosen[idx])


def test_seeding_kernel_returns_distinct_rows_and_their_nearest_seed():
    # Rows in random order: the pruning must stay exact however loose the bounding boxes.
    rng = np.random.default_rng(4)
    X = np.ascontiguousarray(rng.normal(size=(700, 3)))
    uniforms = rng.random((50, 4))
    chosen, nearest, dist = kern.kmeanspp_seed(X, 50, 5, uniforms, *halving_tree(700, 16))
    assert chosen[0] == 5 and len(set(chosen.tolist())) == 50
    idx, d2 = naive_nearest(X, X[chosen])
    np.testing.assert_allclose(dist, d2)
    np.testing.assert_array_equal(chosen[nearest], chosen[idx])
    ref_chosen, _ = naive_greedy_kmeanspp(X, 50, 5, uniforms)
    np.testing.assert_array_equal(chosen, ref_chosen)


def test_seeding_kernel_stops_when_every_point_is_a_seed():
    X = np.ascontiguousarray(np.repeat(np.eye(3), 4, axis=0))
    chosen, _, dist = kern.kmeanspp_seed(X, 5, 0, np.full((5, 3), 0.5), *halving_tree(12, 2))
    assert sorted(X[chosen[:3]].argmax(axis=1).tolist()) == [0, 1, 2]
    assert chosen[3:].tolist() == [-1, -1] and not dist.any()


def test_grid_matches_a_digitize_reference():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 3, size=(400, 3))
    grid = GridDiscretizer(n_bins=[2, 3, 4]).fit(X)
    labels = grid.predict(X)
    lo, hi = X.min(axis=0), X.max(axis=0)
    ref = []
    for j, b in enumerate([2, 3, 4]):
        edges = np.linspace(lo[j], hi[j], b + 1)[1:-1]
        ref.append(np.digitize(X[:, j], edges))
    expected = np.ravel_multi_index(ref, (2, 3, 4))
    np.testing.assert_array_equal(labels, expected)
    assert grid.n_cells_ == 24 and labels.dtype == np.int64
    # Values outside the bounds go to the edge bins.
    assert GridDiscretizer(2, bounds=[[0, 1]]).fit(X[:, :1]).predict([[-5.0], [9.0]]).tolist() == [
        0,
        1,
    ]
    with pytest.raises(ValueError, match="'n_bins'"):
        GridDiscretizer(n_bins=[2, 3]).fit(X)
    with pytest.raises(ValueError, match="'bounds'"):
        GridDiscretizer(bounds=[[0, 1]]).fit(X)
    with pytest.raises(NotFittedError):
        GridDiscretizer().transform(X)
    with pytest.raises(ValueError, match="2\\*\\*62"):
        GridDiscretizer(n_bins=10**7).fit(rng.normal(size=(5, 3)))


def test_empty_cell_is_moved_onto_the_farthest_point():
    X = np.array([[0.0], [1.0], [2.0], [9.0]])
    # The centre at 100 attracts no point; it must take the point farthest from its centre.
    disc = VoronoiDiscretizer(2, init=np.array([[1.0], [100.0]]), tol=0.0).fit(X)
    np.testing.assert_allclose(np.sort(disc.cluster_centers_.ravel()), [1.0, 9.0])
    assert np.bincount(disc.labels_).tolist() in ([3, 1], [1, 3])


def test_coincident_initial_centres_still_end_in_a_valid_partition():
    rng = np.random.default_rng(6)
    X = rng.normal(size=(400, 2))
    init = np.repeat(X[:5], 2, axis=0)  # every centre given twice
    disc = VoronoiDiscretizer(10, init=init, tol=0.0).fit(X)
    _, d2 = naive_nearest(X, disc.cluster_centers_)
    assigned = ((X - disc.cluster_centers_[disc.labels_]) ** 2).sum(axis=1)
    np.testing.assert_allclose(assigned, d2, rtol=1e-9, atol=1e-12)
    assert np.bincount(disc.labels_, minlength=10).min() >= 1


# --- scikit-learn conventions (issue 10, items 8 and 11) ---------------------------------------

from sklearn.utils.estimator_checks import parametrize_with_checks  # noqa: E402

_DISCRETIZERS = [VoronoiDiscretizer(n_cells=3, rng=0), GridDiscretizer(n_bins=3)]


def _check_name(check) -> str:
    return getattr(check, "func", check).__name__


@parametrize_with_checks(_DISCRETIZERS)
def test_scikit_learn_estimator_checks(estimator, check):
    if _check_name(check) == "check_array_api_input":
        # scipy reads SCIPY_ARRAY_API once, when it is imported, and sklearn skips this check
        # without it: run it in a process of its own that sets it, so that it is checked, not
        # reported as skipped.
        _run_in_array_api_process(estimator, check)
    else:
        check(estimator)


def _run_in_array_api_process(estimator, check):
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, sys\n"
        "from sklearn.utils.estimator_checks import check_array_api_input\n"
        "from infocontrol import GridDiscretizer, VoronoiDiscretizer\n"
        "estimator = eval(sys.argv[1])\n"
        "check_array_api_input(type(estimator).__name__, estimator, **json.loads(sys.argv[2]))\n"
    )
    env = {**os.environ, "SCIPY_ARRAY_API": "1"}
    argv = [sys.executable, "-c", code, repr(estimator), json.dumps(check.keywords)]
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]


@pytest.mark.parametrize("disc", _DISCRETIZERS, ids=lambda d: type(d).__name__)
def test_transform_is_a_column_predict_is_1d_and_a_pipeline_goes_on(disc):
    from sklearn.base import clone
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import OneHotEncoder

    X = np.random.default_rng(0).normal(size=(60, 2))
    fitted = clone(disc).fit(X)
    labels = fitted.predict(X)
    assert labels.shape == (60,) and labels.dtype == np.int64
    np.testing.assert_array_equal(fitted.transform(X), labels[:, None])
    np.testing.assert_array_equal(clone(disc).fit_transform(X), labels[:, None])
    np.testing.assert_array_equal(clone(disc).fit_predict(X), labels)
    name = type(disc).__name__.lower()
    assert fitted.get_feature_names_out().tolist() == [f"{name}0"]
    # A step after the discretizer sees one categorical column.
    pipe = make_pipeline(clone(disc), OneHotEncoder(sparse_output=False)).fit(X)
    onehot = pipe.transform(X)
    assert onehot.shape == (60, len(np.unique(labels)))
    np.testing.assert_array_equal(onehot.argmax(axis=1), np.unique(labels, return_inverse=True)[1])
    frame = clone(disc).set_output(transform="pandas").fit(X).transform(X)
    assert list(frame.columns) == [f"{name}0"]
    np.testing.assert_array_equal(frame.to_numpy()[:, 0], labels)


@pytest.mark.parametrize("disc", _DISCRETIZERS, ids=lambda d: type(d).__name__)
def test_bad_data_gets_scikit_learn_messages(disc):
    import scipy.sparse

    X = np.random.default_rng(0).normal(size=(20, 2))
    with pytest.raises(ValueError, match="Reshape your data"):
        disc.fit(X[:, 0])
    with pytest.raises(ValueError, match="0 sample"):
        disc.fit(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="Complex data not supported"):
        disc.fit(X + 1j)
    with pytest.raises(TypeError, match="Sparse data was passed"):
        disc.fit(scipy.sparse.csr_matrix(X))
    fitted = disc.fit(X)
    with pytest.raises(ValueError, match="X has 3 features, but .* is expecting 2 features"):
        fitted.predict(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="Reshape your data"):
        fitted.predict(X[:, 0])


# --- any finite input (issue 10, item 7) -------------------------------------------------------


def _exact_nearest(centres, row):
    """Nearest centre by exact rational arithmetic (floats are rationals)."""
    from fractions import Fraction

    x = [Fraction(v) for v in row]
    dist = [sum((xi - Fraction(c)) ** 2 for xi, c in zip(x, cen, strict=True)) for cen in centres]
    return int(min(range(len(dist)), key=dist.__getitem__))


@pytest.mark.parametrize("exponent", [510, 512, 1000, -565, -1000, 0])
def test_voronoi_is_exact_at_any_scale(exponent):
    # 2**510 ~ 3e153, 2**512 ~ 1e154, 2**-565 ~ 1e-170: squared distances over- or underflow.
    base = np.random.default_rng(0).normal(size=(400, 3))
    ref = VoronoiDiscretizer(7, rng=0).fit(base)
    X = np.ldexp(base, exponent)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an inertia beyond 1.8e308 is inf
        disc = VoronoiDiscretizer(7, rng=0).fit(X)
    np.testing.assert_array_equal(disc.labels_, ref.labels_)
    np.testing.assert_array_equal(disc.cluster_centers_, np.ldexp(ref.cluster_centers_, exponent))
    np.testing.assert_array_equal(disc.predict(X), ref.labels_)
    with np.errstate(over="ignore"):
        assert disc.inertia_ == np.ldexp(ref.inertia_, 2 * exponent)
    assert disc.n_iter_ == ref.n_iter_


def test_voronoi_warns_when_the_inertia_leaves_the_float_range():
    X = np.ldexp(np.random.default_rng(0).normal(size=(50, 2)), 600)
    with pytest.warns(RuntimeWarning, match="inertia .* exceeds the float64 range"):
        disc = VoronoiDiscretizer(3, rng=0).fit(X)
    assert disc.inertia_ == np.inf and np.all(np.isfinite(disc.cluster_centers_))


@pytest.mark.parametrize("fit_exponent", [0, 600, -600])
@pytest.mark.parametrize("far", [1e20, 1e100, 1e155, 1e300, 1.7e308, 1e-170])
def test_voronoi_predict_labels_far_rows_exactly(fit_exponent, far):
    base = np.random.default_rng(1).normal(size=(200, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        disc = VoronoiDiscretizer(6, rng=0).fit(np.ldexp(base, fit_exponent))
    rows = np.array([[far, 0.5 * far], [-far, 0.25 * far], [0.1 * far, -far], [far, far]])
    labels = disc.predict(rows)
    assert labels.dtype == np.int64 and np.all((labels >= 0) & (labels < 6))
    expected = [_exact_nearest(disc.cluster_centers_, r) for r in rows]
    assert labels.tolist() == expected


def test_voronoi_names_coordinates_whose_squares_vanish():
    X = np.array([[1.0, 0.0], [1.0, 1e-200], [1.0, 2e-200], [1.0, 3e-200]])
    with pytest.raises(ValueError, match="4 distinct points.*squares vanish"):
        VoronoiDiscretizer(3, rng=0).fit(X)


def test_grid_puts_far_values_in_the_edge_bins():
    grid = GridDiscretizer(n_bins=[4, 3], bounds=[[0.0, 1.0], [-1.0, 1.0]]).fit(np.zeros((1, 2)))
    rows = [[1e18, 0.0], [-1e18, 0.0], [1.7e308, -1.7e308], [0.5, 1e300], [-1.7e308, 5e-324]]
    assert grid.predict(rows).tolist() == [3 * 3 + 1, 0 * 3 + 1, 3 * 3 + 0, 2 * 3 + 2, 1]
    wide = GridDiscretizer(n_bins=4, bounds=[[-1.5e308, 1.5e308]]).fit(np.zeros((1, 1)))
    assert wide.predict([[-1.7e308], [-1e308], [0.0], [1e308], [1.79e308]]).tolist() == [
        0,
        0,
        2,
        3,
        3,
    ]

"""Properties of the feature maps for any finite observation, inside the box or not."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from infocontrol.learning import RBF, FixedSparse, TileCoding

LOW = np.array([-1.0, 0.0, 0.0, 0.0])
HIGH = np.array([1.0, 5.0, 0.001, 2.0])  # one very narrow column, one categorical (index 3)
finite = st.floats(-1e6, 1e6, allow_nan=False)
observations = arrays(np.float64, (7, 4), elements=finite)


@given(observations, st.integers(1, 30))
def test_fixed_sparse_has_exactly_one_bin_per_column(X, bins):
    rep = FixedSparse(LOW, HIGH, bins=bins, categorical=[3])
    phi = rep.transform(X)
    assert set(np.unique(phi)) <= {0.0, 1.0}
    offsets = np.r_[0, np.cumsum(rep.bins_)]
    for j in range(4):
        np.testing.assert_array_equal(phi[:, offsets[j] : offsets[j + 1]].sum(axis=1), 1.0)
    inside = np.clip(X, LOW, HIGH)  # clipping is the documented treatment of the outside
    np.testing.assert_array_equal(rep.transform(inside), phi)


@given(
    observations, st.integers(1, 9), st.integers(1, 6), st.sampled_from(["asymmetric", "random"])
)
def test_tile_coding_has_one_tile_per_tiling(X, n_tilings, tiles, offsets):
    rep = TileCoding(LOW, HIGH, n_tilings=n_tilings, tiles_per_dim=tiles, offsets=offsets, rng=0)
    phi = rep.transform(X)
    per_tiling = rep.n_features // n_tilings
    blocks = phi.reshape(len(X), n_tilings, per_tiling)
    np.testing.assert_array_equal(blocks.sum(axis=2), 1.0)
    np.testing.assert_array_equal(rep.transform(np.clip(X, LOW, HIGH)), phi)


@given(observations, st.booleans(), st.booleans())
def test_rbf_features_are_bounded_and_normalised_on_request(X, normalize, bias):
    rep = RBF(LOW, HIGH, n_centers=6, categorical=[3], normalize=normalize, bias=bias, rng=1)
    phi = rep.transform(X)
    assert np.all((phi >= 0.0) & (phi <= 1.0))
    gauss = phi[:, :6]
    if normalize:
        ok = gauss.sum(axis=1) > 0
        np.testing.assert_allclose(gauss[ok].sum(axis=1), 1.0)
    np.testing.assert_array_equal(phi[:, 6:9].sum(axis=1), 1.0)  # categorical values 0, 1, 2
    if bias:
        np.testing.assert_array_equal(phi[:, -1], 1.0)


def test_nearby_observations_share_tiles_and_distant_ones_do_not():
    rep = TileCoding([0.0, 0.0], [1.0, 1.0], n_tilings=8, tiles_per_dim=8)
    x = np.array([0.5, 0.5])
    shared = [rep.transform(x) @ rep.transform(x + d) for d in (0.0, 0.01, 0.06, 0.3)]
    assert shared[0] == 8
    assert shared[0] >= shared[1] >= shared[2] >= shared[3]
    assert shared[1] > 4 and shared[3] == 0

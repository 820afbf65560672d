"""State representations for the linear learners: RBF, FixedSparse (one-hot bins), TileCoding.

A representation maps an observation in the box ``[low, high]`` to a feature vector of length
``n_features``. The learner never builds that vector: the numba feature maps in
``infocontrol._kernels.features`` write only the active features (index, value) of one
observation, at most ``n_active`` of them, and the update touches only those.

Observations outside ``[low, high]`` are clipped into the box, column by column, before the
features are computed (a state beyond the edge gets the features of the nearest edge);
categorical columns are rounded to the nearest integer value, then clipped. NaN or infinite
observations are rejected with a ValueError.
"""

from __future__ import annotations

import numbers

import numpy as np

from infocontrol._kernels import features as _features
from infocontrol._random import as_generator
from infocontrol._validation import check_float, check_int, check_option

__all__ = ["RBF", "FixedSparse", "TileCoding"]

KIND_RBF = _features.KIND_RBF
KIND_SPARSE = _features.KIND_SPARSE
KIND_TILES = _features.KIND_TILES


def _packed(floats, ints):
    """The (float64, int64) parameter arrays of a representation, in the kernels' layout."""
    fp = np.ascontiguousarray(np.concatenate([np.ravel(f) for f in floats]), dtype=np.float64)
    ip = np.ascontiguousarray(np.concatenate([np.ravel(i) for i in ints]), dtype=np.int64)
    return fp, ip


def _check_box(low, high, owner):
    lo = np.asarray(low, dtype=np.float64)
    hi = np.asarray(high, dtype=np.float64)
    if lo.ndim != 1 or lo.size == 0:
        raise ValueError(
            f"The 'low' parameter of {owner} must be a non-empty 1-D array of bounds. "
            f"Got shape {lo.shape} instead."
        )
    if hi.shape != lo.shape:
        raise ValueError(
            f"The 'high' parameter of {owner} must have the shape of 'low' {lo.shape}. "
            f"Got shape {hi.shape} instead."
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError(
            f"The 'low' and 'high' parameters of {owner} must be finite (clip unbounded "
            "observation spaces to the range the agent can actually reach)."
        )
    return np.ascontiguousarray(lo), np.ascontiguousarray(hi)


def _check_categorical(categorical, lo, hi, owner):
    """Sorted unique column indices; their bounds must be whole numbers with low <= high."""
    n_dims = lo.size
    if categorical is None:
        cols = np.zeros(0, dtype=np.int64)
    else:
        if isinstance(categorical, (str, bytes)) or np.ndim(categorical) != 1:
            raise TypeError(
                f"The 'categorical' parameter of {owner} must be None or a sequence of column "
                f"indices. Got {categorical!r} instead."
            )
        cols = [check_int(c, "categorical", low=0, high=n_dims - 1, owner=owner)
                for c in categorical]  # fmt: skip
        if len(set(cols)) != len(cols):
            raise ValueError(
                f"The 'categorical' parameter of {owner} must not repeat a column. "
                f"Got {list(categorical)!r} instead."
            )
        cols = np.array(sorted(cols), dtype=np.int64)
    is_cat = np.zeros(n_dims, dtype=bool)
    is_cat[cols] = True
    for c in cols:
        if lo[c] != np.round(lo[c]) or hi[c] != np.round(hi[c]) or hi[c] < lo[c]:
            raise ValueError(
                f"Categorical column {c} of {owner} needs whole-number bounds low <= high "
                f"(one feature per value). Got low={lo[c]!r}, high={hi[c]!r} instead."
            )
    bad = np.flatnonzero(~is_cat & (hi <= lo))
    if bad.size:
        raise ValueError(
            f"The 'high' parameter of {owner} must exceed 'low' in every continuous column. "
            f"Got high <= low in columns {bad.tolist()} instead."
        )
    return cols, is_cat


class _Representation:
    """Shared behaviour: bounds, ``transform`` for inspection, and the kernel hook-up."""

    _kind: int
    n_features: int
    n_active: int

    @property
    def n_dims(self) -> int:
        """Length of the observations this representation accepts."""
        return int(self.low.size)

    def transform(self, X) -> np.ndarray:
        """Dense feature vectors of observations (for inspection and tests; learners never call it).

        Parameters
        ----------
        X : array-like of shape (n_dims,) or (n_samples, n_dims)

        Returns
        -------
        ndarray of shape (n_features,) or (n_samples, n_features)
        """
        arr = np.asarray(X, dtype=np.float64)
        single = arr.ndim == 1
        arr = np.atleast_2d(arr)
        if arr.ndim != 2 or arr.shape[1] != self.n_dims:
            raise ValueError(
                f"Observations for {type(self).__name__} must have {self.n_dims} entries "
                f"(shape (n_dims,) or (n_samples, n_dims)). Got shape {np.shape(X)} instead."
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"Observations for {type(self).__name__} contain NaN or inf.")
        idx = np.zeros(self.n_active, dtype=np.int64)
        val = np.zeros(self.n_active, dtype=np.float64)
        out = _features.transform(
            self._kind, np.ascontiguousarray(arr), self._fp, self._ip, self.n_features, idx, val
        )
        return out[0] if single else out

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_dims={self.n_dims}, n_features={self.n_features})"


class RBF(_Representation):
    """Gaussian radial basis functions, plus categorical indicators and a constant bias feature.

    Feature c is ``exp(-0.5 * sum_d ((x_d - mu_cd) / sigma_cd) ** 2)`` over the continuous
    columns d. Each categorical column contributes one indicator per value (exactly one is 1),
    so the learner conditions on it without a distance. As RLPy's ``RBF``: centres drawn
    uniformly in the box, widths ``sigma_cd`` uniform in ``[w_d / r_max, w_d / r_min]`` with
    ``w_d = high_d - low_d``, and a constant feature.

    Parameters
    ----------
    low, high : array-like of shape (n_dims,)
        Bounds of the observation; observations are clipped into them.
    n_centers : int
        Number of Gaussians (>= 1).
    centers : {"random", "grid"} or array-like of shape (n_centers, n_continuous), default "random"
        ``"random"``: uniform in the box (uses ``rng``). ``"grid"``: ``k`` points per
        continuous dimension at the cell midpoints, ``n_centers`` must equal ``k ** n_continuous``.
    widths : float, array-like of shape (n_continuous,) or (n_centers, n_continuous), optional
        Standard deviations in observation units. Default: drawn per centre and dimension
        from ``resolution`` (random centres) or ``w_d / mean(resolution)`` (grid, explicit).
    resolution : float or (float, float), default 2.0
        ``(r_min, r_max)`` for the default widths; a single float means ``r_min = r_max``.
    categorical : sequence of int, optional
        Columns holding whole-number categories in ``[low, high]`` (e.g. a one-hot pick: each
        column with bounds 0 and 1). They are excluded from the Gaussian distance.
    bias : bool, default True
        Append the constant feature 1.
    normalize : bool, default False
        Divide the Gaussians by their sum (the indicators and the bias stay 0/1; RLPy divides
        the bias too).
    rng : None, int, SeedSequence or Generator
        Draws random centres and widths.

    Attributes
    ----------
    n_features : int
        ``n_centers + sum(values per categorical column) + bias``.
    n_active : int
        Features written per observation: ``n_centers + n_categorical + bias`` (the Gaussians
        are dense).
    centers_, widths_ : ndarray of shape (n_centers, n_continuous)

    Raises
    ------
    ValueError, TypeError
        Bad bounds, a non-positive ``n_centers``, a grid size that is not a power, widths <= 0.

    Notes
    -----
    Cost per observation: ``n_centers * n_continuous`` multiply-adds and ``n_centers`` exps.

    References
    ----------
    RLPy, ``rlpy/Representations/RBF.py`` (Geramifard et al., JMLR 16, 2015).

    Examples
    --------
    >>> rep = RBF([0, 0, 0], [1, 1, 1], n_centers=4, categorical=[2], rng=0)
    >>> rep.n_features, rep.n_active
    (7, 6)
    >>> phi = rep.transform([0.5, 0.5, 1.0])
    >>> phi[4:].tolist()  # indicator of category 0, of category 1, bias
    [0.0, 1.0, 1.0]
    """

    _kind = KIND_RBF

    def __init__(
        self,
        low,
        high,
        *,
        n_centers,
        centers="random",
        widths=None,
        resolution=2.0,
        categorical=None,
        bias=True,
        normalize=False,
        rng=None,
    ):
        owner = "RBF"
        self.low, self.high = _check_box(low, high, owner)
        self.n_centers = check_int(n_centers, "n_centers", low=1, owner=owner)
        self.categorical, is_cat = _check_categorical(categorical, self.low, self.high, owner)
        self.bias = bool(bias)
        self.normalize = bool(normalize)
        self.cont_cols = np.flatnonzero(~is_cat).astype(np.int64)
        if self.cont_cols.size == 0:
            raise ValueError(
                "RBF needs at least one continuous (non-categorical) column; "
                "use FixedSparse for purely categorical observations."
            )
        r_min, r_max = self._check_resolution(resolution, owner)
        rng = as_generator(rng, owner)
        lo = self.low[self.cont_cols]
        hi = self.high[self.cont_cols]
        width = hi - lo
        d = self.cont_cols.size
        self._centers_option = centers if isinstance(centers, str) else "explicit"
        if isinstance(centers, str):
            check_option(centers, "centers", ("random", "grid"), owner=owner)
            if centers == "random":
                mu = rng.uniform(lo, hi, size=(self.n_centers, d))
            else:
                k = int(round(self.n_centers ** (1.0 / d)))
                if k**d != self.n_centers:
                    raise ValueError(
                        f"The 'n_centers' parameter of RBF must be k ** {d} for a grid over "
                        f"{d} continuous columns. Got {self.n_centers} instead."
                    )
                axes = [lo[j] + (np.arange(k) + 0.5) * width[j] / k for j in range(d)]
                mu = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
        else:
            mu = np.asarray(centers, dtype=np.float64)
            if mu.shape != (self.n_centers, d) or not np.all(np.isfinite(mu)):
                raise ValueError(
                    f"The 'centers' parameter of RBF must be 'random', 'grid' or a finite "
                    f"array of shape ({self.n_centers}, {d}). Got shape {mu.shape} instead."
                )
        if widths is None:
            if self._centers_option == "random":
                sigma = rng.uniform(width / r_max, width / r_min, size=(self.n_centers, d))
            else:
                sigma = np.broadcast_to(width / (0.5 * (r_min + r_max)), (self.n_centers, d))
        else:
            w = np.asarray(widths, dtype=np.float64)
            try:
                sigma = np.broadcast_to(w, (self.n_centers, d))
            except ValueError:
                raise ValueError(
                    f"The 'widths' parameter of RBF must be a float, shape ({d},) or "
                    f"({self.n_centers}, {d}). Got shape {w.shape} instead."
                ) from None
            if not np.all(np.isfinite(sigma) & (sigma > 0)):
                raise ValueError("The 'widths' parameter of RBF must be finite and > 0.")
        self.centers_ = np.ascontiguousarray(mu, dtype=np.float64)
        self.widths_ = np.ascontiguousarray(sigma, dtype=np.float64)

        cat_n = (self.high[self.categorical] - self.low[self.categorical] + 1).astype(np.int64)
        cat_offset = self.n_centers + np.concatenate([[0], np.cumsum(cat_n)[:-1]]).astype(np.int64)
        n_cat_features = int(cat_n.sum())
        self.n_features = self.n_centers + n_cat_features + int(self.bias)
        self.n_active = self.n_centers + self.categorical.size + int(self.bias)
        n_cont = self.cont_cols.size
        self._fp, self._ip = _packed(
            [self.low, self.high, self.centers_.T, 1.0 / self.widths_.T],
            [
                [self.n_dims, n_cont, self.n_centers, self.categorical.size, int(self.bias),
                 int(self.normalize), self.n_features - 1],
                self.cont_cols, self.categorical, cat_n, cat_offset,
            ],
        )  # fmt: skip
        self._resolution = (r_min, r_max)

    @staticmethod
    def _check_resolution(resolution, owner):
        if isinstance(resolution, numbers.Real):
            r = check_float(resolution, "resolution", low=0, low_open=True, owner=owner)
            return r, r
        pair = list(resolution)
        if len(pair) != 2:
            raise ValueError(
                f"The 'resolution' parameter of {owner} must be a float or a pair "
                f"(r_min, r_max). Got {resolution!r} instead."
            )
        r_min = check_float(pair[0], "resolution", low=0, low_open=True, owner=owner)
        r_max = check_float(pair[1], "resolution", low=r_min, owner=owner)
        return r_min, r_max

    def get_config(self) -> dict:
        """JSON-serialisable description (the drawn centres and widths are not included)."""
        return {
            "representation": "RBF",
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "n_centers": self.n_centers,
            "centers": self._centers_option,
            "resolution": list(self._resolution),
            "categorical": self.categorical.tolist(),
            "bias": self.bias,
            "normalize": self.normalize,
            "n_features": self.n_features,
        }


class FixedSparse(_Representation):
    """One-hot bins per dimension (RLPy's ``IndependentDiscretization``): one active bin per column.

    Column j is cut into ``bins[j]`` equal-width bins over ``[low_j, high_j]``; a categorical
    column gets one bin per whole value in ``[low_j, high_j]``. The feature vector is the
    concatenation of the per-column one-hot vectors, so exactly ``n_dims`` features are 1.

    Parameters
    ----------
    low, high : array-like of shape (n_dims,)
        Bounds; observations are clipped into them (``high`` falls into the last bin).
    bins : int or array-like of int of shape (n_dims,), default 20
        Bins per continuous column (>= 1); ignored for categorical columns.
    categorical : sequence of int, optional
        Columns holding whole-number categories (one feature per value).

    Attributes
    ----------
    n_features : int
        Total number of bins.
    n_active : int
        ``n_dims``.
    bins_ : ndarray of int64, shape (n_dims,)
        Bins per column, categorical columns included.

    Raises
    ------
    ValueError, TypeError
        Bad bounds or bins.

    Notes
    -----
    Cost per observation: O(n_dims). Binary features: RLPy's ``boyan`` step size divides by
    ``n_dims`` (the number of active features).

    References
    ----------
    RLPy, ``rlpy/Representations/IndependentDiscretization.py``.

    Examples
    --------
    >>> rep = FixedSparse([0.0, 0.0], [1.0, 2.0], bins=4, categorical=[1])
    >>> rep.n_features, rep.bins_.tolist()
    (7, [4, 3])
    >>> rep.transform([0.3, 2.0]).nonzero()[0].tolist()  # bin 1 of column 0, value 2 of column 1
    [1, 6]
    """

    _kind = KIND_SPARSE

    def __init__(self, low, high, *, bins=20, categorical=None):
        owner = "FixedSparse"
        self.low, self.high = _check_box(low, high, owner)
        self.categorical, is_cat = _check_categorical(categorical, self.low, self.high, owner)
        n = self.low.size
        if isinstance(bins, numbers.Integral) and not isinstance(bins, bool):
            per_col = [check_int(bins, "bins", low=1, owner=owner)] * n
        else:
            if np.ndim(bins) != 1 or len(bins) != n:
                raise ValueError(
                    f"The 'bins' parameter of FixedSparse must be an int or {n} ints. "
                    f"Got {bins!r} instead."
                )
            per_col = [check_int(b, "bins", low=1, owner=owner) for b in bins]
        b = np.array(per_col, dtype=np.int64)
        b[is_cat] = (self.high[is_cat] - self.low[is_cat] + 1).astype(np.int64)
        self.bins_ = b
        self._bins_option = bins if isinstance(bins, numbers.Integral) else list(per_col)
        offset = np.concatenate([[0], np.cumsum(b)[:-1]]).astype(np.int64)
        self.n_features = int(b.sum())
        self.n_active = n
        self._fp, self._ip = _packed(
            [self.low, self.high], [[n], self.bins_, offset, is_cat.astype(np.int64)]
        )

    def get_config(self) -> dict:
        """JSON-serialisable description."""
        return {
            "representation": "FixedSparse",
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "bins": self._bins_option,
            "categorical": self.categorical.tolist(),
            "n_features": self.n_features,
        }


class TileCoding(_Representation):
    """Tile coding: ``n_tilings`` offset grids over the box, one active tile per tiling.

    Each dimension i is cut into ``tiles_per_dim[i]`` tiles of width ``w_i / tiles_per_dim[i]``;
    tiling t is shifted by ``offsets[t, i]`` tile widths, so it needs ``tiles_per_dim[i] + 1``
    tiles along i to cover the box. Default offsets are Sutton's asymmetric displacements of
    ``tiles3``: ``offsets[t, i] = (t * (2 i + 1) mod n_tilings) / n_tilings``.

    Parameters
    ----------
    low, high : array-like of shape (n_dims,)
        Bounds; observations are clipped into them.
    n_tilings : int
        Number of tilings (>= 1); as many features are active.
    tiles_per_dim : int or array-like of int of shape (n_dims,)
        Tiles across the box in each dimension (>= 1), e.g. 8 for S&B's 8x8 Mountain Car grid.
    offsets : {"asymmetric", "random"}, default "asymmetric"
        ``"random"`` draws ``offsets[t, i]`` uniformly in [0, 1) with ``rng``.
    memory_size : int, optional
        Hash the tiles into this many features (needed when ``n_tilings * prod(tiles + 1)``
        is too large, e.g. in many dimensions). Collisions share a weight, as in an unchecked
        hashing table.
    rng : None, int, SeedSequence or Generator
        Used only by ``offsets="random"``.

    Attributes
    ----------
    n_features : int
        ``n_tilings * prod(tiles_per_dim + 1)``, or ``memory_size``.
    n_active : int
        ``n_tilings``.
    offsets_ : ndarray of shape (n_tilings, n_dims)

    Raises
    ------
    ValueError, TypeError
        Bad bounds, counts or options; a table above 2**26 features without ``memory_size``.

    Notes
    -----
    Cost per observation: O(n_tilings * n_dims). With binary features, a constant step size
    ``alpha`` moves Q(s, a) by ``alpha * n_tilings`` times the TD error (S&B use
    ``alpha = 0.1 / n_tilings`` to ``1.0 / n_tilings`` on Mountain Car).

    References
    ----------
    Sutton & Barto, Reinforcement Learning: An Introduction, 2nd ed., Sect. 9.5.4 and 10.1.

    Examples
    --------
    >>> rep = TileCoding([-1.2, -0.07], [0.5, 0.07], n_tilings=8, tiles_per_dim=8)
    >>> rep.n_features, rep.n_active
    (648, 8)
    >>> int(rep.transform([-0.5, 0.0]).sum())
    8
    """

    _kind = KIND_TILES
    _MAX_FEATURES = 2**26

    def __init__(
        self, low, high, *, n_tilings, tiles_per_dim, offsets="asymmetric", memory_size=None,
        rng=None,
    ):  # fmt: skip
        owner = "TileCoding"
        self.low, self.high = _check_box(low, high, owner)
        bad = np.flatnonzero(self.high <= self.low)
        if bad.size:
            raise ValueError(
                f"The 'high' parameter of TileCoding must exceed 'low' in every column. "
                f"Got high <= low in columns {bad.tolist()} instead."
            )
        n = self.low.size
        self.n_tilings = check_int(n_tilings, "n_tilings", low=1, owner=owner)
        if isinstance(tiles_per_dim, numbers.Integral) and not isinstance(tiles_per_dim, bool):
            tiles = [check_int(tiles_per_dim, "tiles_per_dim", low=1, owner=owner)] * n
        else:
            if np.ndim(tiles_per_dim) != 1 or len(tiles_per_dim) != n:
                raise ValueError(
                    f"The 'tiles_per_dim' parameter of TileCoding must be an int or {n} ints. "
                    f"Got {tiles_per_dim!r} instead."
                )
            tiles = [check_int(t, "tiles_per_dim", low=1, owner=owner) for t in tiles_per_dim]
        self.tiles_per_dim = np.array(tiles, dtype=np.int64)
        self._tiles_option = (
            tiles_per_dim if isinstance(tiles_per_dim, numbers.Integral) else list(tiles)
        )
        self._offsets_option = check_option(offsets, "offsets", ("asymmetric", "random"),
                                            owner=owner)  # fmt: skip
        if offsets == "asymmetric":
            t = np.arange(self.n_tilings)[:, None]
            i = np.arange(n)[None, :]
            off = ((t * (2 * i + 1)) % self.n_tilings) / self.n_tilings
        else:
            off = as_generator(rng, owner).uniform(0.0, 1.0, size=(self.n_tilings, n))
        self.offsets_ = np.ascontiguousarray(off, dtype=np.float64)
        side = self.tiles_per_dim + 1
        per_tiling = int(np.prod(side.astype(object)))  # exact: may exceed int64 in many dims
        strides = np.ones(n, dtype=np.int64)
        if memory_size is None:
            total = self.n_tilings * per_tiling
            if total > self._MAX_FEATURES:
                raise ValueError(
                    f"TileCoding with these tiles needs {total} features (> 2**26); pass "
                    "'memory_size' to hash them into a table of that size."
                )
            for j in range(n - 2, -1, -1):
                strides[j] = strides[j + 1] * side[j + 1]
            self.memory_size = None
            self.n_features = total
            params = np.array([per_tiling, 0], dtype=np.int64)
        else:
            self.memory_size = check_int(memory_size, "memory_size", low=1, owner=owner)
            self.n_features = self.memory_size
            params = np.array([0, self.memory_size], dtype=np.int64)
        self.n_active = self.n_tilings
        self._fp, self._ip = _packed(
            [self.low, self.high, self.offsets_],
            [[n, self.n_tilings], params, self.tiles_per_dim, strides],
        )

    def get_config(self) -> dict:
        """JSON-serialisable description."""
        return {
            "representation": "TileCoding",
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "n_tilings": self.n_tilings,
            "tiles_per_dim": self._tiles_option,
            "offsets": self._offsets_option,
            "memory_size": 0 if self.memory_size is None else self.memory_size,
            "n_features": self.n_features,
        }

"""Feature maps of the linear learners: Gaussian RBF, one-hot bins per dimension, tile coding.

Every map writes the *active* features of one observation into preallocated buffers
(``out_idx`` int64, ``out_val`` float64) and returns how many it wrote, so that the learner's
update touches only those entries. Inputs are validated by the wrappers in
``infocontrol.learning.representations``; these kernels clip the observation into the
representation's box (the documented behaviour) and never raise.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from infocontrol._kernels import JIT


@njit(**JIT)
def _clip(x, lo, hi):
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(**JIT)
def _categorical_bin(x, lo, n_values):
    # Round to the nearest value first: one-hot columns often arrive as float32 0.0/1.0.
    k = int(np.floor(x - lo + 0.5))
    if k < 0:
        return 0
    if k >= n_values:
        return n_values - 1
    return k


@njit(**JIT)
def rbf_features(
    obs, low, high, cont_cols, centers, inv_widths, cat_cols, cat_n, cat_offset, flags,
    out_idx, out_val,
):  # fmt: skip
    """Gaussians on the continuous columns, one indicator per categorical column, a bias.

    Layout: ``[g_0 .. g_{C-1}, categorical indicators (cat_offset[j] + value), bias]``.
    ``flags = [bias, normalize]``; normalisation divides the Gaussians (only) by their sum.
    """
    n_centers = centers.shape[0]
    n_cont = cont_cols.shape[0]
    total = 0.0
    for c in range(n_centers):
        s = 0.0
        for j in range(n_cont):
            col = cont_cols[j]
            z = (_clip(obs[col], low[col], high[col]) - centers[c, j]) * inv_widths[c, j]
            s += z * z
        g = np.exp(-0.5 * s)
        out_idx[c] = c
        out_val[c] = g
        total += g
    if flags[1] != 0 and total > 0.0:
        for c in range(n_centers):
            out_val[c] /= total
    n = n_centers
    for j in range(cat_cols.shape[0]):
        col = cat_cols[j]
        out_idx[n] = cat_offset[j] + _categorical_bin(obs[col], low[col], cat_n[j])
        out_val[n] = 1.0
        n += 1
    if flags[0] != 0:
        out_idx[n] = flags[2]
        out_val[n] = 1.0
        n += 1
    return n


@njit(**JIT)
def sparse_features(obs, low, high, bins, offset, categorical, out_idx, out_val):
    """One active bin per column (RLPy's IndependentDiscretization): ``offset[j] + bin_j``."""
    for j in range(obs.shape[0]):
        if categorical[j] != 0:
            b = _categorical_bin(obs[j], low[j], bins[j])
        else:
            u = (_clip(obs[j], low[j], high[j]) - low[j]) / (high[j] - low[j])
            b = int(np.floor(u * bins[j]))
            if b >= bins[j]:  # the upper edge belongs to the last bin
                b = bins[j] - 1
        out_idx[j] = offset[j] + b
        out_val[j] = 1.0
    return obs.shape[0]


@njit(**JIT)
def tile_features(obs, low, high, tiles, offsets, strides, params, out_idx, out_val):
    """One active tile per tiling; ``params = [tiles_per_tiling, memory_size or 0]``.

    Tiling t shifts dimension i by ``offsets[t, i]`` tile widths (in [0, 1)), so each tiling has
    ``tiles[i] + 1`` tiles along i. With ``memory_size`` the tile coordinates are hashed into
    that many features (collisions are allowed, as with an unchecked hashing table).
    """
    n_tilings = offsets.shape[0]
    n_dims = obs.shape[0]
    per_tiling = params[0]
    memory = params[1]
    for t in range(n_tilings):
        index = 0
        h = np.uint64(t) * np.uint64(0x9E3779B97F4A7C15)
        for i in range(n_dims):
            u = (_clip(obs[i], low[i], high[i]) - low[i]) / (high[i] - low[i])
            coord = int(np.floor(u * tiles[i] + offsets[t, i]))
            if coord > tiles[i]:  # only reachable through rounding at the upper edge
                coord = tiles[i]
            index += coord * strides[i]
            h = (h ^ np.uint64(coord + 1 + 131 * i)) * np.uint64(0x100000001B3)
        if memory > 0:
            out_idx[t] = np.int64(h % np.uint64(memory))
        else:
            out_idx[t] = t * per_tiling + index
        out_val[t] = 1.0
    return n_tilings


@njit(**JIT)
def rbf_transform(
    X, low, high, cont_cols, centers, inv_widths, cat_cols, cat_n, cat_offset, flags,
    n_features, out_idx, out_val,
):  # fmt: skip
    out = np.zeros((X.shape[0], n_features))
    for r in range(X.shape[0]):
        n = rbf_features(
            X[r], low, high, cont_cols, centers, inv_widths, cat_cols, cat_n, cat_offset,
            flags, out_idx, out_val,
        )  # fmt: skip
        for j in range(n):
            out[r, out_idx[j]] += out_val[j]
    return out


@njit(**JIT)
def sparse_transform(X, low, high, bins, offset, categorical, n_features, out_idx, out_val):
    out = np.zeros((X.shape[0], n_features))
    for r in range(X.shape[0]):
        n = sparse_features(X[r], low, high, bins, offset, categorical, out_idx, out_val)
        for j in range(n):
            out[r, out_idx[j]] += out_val[j]
    return out


@njit(**JIT)
def tile_transform(X, low, high, tiles, offsets, strides, params, n_features, out_idx, out_val):
    out = np.zeros((X.shape[0], n_features))
    for r in range(X.shape[0]):
        n = tile_features(X[r], low, high, tiles, offsets, strides, params, out_idx, out_val)
        for j in range(n):
            out[r, out_idx[j]] += out_val[j]
    return out

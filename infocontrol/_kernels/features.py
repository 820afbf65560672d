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
    obs, low, high, cont_cols, centers_t, inv_widths_t, cat_cols, cat_n, cat_offset, flags,
    out_idx, out_val, cache,
):  # fmt: skip
    """Gaussians on the continuous columns, one indicator per categorical column, a bias.

    Layout: ``[g_0 .. g_{C-1}, categorical indicators (cat_offset[j] + value), bias]``.
    ``centers_t``/``inv_widths_t`` are (n_continuous, n_centers): the inner loop runs over
    centres, contiguous and vectorisable, while each centre's sum keeps the column order.
    ``flags = [bias, normalize, index of the bias]``; normalisation divides the Gaussians (only)
    by their sum.

    ``cache`` (empty: no cache) is ``[valid, x_0 .. x_{n_cont-1}, g_0 .. g_{C-1}]``: the clipped
    continuous inputs and the Gaussians of the last call. When the continuous inputs are
    unchanged (a step that moved nothing and only changed a categorical column) the Gaussians
    are copied instead of recomputed: the same numbers, without the exponentials.
    """
    n_centers = centers_t.shape[1]
    n_cont = cont_cols.shape[0]
    for c in range(n_centers):
        out_idx[c] = c
    hit = cache.shape[0] > 0 and cache[0] != 0.0
    if hit:
        for j in range(n_cont):
            col = cont_cols[j]
            if _clip(obs[col], low[col], high[col]) != cache[1 + j]:
                hit = False
                break
    if hit:
        g_cached = cache[1 + n_cont : 1 + n_cont + n_centers]
        for c in range(n_centers):
            out_val[c] = g_cached[c]
    else:
        for c in range(n_centers):
            out_val[c] = 0.0
        for j in range(n_cont):
            col = cont_cols[j]
            x = _clip(obs[col], low[col], high[col])
            mu = centers_t[j]
            inv = inv_widths_t[j]
            for c in range(n_centers):
                z = (x - mu[c]) * inv[c]
                out_val[c] += z * z
        total = 0.0
        for c in range(n_centers):
            g = np.exp(-0.5 * out_val[c])
            out_val[c] = g
            total += g
        if flags[1] != 0 and total > 0.0:
            for c in range(n_centers):
                out_val[c] /= total
        if cache.shape[0] > 0:
            for j in range(n_cont):
                col = cont_cols[j]
                cache[1 + j] = _clip(obs[col], low[col], high[col])
            for c in range(n_centers):
                cache[1 + n_cont + c] = out_val[c]
            cache[0] = 1.0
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


# --- packed parameters ---------------------------------------------------------------------
# A Python -> numba call pays for unboxing every array argument (~0.1-0.2 us each), so the
# learner passes each representation's parameters as one float64 and one int64 array; these
# helpers slice them back into the arrays above (views, no copies). Layouts, written by the
# ``_pack`` methods of infocontrol.learning.representations:
#   RBF    ip = [n_dims, n_cont, n_centers, n_cat, bias, normalize, bias_index,
#                cont_cols, cat_cols, cat_n, cat_offset]
#          fp = [low, high, centers_t (n_cont * n_centers), inv_widths_t (same)]
#   sparse ip = [n_dims, bins, offset, categorical]         fp = [low, high]
#   tiles  ip = [n_dims, n_tilings, per_tiling, memory, tiles, strides]
#          fp = [low, high, offsets (n_tilings * n_dims)]
KIND_RBF = 0
KIND_SPARSE = 1
KIND_TILES = 2


@njit(**JIT)
def rbf_packed(obs, fp, ip, out_idx, out_val, cache):
    d, n_cont, n_c, n_cat = ip[0], ip[1], ip[2], ip[3]
    flags = ip[4:7]
    o = 7
    cont_cols = ip[o : o + n_cont]
    o += n_cont
    cat_cols = ip[o : o + n_cat]
    cat_n = ip[o + n_cat : o + 2 * n_cat]
    cat_offset = ip[o + 2 * n_cat : o + 3 * n_cat]
    m = n_cont * n_c
    centers_t = fp[2 * d : 2 * d + m].reshape((n_cont, n_c))
    inv_t = fp[2 * d + m : 2 * d + 2 * m].reshape((n_cont, n_c))
    return rbf_features(
        obs, fp[:d], fp[d : 2 * d], cont_cols, centers_t, inv_t, cat_cols, cat_n, cat_offset,
        flags, out_idx, out_val, cache,
    )  # fmt: skip


@njit(**JIT)
def sparse_packed(obs, fp, ip, out_idx, out_val):
    d = ip[0]
    return sparse_features(
        obs, fp[:d], fp[d : 2 * d], ip[1 : 1 + d], ip[1 + d : 1 + 2 * d],
        ip[1 + 2 * d : 1 + 3 * d], out_idx, out_val,
    )  # fmt: skip


@njit(**JIT)
def tile_packed(obs, fp, ip, out_idx, out_val):
    d, n_t = ip[0], ip[1]
    offsets = fp[2 * d : 2 * d + n_t * d].reshape((n_t, d))
    return tile_features(
        obs, fp[:d], fp[d : 2 * d], ip[4 : 4 + d], offsets, ip[4 + d : 4 + 2 * d], ip[2:4],
        out_idx, out_val,
    )  # fmt: skip


def rbf_cache_size(ip):
    """Length of the cache that :func:`packed_features` keeps for an RBF (``ip`` packed)."""
    return 1 + int(ip[1]) + int(ip[2])


@njit(**JIT)
def packed_features(kind, obs, fp, ip, out_idx, out_val, cache):
    """The active features of ``obs``; ``cache`` (RBF only, may be empty) as in rbf_features."""
    if kind == KIND_RBF:
        return rbf_packed(obs, fp, ip, out_idx, out_val, cache)
    if kind == KIND_SPARSE:
        return sparse_packed(obs, fp, ip, out_idx, out_val)
    return tile_packed(obs, fp, ip, out_idx, out_val)


@njit(**JIT)
def transform(kind, X, fp, ip, n_features, out_idx, out_val):
    """Dense feature matrix of the rows of X (inspection and tests)."""
    out = np.zeros((X.shape[0], n_features))
    no_cache = np.zeros(0)
    for r in range(X.shape[0]):
        n = packed_features(kind, X[r], fp, ip, out_idx, out_val, no_cache)
        for j in range(n):
            out[r, out_idx[j]] += out_val[j]
    return out

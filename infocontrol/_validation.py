"""Validation at the public edge: every check raises an error that names the parameter.

The message shape follows scikit-learn: "The 'n_cells' parameter of VoronoiDiscretizer must be an
int in the range [1, inf). Got 0 instead." Kernels never validate; wrappers call these first.
"""

from __future__ import annotations

import numbers

import numpy as np


def _owner(owner: str | None) -> str:
    return f" of {owner}" if owner else ""


def check_int(value, name: str, *, low=None, high=None, owner: str | None = None) -> int:
    """Return ``value`` as an int in [low, high] or raise TypeError/ValueError naming ``name``."""
    lo = "-inf" if low is None else str(low)
    hi = "inf" if high is None else str(high)
    rng = f"[{lo}, {hi}{']' if high is not None else ')'}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(
            f"The '{name}' parameter{_owner(owner)} must be an int in the range {rng}. "
            f"Got {value!r} of type {type(value).__name__} instead."
        )
    value = int(value)
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(
            f"The '{name}' parameter{_owner(owner)} must be an int in the range {rng}. "
            f"Got {value!r} instead."
        )
    return value


def check_float(
    value,
    name: str,
    *,
    low=None,
    high=None,
    low_open=False,
    high_open=False,
    owner: str | None = None,
) -> float:
    """Return ``value`` as a finite float in the given interval or raise naming ``name``."""
    lb = "(" if low_open else "["
    rb = ")" if (high_open or high is None) else "]"
    rng = f"{lb}{'-inf' if low is None else low}, {'inf' if high is None else high}{rb}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(
            f"The '{name}' parameter{_owner(owner)} must be a float in the range {rng}. "
            f"Got {value!r} of type {type(value).__name__} instead."
        )
    value = float(value)
    bad = not np.isfinite(value)
    if low is not None:
        bad |= value <= low if low_open else value < low
    if high is not None:
        bad |= value >= high if high_open else value > high
    if bad:
        raise ValueError(
            f"The '{name}' parameter{_owner(owner)} must be a float in the range {rng}. "
            f"Got {value!r} instead."
        )
    return value


def check_bool(value, name: str, *, owner: str | None = None) -> bool:
    """Return ``value`` if it is a bool (numpy's included) or raise TypeError naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(
            f"The '{name}' parameter{_owner(owner)} must be a bool. Got {value!r} of type "
            f"{type(value).__name__} instead."
        )
    return bool(value)


def check_option(value, name: str, options, *, owner: str | None = None):
    """Return ``value`` if it is one of ``options``; otherwise list the valid ones."""
    if not isinstance(value, str) or value not in options:
        valid = ", ".join(repr(o) for o in options)
        raise ValueError(
            f"The '{name}' parameter{_owner(owner)} must be one of {valid}. Got {value!r} instead."
        )
    return value


def check_not_masked(x, name: str, *, owner: str | None = None):
    """Return ``x`` unless it is a numpy masked array with masked entries; then raise.

    ``np.asarray`` drops a mask silently, so every conversion below calls this first (a
    wrapper that converts with ``np.asarray`` itself must call it before). A masked array
    with no masked entry holds only valid values and passes.
    """
    if isinstance(x, np.ma.MaskedArray):
        mask = np.ma.getmaskarray(x)
        if mask.any():
            raise ValueError(
                f"The '{name}' parameter{_owner(owner)} must be an array without masked entries "
                "(numpy masked arrays are not applied: the masked values would be counted). Got "
                f"a masked array with {int(mask.sum())} of {mask.size} entries masked instead. "
                "Pass only the valid samples, the same ones in every array, e.g. "
                "keep = ~np.ma.getmaskarray(x), then x.data[keep]."
            )
    return x


def check_labels(x, name: str, *, allow_empty: bool = False) -> np.ndarray:
    """Return integer labels as a contiguous 1-D int64 array.

    Accepts any integer dtype, and floats that hold whole numbers (e.g. labels read from a CSV).
    Rejects NaN/inf, non-whole floats, negative labels, non-1-D input and (unless allowed) empty
    input, always naming ``name``.
    """
    check_not_masked(x, name)
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise ValueError(f"'{name}' must be a 1-D array of integer labels; got shape {arr.shape}.")
    if arr.size == 0 and not allow_empty:
        raise ValueError(f"'{name}' is empty; at least one sample is needed.")
    if arr.dtype == bool:
        arr = arr.astype(np.int64)
    elif np.issubdtype(arr.dtype, np.floating):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"'{name}' contains NaN or infinite values; integer labels expected.")
        if np.any(arr != np.round(arr)):
            raise ValueError(f"'{name}' contains non-integer values; integer labels expected.")
    elif not np.issubdtype(arr.dtype, np.integer):
        raise TypeError(f"'{name}' must hold integer labels; got an array of dtype {arr.dtype}.")
    # Checked before the cast, which would wrap uint64 labels >= 2**63 to negative ones.
    if arr.size and arr.dtype != np.int64 and arr.max() >= 2**63:
        top = int(arr.max()) if np.issubdtype(arr.dtype, np.integer) else float(arr.max())
        raise ValueError(
            f"'{name}' contains the label {top}, above the largest supported label "
            f"2**63 - 1 = {2**63 - 1} (labels are stored as int64)."
        )
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    if arr.size and arr.min() < 0:
        raise ValueError(f"'{name}' contains negative labels; labels must be >= 0.")
    return arr


def check_same_length(**arrays) -> int:
    """Raise ValueError naming every array when their lengths differ; return the common length."""
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"'{k}' has {n}" for k, n in lengths.items())
        raise ValueError(f"Inputs must have the same length: {desc}.")
    return next(iter(lengths.values()))


def check_finite_2d(X, name: str) -> np.ndarray:
    """Return ``X`` as a C-contiguous float64 2-D array; reject NaN/inf and empty input."""
    check_not_masked(X, name)
    arr = np.asarray(X, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(
            f"'{name}' must be a 2-D array (n_samples, n_features); got shape {arr.shape}."
        )
    if arr.shape[0] == 0:
        raise ValueError(f"'{name}' is empty; at least one sample is needed.")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr).all(axis=1)))
        raise ValueError(f"'{name}' contains NaN or infinite values (in {bad} rows).")
    return np.ascontiguousarray(arr)


def check_counts(counts, name: str = "counts") -> np.ndarray:
    """Return a histogram as a contiguous 1-D int64 array of non-negative whole counts.

    Accepts integer arrays and floats that hold whole numbers. Rejects NaN/inf, negative or
    non-integer counts, non-1-D input, empty input and an all-zero histogram, naming ``name``.
    """
    check_not_masked(counts, name)
    arr = np.asarray(counts)
    if arr.ndim != 1:
        raise ValueError(f"'{name}' must be a 1-D array of counts; got shape {arr.shape}.")
    if arr.size == 0:
        raise ValueError(f"'{name}' is empty; a histogram with at least one bin is needed.")
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise TypeError(f"'{name}' must hold integer counts; got an array of dtype {arr.dtype}.")
    if np.issubdtype(arr.dtype, np.floating):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"'{name}' contains NaN or infinite values; counts expected.")
        if np.any(arr != np.round(arr)):
            raise ValueError(f"'{name}' contains non-integer values; counts must be whole numbers.")
    if np.any(arr < 0):
        raise ValueError(f"'{name}' contains negative values; counts must be >= 0.")
    # Checked before the cast: a float count of 1e30 or a uint64 count >= 2**63 would wrap.
    if arr.max() > MAX_TOTAL:
        _too_large(name, float(np.sum(arr, dtype=np.float64)))
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    if arr.size * int(arr.max()) < 2**63:
        total = int(arr.sum())
    else:  # an int64 sum could wrap: add exactly in Python ints
        total = sum(int(v) for v in arr)
    if total > MAX_TOTAL:
        _too_large(name, total)
    if not total:
        raise ValueError(f"'{name}' sums to zero; at least one observation is needed.")
    return arr


#: Largest histogram total the estimators accept: float64 holds every whole number up to 2**53,
#: so N, N - 1 and each count are exact (beyond it N - 1 == N and the estimates lose meaning).
MAX_TOTAL = 2**53


def _too_large(name: str, total) -> None:
    raise ValueError(
        f"'{name}' must sum to at most 2**53 = {MAX_TOTAL} (the estimators compute in float64, "
        f"which holds every count and the total exactly only up to there). Got a total of "
        f"{float(total):.6g} instead."
    )


def check_base(base, name: str = "base") -> float:
    """Return the natural log of the logarithm base (1.0 for ``None``, i.e. nats)."""
    if base is None:
        return 1.0
    value = check_float(base, name, low=0.0, low_open=True)
    if value == 1.0:
        raise ValueError(
            f"The '{name}' parameter must be a float in the range (0, inf) other than 1, or None "
            f"for nats. Got {base!r} instead."
        )
    return float(np.log(value))


def check_option_or_none(value, name: str, options, *, owner: str | None = None):
    """Like :func:`check_option`, but ``None`` is valid too (and listed)."""
    if value is None:
        return None
    if not isinstance(value, str) or value not in options:
        valid = ", ".join(repr(o) for o in options)
        raise ValueError(
            f"The '{name}' parameter{_owner(owner)} must be None or one of {valid}. "
            f"Got {value!r} instead."
        )
    return value


def check_channel(P, name: str = "P", *, atol: float = 1e-9) -> np.ndarray:
    """Return a channel matrix P[x, y] = p(y | x) as C-contiguous float64; rows must sum to 1."""
    check_not_masked(P, name)
    arr = np.asarray(P)
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise TypeError(f"'{name}' must be a numeric 2-D array; got dtype {arr.dtype}.")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if arr.ndim != 2:
        raise ValueError(
            f"'{name}' must be a 2-D array (n_inputs, n_outputs) with P[x, y] = p(y | x); "
            f"got shape {arr.shape}."
        )
    if arr.size == 0:
        raise ValueError(f"'{name}' is empty; at least one input and one output are needed.")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"'{name}' contains NaN or infinite values.")
    if np.any(arr < 0):
        raise ValueError(f"'{name}' contains negative probabilities.")
    sums = arr.sum(axis=1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > atol)
    if bad.size:
        raise ValueError(
            f"The rows of '{name}' must sum to 1 (P[x, y] = p(y | x)); row {int(bad[0])} sums to "
            f"{sums[bad[0]]!r} ({bad.size} rows off by more than {atol})."
        )
    return arr

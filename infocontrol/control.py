"""Control information of an MDP: the per-state mutual information between action and next state.

Fleer & Ritter (ICANN 2017), eqs. (1)-(4): for each state s, M_s = H_s(S') - H_s(S' | A), and its
expectation over states. Estimated from (s, a, s') integer labels in one pass of numba kernels.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass

import numpy as np
import xarray as xr

from infocontrol._kernels import control as _ck
from infocontrol._random import as_seed_sequence
from infocontrol._validation import (
    check_base,
    check_channel,
    check_int,
    check_labels,
    check_not_masked,
    check_option,
    check_option_or_none,
    check_same_length,
)
from infocontrol.estimators import (
    _DEFAULT_PARTITIONS,
    _DEFAULT_SHUFFLES,
    ENTROPY_ESTIMATORS,
    MI_CORRECTIONS,
    _extrapolate,
)
from infocontrol.exceptions import UndersampledWarning

__all__ = ["ControlInformation", "STATE_WEIGHTS", "control_information"]

#: Names accepted by the ``state_weights`` parameter.
STATE_WEIGHTS = ("visits", "uniform")


@dataclass(frozen=True)
class ControlInformation:
    """Result of :func:`control_information` (and :func:`infocontrol.empowerment`).

    Attributes
    ----------
    expected : float
        The state-weighted mean of the per-state mutual information (eq. 4), in ``units``.
    per_state : xarray.Dataset
        Over dim ``state`` (all labels 0..n_states-1): ``visits``, ``entropy`` (eq. 1),
        ``conditional_entropy`` (eq. 2), ``mutual_information`` (eq. 3, corrected if a correction
        was asked for), ``n_actions_seen``, ``n_next_states_seen``, ``n_pairs_seen`` and
        ``weight``. Unvisited states have visits 0, weight 0 and NaN estimates.
    stderr : float
        Bootstrap standard error of ``expected``; NaN when ``n_bootstrap == 0``.
    ci : tuple of float
        95% bootstrap percentile interval of ``expected``; (nan, nan) when ``n_bootstrap == 0``.
    n_samples : int
        Number of (s, a, s') transitions.
    n_states_visited : int
        Number of states with at least one transition.
    mean_samples_per_state : float
        n_samples / n_states_visited.
    mean_samples_per_state_action : float
        n_samples / (number of visited (state, action) pairs). Below ~5 the plug-in conditional
        entropy is near 0 and the plug-in MI is mostly next-state spread (see
        docs/guide/estimators.md).
    estimator : str
        Entropy estimator used.
    correction : str
        MI correction used, ``"none"`` if none.
    units : str
        ``"nats"``, ``"bits"`` or ``"log base b"``.
    n_bootstrap : int
        Number of bootstrap replicates behind ``stderr`` and ``ci``.
    """

    expected: float
    per_state: xr.Dataset
    stderr: float
    ci: tuple[float, float]
    n_samples: int
    n_states_visited: int
    mean_samples_per_state: float
    mean_samples_per_state_action: float
    estimator: str
    correction: str
    units: str
    n_bootstrap: int


# --- shared by control_information and empowerment -------------------------------------------


def _units(base) -> str:
    if base is None:
        return "nats"
    if float(base) == 2.0:
        return "bits"
    return f"log base {float(base):g}"


def _sparse(top: int, n: int) -> bool:
    """Labels whose range is large next to the samples are relabelled (as the estimators do)."""
    return top > 2 * n + 1024


def _relabel(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sorted distinct labels, codes 0..k-1): order-preserving, so every sort inside the
    kernels, hence every floating-point sum, runs in the same order as on the raw labels."""
    uniq, codes = np.unique(labels, return_inverse=True)
    return uniq, np.ascontiguousarray(codes.ravel(), dtype=np.int64)


@dataclass(frozen=True)
class _Layout:
    """Where the kernels' compact state rows go in the output (None: they are the output)."""

    states: np.ndarray | None  # original label of each compact state row
    n_states: int  # size of the state space: n_states, or the largest label + 1
    n_out: int  # length of the output's state dim
    coords: np.ndarray | None  # the output's state coordinate (None: 0..n_out-1)
    actions: np.ndarray | None  # original label of each compact action (for a policy)


def _label_column(x, name: str):
    """A one-column 2-D array of labels (e.g. ``random_walk``'s observations of a Discrete
    space, or a discretizer's ``transform``) as 1-D; wider arrays are refused with a hint."""
    if hasattr(x, "__array__"):  # an ndarray, a masked array, a DataFrame column...
        arr = np.asarray(check_not_masked(x, name))
        if arr.ndim == 2 and arr.shape[1] == 1:
            return arr[:, 0]
        if arr.ndim == 2:
            raise ValueError(
                f"'{name}' must be a 1-D array of integer labels or a single (n_samples, 1) "
                f"column; got shape {arr.shape}. Label multi-column observations first, e.g. "
                "with Transitions.exact_labels() or a discretizer."
            )
    return x


def _check_transitions(states, actions, next_states, n_states, n_actions):
    """Validate (s, a, s') labels; return int64 codes, n_states, n_actions, n_next and a layout.

    Sparse labels (e.g. one label of 2**40 among a few samples) are relabelled to 0..k-1 so that
    memory and time follow the samples and distinct labels, not the largest label.
    """
    s = check_labels(_label_column(states, "states"), "states")
    a = check_labels(_label_column(actions, "actions"), "actions")
    sp = check_labels(_label_column(next_states, "next_states"), "next_states")
    n = check_same_length(states=s, actions=a, next_states=sp)
    top_s = int(s.max()) + 1
    top_sp = int(sp.max()) + 1
    if n_states is None:
        n_out = max(top_s, top_sp)
    else:
        n_out = check_int(n_states, "n_states", low=1)
        for name, top in (("states", top_s), ("next_states", top_sp)):
            if top > n_out:
                raise ValueError(
                    f"'{name}' contains the label {top - 1}, but n_states={n_out}: labels must "
                    "be in [0, n_states)."
                )
    top_a = int(a.max()) + 1
    if n_actions is None:
        n_actions = top_a
    else:
        n_actions = check_int(n_actions, "n_actions", low=1)
        if top_a > n_actions:
            raise ValueError(
                f"'actions' contains the label {top_a - 1}, but n_actions={n_actions}: labels "
                "must be in [0, n_actions)."
            )
    state_labels, coords, n_rows = None, None, n_out
    if _sparse(n_out, n):
        state_labels, s = _relabel(s)
        n_rows = int(state_labels.size)
        if n_states is None:  # the output covers the labels that occur, as its coordinate
            coords = np.union1d(state_labels, sp)
    action_labels = None
    if _sparse(top_a, n):
        action_labels, a = _relabel(a)
    layout = _Layout(
        state_labels, n_out, n_out if coords is None else int(coords.size), coords, action_labels
    )
    n_compact_actions = n_actions if action_labels is None else int(action_labels.size)
    n_next = top_sp
    if _sparse(n_next, n) or n_next > (2**62) // max(n_compact_actions, 1):
        # (action, next state) keys stay small (and never overflow int64).
        uniq, sp = _relabel(sp)
        n_next = int(uniq.size)
    return s, a, sp, n_rows, n_actions, n_next, layout


_FILL = {
    "visits": 0,
    "weight": 0.0,
    "n_actions_seen": 0,
    "n_next_states_seen": 0,
    "n_pairs_seen": 0,
}


def _expand(per_state: dict, layout: _Layout) -> dict:
    """Per-state columns of the compact state rows placed at their rows of the output."""
    if layout.states is None:
        return per_state
    where = (
        layout.states if layout.coords is None else np.searchsorted(layout.coords, layout.states)
    )
    out = {}
    for name, values in per_state.items():
        values = np.asarray(values)
        column = np.full(layout.n_out, _FILL.get(name, np.nan), dtype=values.dtype)
        column[where] = values
        out[name] = column
    return out


def _state_weights(visits: np.ndarray, mode: str, usable: np.ndarray) -> np.ndarray:
    mask = (visits > 0) & usable
    w = np.where(mask, visits, 0).astype(np.float64) if mode == "visits" else mask.astype(float)
    total = w.sum()
    return w / total if total > 0 else w


def _bootstrap(estimate_expected, n, children, progress: bool, what: str):
    """Bootstrap over transitions: resample indices, re-estimate the expectation."""
    values = np.empty(len(children))
    iterator = range(len(children))
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(iterator, desc=f"bootstrap {what}", unit="replicate")
    for b in iterator:
        gen = np.random.default_rng(children[b])
        idx = gen.integers(0, n, size=n)
        values[b] = estimate_expected(idx, gen)
    finite = values[np.isfinite(values)]
    if finite.size < 2:
        return math.nan, (math.nan, math.nan)
    stderr = float(np.std(finite, ddof=1))
    lo, hi = np.percentile(finite, [2.5, 97.5])
    return stderr, (float(lo), float(hi))


def _dataset(per_state: dict, units: str, attrs: dict, coords=None) -> xr.Dataset:
    long_names = {
        "visits": ("number of transitions from the state", "1"),
        "weight": ("weight of the state in the expectation", "1"),
        "entropy": ("entropy of the next state, H_s(S') (eq. 1)", units),
        "conditional_entropy": ("conditional entropy of the next state, H_s(S'|A) (eq. 2)", units),
        "mutual_information": ("mutual information of action and next state, M_s (eq. 3)", units),
        "empowerment": ("channel capacity of p(s'|s, a) over the actions seen", units),
        "n_actions_seen": ("distinct actions taken in the state", "1"),
        "n_next_states_seen": ("distinct next states reached from the state", "1"),
        "n_pairs_seen": ("distinct (action, next state) pairs of the state", "1"),
        "policy_coverage": ("policy mass of the actions seen in the state", "1"),
    }
    n = len(per_state["visits"])
    data_vars = {}
    for name, values in per_state.items():
        long_name, unit = long_names[name]
        data_vars[name] = ("state", values, {"long_name": long_name, "units": unit})
    state = np.arange(n) if coords is None else coords
    return xr.Dataset(data_vars, coords={"state": state}, attrs=attrs)


def _per_state_columns(per: dict, weight: np.ndarray, scale: float) -> dict:
    """The per-state variables shared by control information and empowerment, in the units
    asked for (``scale`` converts nats)."""
    return {
        "visits": per["visits"],
        "weight": weight,
        "entropy": per["entropy"] * scale,
        "conditional_entropy": per["conditional_entropy"] * scale,
        "mutual_information": per["mutual_information"] * scale,
        "n_actions_seen": per["n_actions_seen"],
        "n_next_states_seen": per["n_next_states_seen"],
        "n_pairs_seen": per["n_pairs_seen"],
    }


def _finish(
    expected,
    per_state,
    stderr,
    ci,
    n,
    n_pairs_total,
    estimator,
    correction,
    base,
    attrs,
    n_bootstrap,
    layout,
):
    per_state = _expand(per_state, layout)
    visits = per_state["visits"]
    n_visited = int(np.count_nonzero(visits))
    units = _units(base)
    attrs = {**attrs, "units": units, "expected": float(expected)}
    return ControlInformation(
        expected=float(expected),
        per_state=_dataset(per_state, units, attrs, layout.coords),
        stderr=float(stderr),
        ci=(float(ci[0]), float(ci[1])),
        n_samples=int(n),
        n_states_visited=n_visited,
        mean_samples_per_state=n / n_visited,
        mean_samples_per_state_action=n / max(int(n_pairs_total), 1),
        estimator=estimator,
        correction=correction or "none",
        units=units,
        n_bootstrap=int(n_bootstrap),
    )


# --- control information ----------------------------------------------------------------------


def _per_state_mi(
    s, a, sp, n_states, n_next, code, correction, policy, gen, n_shuffles, n_partitions
):
    """Per-state arrays (before the state weighting) for one data set."""
    order, offsets = _ck.group_by_state(s, n_states)
    a_sorted = np.ascontiguousarray(a[order])
    sp_sorted = np.ascontiguousarray(sp[order])
    want_bayes = correction == "panzeri_treves"
    h, hc, n_act, n_nxt, n_pairs, coverage, r_state, r_pairs = _ck.per_state_entropies(
        offsets, a_sorted, sp_sorted, n_next, code, policy, want_bayes
    )
    visits = np.diff(offsets)
    visited = visits > 0
    mi = h - hc
    if correction == "panzeri_treves":
        bias = np.zeros(n_states)
        bias[visited] = (r_pairs[visited] - (r_state[visited] - 1.0)) / (2.0 * visits[visited])
        mi = mi - bias
    elif correction == "shuffle":
        null = np.zeros(n_states)
        for _ in range(n_shuffles):
            shuffled = _ck.shuffle_within_groups(offsets, a_sorted, gen.random(s.size))
            h0, hc0 = _ck.per_state_entropies(
                offsets, shuffled, sp_sorted, n_next, code, policy, False
            )[:2]
            null += h0 - hc0
        mi = mi - null / n_shuffles
    elif correction == "extrapolation":
        means = []
        positions = np.arange(s.size, dtype=np.int64)
        for n_parts in (2, 4):
            total = np.zeros(n_states)
            used = np.zeros(n_states)
            for _ in range(n_partitions):
                within = _ck.shuffle_within_groups(offsets, positions, gen.random(s.size))
                perm, part_offsets = _ck.split_groups(offsets, within, n_parts)
                hp, hcp = _ck.per_state_entropies(
                    part_offsets, a_sorted[perm], sp_sorted[perm], n_next, code, policy, False
                )[:2]
                mip = (hp - hcp).reshape(n_states, n_parts)
                filled = np.isfinite(mip)
                total += np.where(filled, mip, 0.0).sum(axis=1)
                used += filled.sum(axis=1)
            means.append(np.divide(total, used, out=np.full(n_states, np.nan), where=used > 0))
        mi = _extrapolate(mi, means[0], means[1])
    return {
        "visits": visits,
        "entropy": h,
        "conditional_entropy": hc,
        "mutual_information": np.where(visited, mi, np.nan),
        "n_actions_seen": n_act,
        "n_next_states_seen": n_nxt,
        "n_pairs_seen": n_pairs,
        "coverage": coverage,
    }


def control_information(
    states,
    actions,
    next_states,
    *,
    estimator="plugin",
    correction=None,
    policy=None,
    state_weights="visits",
    n_states=None,
    n_actions=None,
    base=None,
    rng=None,
    n_bootstrap=0,
    n_shuffles=_DEFAULT_SHUFFLES,
    n_partitions=_DEFAULT_PARTITIONS,
    progress=False,
) -> ControlInformation:
    """Per-state and expected mutual information between action and next state of an MDP.

    Parameters
    ----------
    states, actions, next_states : array_like of int, shape (n_samples,) or (n_samples, 1)
        Transitions (s, a, s') as non-negative integer labels (e.g. Voronoi cells and action
        indices). Whole-valued floats are accepted, and so is a single column, such as the
        observations :func:`infocontrol.random_walk` records for a ``Discrete`` observation
        space (for wider observations use :meth:`infocontrol.Transitions.exact_labels`).
    estimator : str, default="plugin"
        Entropy estimator for H_s(S') and each H_s(S' | a), one of
        ``infocontrol.ENTROPY_ESTIMATORS`` (see :func:`infocontrol.entropy`). For ``nsb`` and
        ``shrinkage`` the alphabet of S' in state s is the set of next states seen from s. The
        plug-in default is the literal definition (eqs. 1-4, and ``mutual_info_score`` per
        state); ``measure_control`` defaults to ``grassberger``, less biased at ~20-50 samples
        per state (see Notes).
    correction : {None, "shuffle", "panzeri_treves", "extrapolation"}, default=None
        Bias correction of each M_s, as in :func:`infocontrol.mutual_information`, applied
        state by state (``shuffle`` permutes the actions within each state; ``extrapolation``
        subsamples each state's transitions).
    policy : array_like, shape (n_actions,) or (n_states, n_actions), optional
        P(a | s) to evaluate M_s under; ``None`` uses the empirical frequencies of the actions in
        each state. Rows must sum to 1. Only with ``estimator="plugin"`` and no correction
        (corrections assume the actions were sampled with their empirical frequencies). Actions
        never taken in s are left out and the rest renormalised; ``per_state.policy_coverage``
        records the policy mass that was kept, and states with none carry no weight.
    state_weights : {"visits", "uniform"}, default="visits"
        Weights of eq. (4): the empirical state distribution, or uniform over visited states.
    n_states, n_actions : int, optional
        Number of state and action labels; default: the largest label + 1 (for ``n_states`` the
        largest of ``states`` and ``next_states``, the same state space). ``per_state`` covers
        states 0..n_states-1, except when ``n_states`` is not given and the labels are sparse
        (largest label > 2 n_samples + 1024, e.g. a hash): then it covers the labels that
        occur in ``states`` or ``next_states``, its ``state`` coordinate holding them.
    base : float, optional
        Logarithm base of the results; ``None`` means nats.
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Randomness of the shuffle/extrapolation corrections and of the bootstrap. Independent
        streams are spawned for the estimate and each replicate, so a seed fixes everything.
    n_bootstrap : int, default=0
        Number of bootstrap replicates (transitions resampled with replacement) behind
        ``stderr`` and ``ci``; 0 leaves them NaN.
    n_shuffles : int, default=20
        Permutations averaged by ``correction="shuffle"``.
    n_partitions : int, default=4
        Random partitions averaged per data fraction by ``correction="extrapolation"``.
    progress : bool, default=False
        Show a tqdm progress bar over the bootstrap replicates.

    Returns
    -------
    ControlInformation
        ``expected`` (eq. 4), ``per_state`` (xarray.Dataset over ``state``), ``stderr``, ``ci``
        and the sampling adequacy: ``n_samples``, ``n_states_visited``,
        ``mean_samples_per_state``, ``mean_samples_per_state_action``.

    Raises
    ------
    ValueError
        Empty, negative, NaN or non-integer labels, or neither 1-D nor one column; different
        lengths; labels beyond ``n_states``/``n_actions``; unknown ``estimator``,
        ``correction`` or ``state_weights`` (the message lists the valid names); a policy of
        the wrong shape, with negative entries or rows not summing to 1, or combined with a
        non-plug-in estimator or a correction;
        ``correction="panzeri_treves"`` with an estimator other than ``"plugin"``.
    TypeError
        Non-integer label arrays or parameters of the wrong type.

    Notes
    -----
    M_s = H_s(S') - sum_a P(a|s) H_s(S' | a) (eqs. 1-3), in nats unless ``base`` is given, and
    ``expected`` = sum_s w_s M_s (eq. 4). Samples are grouped by state with a counting sort and by
    (action, next state) with a sort inside each state: O(N log(N / n_states)) time, O(N) memory,
    no Python loop over states. Sparse labels are relabelled to 0..k-1 first (order-preserving,
    so the results are the same), so memory and time follow the samples and the distinct
    labels, not the largest label (a given ``n_states`` sets only the output's length). A
    correction multiplies the cost by ``n_shuffles`` (shuffle) or
    by ``1 + 2 n_partitions`` (extrapolation); ``nsb`` is ~20x slower than the others (its
    values for small histograms are memoised).

    Bias and which combination to use (measured on synthetic MDPs with known p(s'|s, a), 17
    actions, 3-8 next states per (state, action); ``examples/estimator_regimes.py`` prints the
    tables of the user guide, docs/guide/estimators.md):

    - The plug-in M_s is biased **upward**: H_s(S'|A) is underestimated by about
      sum_a (R_sa - 1) / (2 n_s), more than H_s(S') is. At 200 samples per state (~12 per pair)
      it is 3-10% too high; at 20 per state (~1 per pair) plug-in H_s(S'|A) is ~0 and M_s is
      mostly the spread of next states (3-28% too high, depending on the transition noise).
    - >= ~200 samples per state: ``estimator="jackknife"``, or ``correction="extrapolation"``
      with ``plugin`` or ``jackknife``, are within ~1-2%; ``panzeri_treves`` within ~3%.
    - ~50 per state (~3 per pair): ``estimator="grassberger"``, with or without
      ``correction="extrapolation"``, within ~3-4%.
    - ~20 per state (~1 per pair): nothing is reliable; ``grassberger`` (+ ``extrapolation``)
      errs least (0-13%). Compare action sets at equal sample sizes and check
      ``mean_samples_per_state_action``.
    - ``shuffle`` subtracts the bias of an *independent* pair, which overcorrects when the MI is
      large (-30% at 200 per state): use it to test for the presence of control, not to
      measure it. ``nsb`` and ``shrinkage`` take the next states seen from s as the alphabet
      and come out low.

    The bootstrap resamples transitions independently, which understates the error of strongly
    autocorrelated trajectories (use independent runs for those).

    References
    ----------
    .. [1] C. Fleer, H. Ritter, "Comparing action sets: mutual information as a measure of
       control", ICANN 2017, LNCS 10613, pp. 68-75.
    .. [2] S. Panzeri, A. Treves, "Analytical estimates of limited sampling biases in different
       information measures", Network 7 (1996).

    Examples
    --------
    >>> import infocontrol as ic
    >>> s = [0, 0, 0, 0, 1, 1, 1, 1]
    >>> a = [0, 1, 0, 1, 0, 1, 0, 1]
    >>> s_next = [2, 3, 2, 3, 2, 2, 2, 2]   # in state 0 the action decides, in state 1 it does not
    >>> ci = ic.control_information(s, a, s_next, n_states=4)
    >>> round(ci.expected, 6)               # (ln 2 + 0) / 2
    0.346574
    >>> ci.per_state.mutual_information.values[:2].round(6)
    array([0.693147, 0.      ])
    >>> ci.n_states_visited, ci.mean_samples_per_state
    (2, 4.0)
    """
    code = ENTROPY_ESTIMATORS.index(check_option(estimator, "estimator", ENTROPY_ESTIMATORS))
    check_option_or_none(correction, "correction", MI_CORRECTIONS)
    check_option(state_weights, "state_weights", STATE_WEIGHTS)
    log_base = check_base(base)
    n_bootstrap = check_int(n_bootstrap, "n_bootstrap", low=0)
    n_shuffles = check_int(n_shuffles, "n_shuffles", low=1)
    n_partitions = check_int(n_partitions, "n_partitions", low=1)
    s, a, sp, n_states, n_actions, n_next, layout = _check_transitions(
        states, actions, next_states, n_states, n_actions
    )
    if correction == "panzeri_treves" and estimator != "plugin":
        raise ValueError(
            "correction='panzeri_treves' corrects the plug-in bias and needs estimator='plugin'; "
            f"got estimator={estimator!r}."
        )
    policy_arr = _check_policy(policy, layout, n_actions, estimator, correction)

    seeds = as_seed_sequence(rng, "control_information").spawn(n_bootstrap + 1)

    def estimate(s_, a_, sp_, gen):
        per = _per_state_mi(
            s_,
            a_,
            sp_,
            n_states,
            n_next,
            code,
            correction,
            policy_arr,
            gen,
            n_shuffles,
            n_partitions,
        )
        usable = per["coverage"] > 0 if policy is not None else np.ones(n_states, dtype=bool)
        w = _state_weights(per["visits"], state_weights, usable)
        mi = per["mutual_information"]
        expected = float(np.sum(w[w > 0] * mi[w > 0]))
        return per, w, expected

    per, w, expected = estimate(s, a, sp, np.random.default_rng(seeds[0]))
    if policy is not None and np.any((per["visits"] > 0) & ~(per["coverage"] > 0)):
        warnings.warn(
            "Some visited states saw no action with positive policy mass; they carry no weight.",
            UndersampledWarning,
            stacklevel=2,
        )
    stderr, ci = math.nan, (math.nan, math.nan)
    if n_bootstrap:
        stderr, ci = _bootstrap(
            lambda idx, gen: estimate(s[idx], a[idx], sp[idx], gen)[2],
            s.size,
            seeds[1:],
            progress,
            "control_information",
        )

    scale = 1.0 / log_base
    per_state = _per_state_columns(per, w, scale)
    if policy is not None:
        per_state["policy_coverage"] = per["coverage"]
    config = {
        "estimator": estimator,
        "correction": correction,
        "state_weights": state_weights,
        "policy": "empirical" if policy is None else "given",
        "n_bootstrap": n_bootstrap,
        "n_shuffles": n_shuffles,
        "n_partitions": n_partitions,
        "base": base,
    }
    attrs = {
        "quantity": "control information",
        "estimator": estimator,
        "correction": correction or "none",
        "state_weights": state_weights,
        "config": json.dumps(config),
    }
    return _finish(
        expected * scale,
        per_state,
        stderr * scale,
        (ci[0] * scale, ci[1] * scale),
        s.size,
        _n_action_pairs(s, a),
        estimator,
        correction,
        base,
        attrs,
        n_bootstrap,
        layout,
    )


def _n_action_pairs(s: np.ndarray, a: np.ndarray) -> int:
    """Distinct (state, action) pairs of compact codes, in memory linear in the samples.

    A sort of the pairs, not a ``bincount(s * n_actions + a)``: dense but large labels (6,000
    transitions with labels below 12,000) would make that table 1.4e8 entries (1.1 GB).
    """
    if s.size == 0:
        return 0
    order = np.lexsort((a, s))
    s_sorted, a_sorted = s[order], a[order]
    new = (s_sorted[1:] != s_sorted[:-1]) | (a_sorted[1:] != a_sorted[:-1])
    return int(np.count_nonzero(new)) + 1


def _check_policy(policy, layout, n_actions, estimator, correction) -> np.ndarray:
    """The policy as (state rows, action codes) of the kernels: rows and columns of the given
    policy picked by the layout when the labels were relabelled."""
    n_states = layout.n_states
    if policy is None:
        return np.zeros((0, 0))
    if estimator != "plugin" or correction is not None:
        raise ValueError(
            "A given 'policy' is supported with estimator='plugin' and correction=None only (the "
            "corrections assume actions sampled at their empirical frequencies); got "
            f"estimator={estimator!r}, correction={correction!r}."
        )
    arr = np.asarray(check_not_masked(policy, "policy"))
    if arr.ndim == 1:
        if arr.shape[0] != n_actions:
            raise ValueError(
                f"'policy' must have shape (n_actions,) = ({n_actions},) or (n_states, n_actions) "
                f"= ({n_states}, {n_actions}); got shape {arr.shape}."
            )
        arr = check_channel(arr[None, :], "policy")
        if layout.actions is not None:
            arr = arr[:, layout.actions]
        n_rows = n_states if layout.states is None else layout.states.size
        return np.ascontiguousarray(np.broadcast_to(arr, (n_rows, arr.shape[1])))
    if arr.ndim != 2 or arr.shape != (n_states, n_actions):
        raise ValueError(
            f"'policy' must have shape (n_actions,) = ({n_actions},) or (n_states, n_actions) = "
            f"({n_states}, {n_actions}); got shape {arr.shape}."
        )
    arr = check_channel(arr, "policy")
    if layout.states is not None:
        arr = arr[layout.states]
    if layout.actions is not None:
        arr = arr[:, layout.actions]
    return np.ascontiguousarray(arr)

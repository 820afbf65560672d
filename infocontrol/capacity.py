"""Channel capacity (Blahut-Arimoto) and empowerment: the per-state capacity of p(s' | s, a)."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np

from infocontrol._kernels import capacity as _cap
from infocontrol._kernels import control as _ck
from infocontrol._random import as_seed_sequence, check_rng
from infocontrol._validation import (
    check_base,
    check_channel,
    check_float,
    check_int,
    check_option,
)
from infocontrol.control import (
    STATE_WEIGHTS,
    ControlInformation,
    _bootstrap,
    _check_transitions,
    _finish,
    _n_action_pairs,
    _per_state_columns,
    _state_weights,
)

__all__ = ["channel_capacity", "empowerment"]


def channel_capacity(P, *, tol=1e-12, max_iter=10_000, base=None):
    """Capacity of a discrete memoryless channel by the Blahut-Arimoto algorithm.

    Parameters
    ----------
    P : array_like, shape (n_inputs, n_outputs)
        Channel matrix, P[x, y] = p(y | x); each row sums to 1.
    tol : float, default=1e-12
        Stop when the upper and lower bounds on the capacity (in nats) differ by less.
    max_iter : int, default=10000
        Iteration cap; reaching it emits a ``RuntimeWarning`` and returns the lower bound.
    base : float, optional
        Logarithm base of the capacity; ``None`` means nats, 2 means bits.

    Returns
    -------
    C : float
        The capacity max_p I(X; Y), in nats unless ``base`` is given.
    p_in : numpy.ndarray, shape (n_inputs,)
        A capacity-achieving input distribution.

    Raises
    ------
    ValueError
        If ``P`` is not 2-D, empty, has NaN/inf or negative entries, or rows that do not sum to 1
        (within 1e-9); if ``tol`` <= 0 or ``max_iter`` < 1.
    TypeError
        If ``P`` is not numeric, or ``tol``/``max_iter`` have the wrong type.

    Notes
    -----
    Each iteration costs O(n_inputs x n_outputs); convergence is linear. The bounds
    ln sum_x p(x) exp D(P[x] || q) <= C <= max_x D(P[x] || q) bracket the capacity at every step
    (Blahut 1972), so ``tol`` bounds the error of the result. All logs are natural until the
    final division by ln(base).

    References
    ----------
    .. [1] R. Blahut, "Computation of channel capacity and rate-distortion functions", IEEE
       Trans. Inf. Theory 18 (1972).
    .. [2] S. Arimoto, "An algorithm for computing the capacity of arbitrary discrete memoryless
       channels", IEEE Trans. Inf. Theory 18 (1972).

    Examples
    --------
    >>> import infocontrol as ic
    >>> C, p = ic.channel_capacity([[0.9, 0.1], [0.1, 0.9]], base=2)   # binary symmetric
    >>> round(C, 4), p.round(3)
    (0.531, array([0.5, 0.5]))
    """
    arr = check_channel(P, "P")
    tol = check_float(tol, "tol", low=0.0, low_open=True)
    max_iter = check_int(max_iter, "max_iter", low=1)
    log_base = check_base(base)
    capacity, p_in, iterations = _cap.blahut_arimoto(arr, tol, max_iter)
    if iterations < 0:
        warnings.warn(
            f"Blahut-Arimoto did not reach tol={tol} in max_iter={max_iter} iterations; the "
            "returned capacity is a lower bound.",
            RuntimeWarning,
            stacklevel=2,
        )
    return float(capacity) / log_base, p_in.copy()


def _per_state_empowerment(s, a, sp, n_states, n_next, tol, max_iter):
    order, offsets = _ck.group_by_state(s, n_states)
    a_sorted = np.ascontiguousarray(a[order])
    sp_sorted = np.ascontiguousarray(sp[order])
    cap, h, hc, n_act, n_nxt, n_pairs, unconverged = _cap.per_state_capacity(
        offsets, a_sorted, sp_sorted, n_next, tol, max_iter
    )
    return {
        "visits": np.diff(offsets),
        "entropy": h,
        "conditional_entropy": hc,
        "mutual_information": cap,
        "n_actions_seen": n_act,
        "n_next_states_seen": n_nxt,
        "n_pairs_seen": n_pairs,
    }, unconverged


def empowerment(
    states,
    actions,
    next_states,
    *,
    state_weights="visits",
    n_states=None,
    n_actions=None,
    base=None,
    tol=1e-7,
    max_iter=10_000,
    rng=None,
    n_bootstrap=0,
    progress=False,
) -> ControlInformation:
    """One-step empowerment: the channel capacity of the estimated p(s' | s, a) in every state.

    Parameters
    ----------
    states, actions, next_states : array_like of int, shape (n_samples,)
        Transitions (s, a, s') as non-negative integer labels.
    state_weights : {"visits", "uniform"}, default="visits"
        Weights of the expectation over states, as in :func:`infocontrol.control_information`.
    n_states, n_actions : int, optional
        Number of state and action labels; default: largest label + 1.
    base : float, optional
        Logarithm base; ``None`` means nats.
    tol : float, default=1e-7
        Blahut-Arimoto tolerance per state (nats): the gap between the upper and lower bounds
        on each state's capacity. Far below the sampling error of any estimate from data, and
        plug-in channels with many near-duplicate rows converge slowly below ~1e-9.
    max_iter : int, default=10000
        Blahut-Arimoto iteration cap per state; states that reach it are counted in a warning.
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Randomness of the bootstrap.
    n_bootstrap : int, default=0
        Bootstrap replicates behind ``stderr`` and ``ci``; 0 leaves them NaN.
    progress : bool, default=False
        Show a tqdm progress bar over the bootstrap replicates.

    Returns
    -------
    ControlInformation
        As for :func:`infocontrol.control_information`; ``per_state.mutual_information`` is the
        state's capacity, and ``entropy``/``conditional_entropy`` are H(S') and H(S'|A) under the
        capacity-achieving distribution of the actions seen in the state.

    Raises
    ------
    ValueError
        Bad labels (as for :func:`infocontrol.control_information`), unknown ``state_weights``,
        ``tol`` <= 0 or ``max_iter`` < 1.
    TypeError
        Non-integer label arrays or parameters of the wrong type.

    Notes
    -----
    The channel of state s has one row per action seen in s, with the plug-in estimate of
    p(s' | s, a). Capacity >= the control information under any policy, and the plug-in channel
    overstates it when (state, action) pairs have few samples (a pair seen once looks
    deterministic): with ~1 sample per pair the empowerment is ~ln(actions seen). Cost: one
    grouping pass plus a Blahut-Arimoto run per state, all inside numba.

    References
    ----------
    .. [1] A. S. Klyubin, D. Polani, C. L. Nehaniv, "Empowerment: a universal agent-centric
       measure of control", IEEE CEC 2005.
    .. [2] R. Blahut, "Computation of channel capacity and rate-distortion functions", IEEE
       Trans. Inf. Theory 18 (1972).

    Examples
    --------
    >>> import infocontrol as ic
    >>> s = [0, 0, 0, 0]
    >>> a = [0, 1, 0, 1]
    >>> s_next = [1, 2, 1, 2]          # two actions, two distinguishable outcomes
    >>> round(ic.empowerment(s, a, s_next, base=2).expected, 6)
    1.0
    """
    check_option(state_weights, "state_weights", STATE_WEIGHTS)
    log_base = check_base(base)
    tol = check_float(tol, "tol", low=0.0, low_open=True)
    max_iter = check_int(max_iter, "max_iter", low=1)
    n_bootstrap = check_int(n_bootstrap, "n_bootstrap", low=0)
    rng = check_rng(rng, "empowerment")
    s, a, sp, n_states, n_actions, n_next, layout = _check_transitions(
        states, actions, next_states, n_states, n_actions
    )
    all_states = np.ones(n_states, dtype=bool)

    def estimate(s_, a_, sp_):
        per, unconverged = _per_state_empowerment(s_, a_, sp_, n_states, n_next, tol, max_iter)
        w = _state_weights(per["visits"], state_weights, all_states)
        expected = float(np.sum(w[w > 0] * per["mutual_information"][w > 0]))
        return per, w, expected, unconverged

    per, w, expected, unconverged = estimate(s, a, sp)
    if unconverged:
        warnings.warn(
            f"Blahut-Arimoto reached max_iter={max_iter} in {unconverged} states before tol={tol};"
            " their capacities are lower bounds.",
            RuntimeWarning,
            stacklevel=2,
        )
    stderr, ci = math.nan, (math.nan, math.nan)
    if n_bootstrap:
        seeds = as_seed_sequence(rng).spawn(n_bootstrap)
        stderr, ci = _bootstrap(
            lambda idx, gen: estimate(s[idx], a[idx], sp[idx])[2],
            s.size,
            seeds,
            progress,
            "empowerment",
        )
    scale = 1.0 / log_base
    per_state = _per_state_columns(per, w, scale)
    config = {
        "state_weights": state_weights,
        "tol": tol,
        "max_iter": max_iter,
        "n_bootstrap": n_bootstrap,
        "base": base,
    }
    attrs = {
        "quantity": "empowerment",
        "estimator": "plugin",
        "correction": "none",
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
        "plugin",
        None,
        base,
        attrs,
        n_bootstrap,
        layout,
    )

"""Epsilon-greedy linear Q(lambda): naive (RLPy) or Watkins, three trace types, three step sizes."""

from __future__ import annotations

import numbers

import numpy as np

from infocontrol._kernels import features as _kf
from infocontrol._kernels import qlambda as _kq
from infocontrol._random import as_generator
from infocontrol._validation import check_float, check_int, check_option
from infocontrol.learning.representations import _Representation

__all__ = ["QLambda"]

_TRACES = ("replacing", "accumulating", "capped")
_STEP_MODES = ("boyan", "dabney")
_N_UNIFORMS = 4096
_UNIFORMS_PER_STEP = 3  # tie-break, epsilon coin, random action


def _feature_cache_size(rep) -> int:
    return _kf.rbf_cache_size(rep._ip) if rep._kind == _kf.KIND_RBF else 0


class QLambda:
    """Epsilon-greedy Q-learning with eligibility traces and linear function approximation.

    ``Q(s, a) = w[a] . phi(s)``: one weight block per action over the representation's
    features, initialised to 0. Each step (s, a, r, s') does, in one numba call::

        a* = argmax_b Q(s', b)        ties broken uniformly at random
        a' = a* with prob. 1 - epsilon, else uniform over all actions
        delta = r + gamma Q(s', a*) - Q(s, a)      (r alone when s' is terminal)
        e <- gamma lambda e;  e[a, i] <- trace rule with phi_i(s) for the active features i
        w <- w + alpha delta e
        then: episode ended -> e <- 0;  watkins and Q(s', a') < Q(s', a*) -> e <- 0

    Q(s', .) and a' use the weights before the update, as RLPy and Sutton & Barto do.
    Truncation (a time limit) bootstraps from s'; termination does not. Traces are cleared at
    every episode end and by :meth:`reset`.

    Parameters
    ----------
    representation : RBF, FixedSparse or TileCoding
    n_actions : int
        Number of discrete actions (>= 1).
    lam : float in [0, 1]
        Trace decay lambda.
    gamma : float in [0, 1]
        Discount factor.
    epsilon : float in [0, 1]
        Exploration probability (a uniformly random action, which may be the greedy one).
    step_size : float > 0, "boyan" or "dabney"
        A float is a constant alpha for every weight. ``"boyan"`` (RLPy):
        ``alpha = a0 (N0 + 1) / (N0 + (episodes + 1) ** 1.1) / sum_i |phi_i(s)|``, with
        ``episodes`` the completed episodes. ``"dabney"`` (Dabney & Barto 2012):
        ``alpha <- min(alpha, 1 / |e . (gamma phi(s', a*) - phi(s, a))|)`` on non-terminal
        steps, starting at ``a0``; it never increases.
    traces : {"replacing", "accumulating", "capped"}, default "replacing"
        ``replacing``: ``e <- max(e, phi_i)`` (``1`` for binary features);
        ``accumulating``: ``e <- e + phi_i``; ``capped``: RLPy's ``min(e + phi_i, 1)``.
    watkins : bool, default False
        ``True`` cuts the traces after an exploratory action (Watkins' Q(lambda)); ``False`` is
        RLPy's naive Q(lambda), which never cuts them (the reference paper's learner).
    a0 : float, optional
        Initial step size for ``"boyan"`` (default 0.1, RLPy's) and ``"dabney"`` (default 1.0).
    boyan_n0 : float, default 1000
        N0 of the ``"boyan"`` schedule.
    rng : None, int, SeedSequence or Generator
        Source of the exploration and tie-breaking numbers. Same ``rng``, same learner.

    Attributes
    ----------
    weights_ : ndarray of shape (n_actions, n_features)
        A view of the weights (writable, e.g. for an optimistic start).
    traces_ : ndarray of shape (n_actions, n_features)
        A view of the eligibility traces.
    step_size_ : float
        The step size of the last update.
    n_episodes_, n_steps_ : int
        Completed episodes and learning steps so far.

    Raises
    ------
    TypeError
        ``representation`` is not one of this package's representations.
    ValueError
        A hyper-parameter outside its range (the message names it).

    Notes
    -----
    Cost per step: the features (O(n_active * n_dims) for RBF, O(n_dims) for the sparse ones),
    Q(s', .) in O(n_actions * n_active), and the trace decay and weight update in O(number of
    trace entries touched since the traces were last cleared) -- sparse features stay sparse,
    the traces are never swept densely. Memory: 2 ``n_actions * n_features`` float64 arrays.
    The object pickles (numpy arrays and a Generator) and can be sent to worker processes.

    For non-binary features, ``replacing`` with ``max`` is one of several generalisations
    (S&B define replacing traces for binary features only); ``dabney`` uses the state-action
    trace (RLPy keeps a separate state-only trace for it).

    References
    ----------
    Watkins (1989); Sutton & Barto, Reinforcement Learning: An Introduction, 2nd ed., 12.7 and
    12.10; Dabney & Barto, "Adaptive step-size for online temporal difference learning",
    AAAI 2012; RLPy ``Q_Learning`` and ``Agent.updateAlpha``.

    Examples
    --------
    >>> from infocontrol.learning import FixedSparse, QLambda
    >>> rep = FixedSparse([0.0], [1.0], bins=2)
    >>> agent = QLambda(rep, 2, lam=0.0, gamma=1.0, epsilon=0.0, step_size=0.5, rng=0)
    >>> a = agent.reset([0.2])
    >>> agent.update([0.9], 1.0, terminated=True, truncated=False)
    -1
    >>> float(agent.weights_[a, 0])
    0.5
    """

    def __init__(
        self,
        representation,
        n_actions,
        *,
        lam,
        gamma,
        epsilon,
        step_size,
        traces="replacing",
        watkins=False,
        a0=None,
        boyan_n0=1000.0,
        rng=None,
    ):
        owner = "QLambda"
        if not isinstance(representation, _Representation):
            raise TypeError(
                "The 'representation' parameter of QLambda must be an RBF, FixedSparse or "
                f"TileCoding instance. Got {type(representation).__name__} instead."
            )
        self.representation = representation
        self.n_actions = check_int(n_actions, "n_actions", low=1, owner=owner)
        self.lam = check_float(lam, "lam", low=0.0, high=1.0, owner=owner)
        self.gamma = check_float(gamma, "gamma", low=0.0, high=1.0, owner=owner)
        self.epsilon = check_float(epsilon, "epsilon", low=0.0, high=1.0, owner=owner)
        self.traces = check_option(traces, "traces", _TRACES, owner=owner)
        if not isinstance(watkins, (bool, np.bool_)):
            raise TypeError(
                f"The 'watkins' parameter of QLambda must be a bool. Got {watkins!r} instead."
            )
        self.watkins = bool(watkins)
        if isinstance(step_size, str):
            self.step_size = check_option(step_size, "step_size", _STEP_MODES, owner=owner)
            step_mode = 1 if step_size == "boyan" else 2
            default_a0 = 0.1 if step_size == "boyan" else 1.0
            self.a0 = default_a0 if a0 is None else check_float(
                a0, "a0", low=0.0, low_open=True, owner=owner
            )  # fmt: skip
        elif isinstance(step_size, numbers.Real) and not isinstance(step_size, bool):
            self.step_size = check_float(step_size, "step_size", low=0.0, low_open=True,
                                         owner=owner)  # fmt: skip
            step_mode = 0
            self.a0 = self.step_size
        else:
            raise TypeError(
                "The 'step_size' parameter of QLambda must be a float in the range (0, inf), "
                f"'boyan' or 'dabney'. Got {step_size!r} instead."
            )
        self.boyan_n0 = check_float(boyan_n0, "boyan_n0", low=0.0, owner=owner)
        self._rng = as_generator(rng, owner)

        rep = representation
        size = self.n_actions * rep.n_features
        istate = np.zeros(_kq.I_SIZE, dtype=np.int64)
        istate[_kq.I_N_ACTIONS] = self.n_actions
        istate[_kq.I_N_FEATURES] = rep.n_features
        istate[_kq.I_TRACES] = _TRACES.index(self.traces)
        istate[_kq.I_WATKINS] = int(self.watkins)
        istate[_kq.I_STEP_MODE] = step_mode
        istate[_kq.I_N_DIMS] = rep.n_dims
        fstate = np.zeros(_kq.F_SIZE)
        fstate[_kq.F_GAMMA] = self.gamma
        fstate[_kq.F_LAMBDA] = self.lam
        fstate[_kq.F_EPSILON] = self.epsilon
        fstate[_kq.F_A0] = self.a0
        fstate[_kq.F_N0] = self.boyan_n0
        fstate[_kq.F_ALPHA] = self.a0
        fstate[_kq.F_BOYAN_EPISODES] = -1.0
        # All state in two buffers: one float64, one int64 (see infocontrol._kernels.qlambda).
        f_regions = [
            (_kq.H_THETA, np.zeros(size)),
            (_kq.H_TRACE, np.zeros(size)),
            (_kq.H_CUR_VAL, np.zeros(rep.n_active)),
            (_kq.H_NXT_VAL, np.zeros(rep.n_active)),
            (_kq.H_Q, np.zeros(self.n_actions)),
            (_kq.H_FSTATE, fstate),
            (_kq.H_UNIFORMS, self._rng.random(_N_UNIFORMS)),
            (_kq.H_ACT_UNIFORMS, np.zeros(_UNIFORMS_PER_STEP)),
            (_kq.H_FREP, rep._fp),
            (_kq.H_FCACHE, np.zeros(_feature_cache_size(rep))),
        ]
        i_regions = [
            (_kq.H_TLIST, np.zeros(size, dtype=np.int64)),
            (_kq.H_TMARK, np.zeros(size, dtype=np.int64)),
            (_kq.H_CUR_IDX, np.zeros(rep.n_active, dtype=np.int64)),
            (_kq.H_NXT_IDX, np.zeros(rep.n_active, dtype=np.int64)),
            (_kq.H_ISTATE, istate),
            (_kq.H_IREP, rep._ip),
        ]
        header = np.zeros(_kq.H_SIZE_HEADER, dtype=np.int64)
        header[_kq.H_KIND] = rep._kind
        header[_kq.H_SIZE] = size
        header[_kq.H_N_ACTIVE] = rep.n_active
        header[_kq.H_N_ACTIONS] = self.n_actions
        header[_kq.H_N_UNIFORMS] = _N_UNIFORMS
        offset = 0
        for slot, arr in f_regions:
            header[slot] = offset
            offset += arr.size
            if slot == _kq.H_FREP:
                header[_kq.H_FREP_END] = offset
        header[_kq.H_FCACHE_END] = offset
        offset = header.size
        for slot, arr in i_regions:
            header[slot] = offset
            offset += arr.size
        header[_kq.H_IREP_END] = offset
        self._fbuf = np.concatenate([arr for _, arr in f_regions])
        self._ibuf = np.concatenate([header] + [arr for _, arr in i_regions])
        self._bind()

    # Named views into the two buffers; rebuilt after unpickling (views do not survive pickle).
    def _bind(self):
        h = self._ibuf[: _kq.H_SIZE_HEADER]
        size, n_active, n_actions = h[_kq.H_SIZE], h[_kq.H_N_ACTIVE], h[_kq.H_N_ACTIONS]

        def fview(slot, n):
            return self._fbuf[h[slot] : h[slot] + n]

        def iview(slot, n):
            return self._ibuf[h[slot] : h[slot] + n]

        self._theta = fview(_kq.H_THETA, size)
        self._trace = fview(_kq.H_TRACE, size)
        self._cur_val = fview(_kq.H_CUR_VAL, n_active)
        self._q = fview(_kq.H_Q, n_actions)
        self._fstate = fview(_kq.H_FSTATE, _kq.F_SIZE)
        self._uniforms = fview(_kq.H_UNIFORMS, _N_UNIFORMS)
        self._act_uniforms = fview(_kq.H_ACT_UNIFORMS, _UNIFORMS_PER_STEP)
        self._tlist = iview(_kq.H_TLIST, size)
        self._cur_idx = iview(_kq.H_CUR_IDX, n_active)
        self._istate = iview(_kq.H_ISTATE, _kq.I_SIZE)
        self._upos = self._ibuf[_kq.H_UPOS : _kq.H_UPOS + 1]
        self._kernel = _kq.agent

    def __getstate__(self):
        keep = ("representation", "_rng", "_fbuf", "_ibuf")
        state = {k: v for k, v in self.__dict__.items() if not k.startswith("_") or k in keep}
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind()

    # ------------------------------------------------------------------ public attributes
    # Stored feature-major (see infocontrol._kernels.qlambda); shown action-major, as a view.
    @property
    def weights_(self) -> np.ndarray:
        return self._theta.reshape(self.representation.n_features, self.n_actions).T

    @property
    def traces_(self) -> np.ndarray:
        return self._trace.reshape(self.representation.n_features, self.n_actions).T

    @property
    def step_size_(self) -> float:
        return float(self._fstate[_kq.F_ALPHA])

    @property
    def n_episodes_(self) -> int:
        return int(self._istate[_kq.I_EPISODES])

    @property
    def n_steps_(self) -> int:
        return int(self._istate[_kq.I_STEPS])

    # ------------------------------------------------------------------ step by step
    def reset(self, observation) -> int:
        """Start an episode in ``observation``: clear the traces, return the first action.

        Raises
        ------
        ValueError
            Wrong observation size or a NaN/inf entry.
        """
        return self._begin(self._as_obs(observation))

    def update(self, observation, reward, terminated, truncated) -> int:
        """Learn from the transition to ``observation`` and return the next action.

        Parameters
        ----------
        observation : array-like of shape (n_dims,)
            The next observation s' (as returned by ``env.step``).
        reward : float
        terminated, truncated : bool
            Gymnasium's flags: termination does not bootstrap, truncation does.

        Returns
        -------
        int
            The next action, or -1 if the transition ended the episode (call :meth:`reset`).

        Raises
        ------
        RuntimeError
            Called before :meth:`reset` or after the episode ended.
        ValueError
            Wrong observation size, NaN/inf observation or reward.
        FloatingPointError
            The TD error became infinite (the step size is too large for these features).
        """
        reward = float(reward)
        if not np.isfinite(reward):
            raise ValueError(f"The reward passed to QLambda.update must be finite; got {reward}.")
        return self._step(self._as_obs(observation), reward, bool(terminated), bool(truncated))

    def act(self, observation, *, greedy=True, rng=None) -> int:
        """An action for ``observation`` without learning or touching the running episode.

        Parameters
        ----------
        observation : array-like of shape (n_dims,)
        greedy : bool, default True
            ``True``: argmax with random tie-breaking (evaluation); ``False``: epsilon-greedy.
        rng : None, int, SeedSequence or Generator
            Source of the tie-breaking (and exploration) numbers; by default the learner's own
            generator, which then advances.

        Returns
        -------
        int
        """
        obs = self._as_obs(observation)
        gen = self._rng if rng is None else as_generator(rng, "QLambda.act")
        return self._act(obs, gen.random(_UNIFORMS_PER_STEP), greedy)

    def q_values(self, observation) -> np.ndarray:
        """Q(observation, a) for every action, shape (n_actions,)."""
        obs = self._as_obs(observation)
        code = self._kernel(self._fbuf, self._ibuf, obs, 0.0, _kq.OP_Q, 0)
        if code < 0:
            self._raise(code, obs)
        return self._q.copy()

    def get_config(self) -> dict:
        """JSON-serialisable hyper-parameters, the representation's included."""
        return {
            "learner": "QLambda",
            "n_actions": self.n_actions,
            "lam": self.lam,
            "gamma": self.gamma,
            "epsilon": self.epsilon,
            "step_size": self.step_size,
            "a0": self.a0,
            "boyan_n0": self.boyan_n0,
            "traces": self.traces,
            "watkins": self.watkins,
            "representation": self.representation.get_config(),
        }

    def __repr__(self) -> str:
        return (
            f"QLambda({self.representation!r}, n_actions={self.n_actions}, lam={self.lam}, "
            f"gamma={self.gamma}, epsilon={self.epsilon}, step_size={self.step_size!r}, "
            f"traces={self.traces!r}, watkins={self.watkins})"
        )

    # ------------------------------------------------------------------ fast path
    # run_learning calls these with an already converted float64 observation; the kernel still
    # checks size and finiteness, so a misbehaving environment cannot corrupt memory.
    def _begin(self, obs) -> int:
        if self._upos[0] > _N_UNIFORMS - _UNIFORMS_PER_STEP:
            self._refill()
        a = self._kernel(self._fbuf, self._ibuf, obs, 0.0, _kq.OP_RESET, 0)
        if a < 0:
            self._raise(a, obs)
        return a

    def _step(self, obs, reward, terminated, truncated) -> int:
        if self._upos[0] > _N_UNIFORMS - _UNIFORMS_PER_STEP:
            self._refill()
        a = self._kernel(
            self._fbuf, self._ibuf, obs, reward, _kq.OP_STEP,
            (1 if terminated else 0) | (2 if truncated else 0),
        )  # fmt: skip
        if a < -1:
            self._raise(a, obs)
        return a

    def _act(self, obs, uniforms, greedy) -> int:
        self._act_uniforms[:] = uniforms
        a = self._kernel(self._fbuf, self._ibuf, obs, 0.0, _kq.OP_ACT, 1 if greedy else 0)
        if a < 0:
            self._raise(a, obs)
        return a

    def _refill(self):
        self._uniforms[:] = self._rng.random(_N_UNIFORMS)
        self._upos[0] = 0

    def _as_obs(self, observation) -> np.ndarray:
        obs = np.ascontiguousarray(observation, dtype=np.float64)
        if obs.ndim != 1:
            raise ValueError(
                f"The observation passed to QLambda must be 1-D with "
                f"{self.representation.n_dims} entries. Got shape {obs.shape} instead."
            )
        return obs

    def _raise(self, code, obs):
        n = self.representation.n_dims
        if code == _kq.ERR_SIZE:
            raise ValueError(
                f"The observation passed to QLambda must have {n} entries (the "
                f"representation's n_dims). Got {obs.shape[0]} instead."
            )
        if code == _kq.ERR_NONFINITE:
            raise ValueError(f"The observation passed to QLambda contains NaN or inf: {obs}.")
        if code == _kq.ERR_NOT_STARTED:
            raise RuntimeError(
                "QLambda.update was called outside an episode; call reset(observation) first "
                "(and again after every update that returned -1)."
            )
        if code == _kq.ERR_REWARD:
            raise ValueError("The reward passed to QLambda must be finite (got NaN or inf).")
        if code == _kq.ERR_DIVERGED:
            raise FloatingPointError(
                "Q(lambda) diverged: the TD error is not finite. Lower the step size (with "
                f"n_active={self.representation.n_active} features a constant alpha should "
                "be well below 1 / sum(phi))."
            )
        raise RuntimeError(f"Unexpected kernel status {code}.")  # pragma: no cover

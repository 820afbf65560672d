"""Hypothesis strategies for histograms, paired labels and MDP transitions."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st


@st.composite
def histograms(draw, max_bins=30, max_count=40, min_total=1):
    """Count vectors with at least ``min_total`` observations (zeros allowed)."""
    counts = draw(st.lists(st.integers(0, max_count), min_size=1, max_size=max_bins))
    if sum(counts) < min_total:
        counts[0] += min_total - sum(counts)
    return np.array(counts, dtype=np.int64)


@st.composite
def paired_labels(draw, max_n=200, max_x=12, max_y=6):
    """(x, y) integer label arrays of equal length >= 1."""
    n = draw(st.integers(1, max_n))
    seed = draw(st.integers(0, 2**32 - 1))
    nx = draw(st.integers(1, max_x))
    ny = draw(st.integers(1, max_y))
    rng = np.random.default_rng(seed)
    x = rng.integers(0, nx, n)
    # Mix a dependent component in, so that MI is not always ~0.
    dependent = rng.random(n) < draw(st.floats(0, 1))
    y = np.where(dependent, x % ny, rng.integers(0, ny, n))
    return x.astype(np.int64), y.astype(np.int64)


@st.composite
def transitions(draw, max_n=300, max_states=8, max_actions=5, max_next=10):
    """(states, actions, next_states) label arrays of equal length >= 1."""
    n = draw(st.integers(1, max_n))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n_s = draw(st.integers(1, max_states))
    n_a = draw(st.integers(1, max_actions))
    n_x = draw(st.integers(1, max_next))
    s = rng.integers(0, n_s, n)
    a = rng.integers(0, n_a, n)
    noise = rng.integers(0, n_x, n)
    control = rng.random(n) < draw(st.floats(0, 1))
    sp = np.where(control, (s + a) % n_x, noise)
    return s.astype(np.int64), a.astype(np.int64), sp.astype(np.int64)

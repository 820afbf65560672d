"""Inputs a careful user may pass by accident: numpy masked arrays (issue 23, item 7).

``np.asarray`` drops a mask without a word, so a masked sample used to be counted as if it
were valid. Every public function that takes arrays refuses a masked array with masked
entries, naming the parameter; one without masked entries is an ordinary array.
"""

from __future__ import annotations

import numpy as np
import pytest

import infocontrol as ic

N = 60
_gen = np.random.default_rng(0)
LABELS = np.tile(np.arange(3), N // 3)
ACTIONS = np.repeat(np.arange(2), N // 2)
NEXT = (LABELS + ACTIONS) % 3
X = _gen.uniform(-1, 1, (N, 2))
X_NEXT = X + 0.1 * ACTIONS[:, None] + 0.01 * _gen.standard_normal((N, 2))
P = np.array([[0.9, 0.1], [0.2, 0.8]])


def masked(a):
    """``a`` as a masked array with its first entry masked."""
    mask = np.zeros(np.shape(a), dtype=bool)
    mask.flat[0] = True
    return np.ma.array(a, mask=mask)


def _fitted(cls, **kwargs):
    return cls(**kwargs).fit(X)


# (call with the masked argument in place, the parameter's name in the message)
CALLS = {
    "mutual_information x": (lambda m: ic.mutual_information(m(LABELS), NEXT), "x"),
    "mutual_information y": (lambda m: ic.mutual_information(LABELS, m(NEXT)), "y"),
    "entropy counts": (lambda m: ic.entropy(m(np.bincount(LABELS))), "counts"),
    "conditional_entropy x": (lambda m: ic.conditional_entropy(m(NEXT), LABELS), "x"),
    "conditional_entropy given": (lambda m: ic.conditional_entropy(NEXT, m(LABELS)), "given"),
    "control_information states": (
        lambda m: ic.control_information(m(LABELS), ACTIONS, NEXT),
        "states",
    ),
    "control_information actions": (
        lambda m: ic.control_information(LABELS, m(ACTIONS), NEXT),
        "actions",
    ),
    "control_information next_states": (
        lambda m: ic.control_information(LABELS, ACTIONS, m(NEXT)),
        "next_states",
    ),
    "knn observations": (
        lambda m: ic.knn_control_information(m(X), ACTIONS, X_NEXT),
        "observations",
    ),
    "knn actions": (lambda m: ic.knn_control_information(X, m(ACTIONS), X_NEXT), "actions"),
    "knn next_observations": (
        lambda m: ic.knn_control_information(X, ACTIONS, m(X_NEXT)),
        "next_observations",
    ),
    "channel_capacity P": (lambda m: ic.channel_capacity(m(P)), "P"),
    "empowerment states": (lambda m: ic.empowerment(m(LABELS), ACTIONS, NEXT), "states"),
    "empowerment next_states": (lambda m: ic.empowerment(LABELS, ACTIONS, m(NEXT)), "next_states"),
}

# Entry points that convert with np.asarray (or scikit-learn's validate_data) before the shared
# conversions of infocontrol._validation: each calls check_not_masked itself first
# (discretize._check_X, control._label_column and the policy, ranking.rank_correlation).
WRAPPERS = {
    "VoronoiDiscretizer.fit X": (lambda m: ic.VoronoiDiscretizer(n_cells=4).fit(m(X)), "X"),
    "VoronoiDiscretizer.fit_predict X": (
        lambda m: ic.VoronoiDiscretizer(n_cells=4).fit_predict(m(X)),
        "X",
    ),
    "VoronoiDiscretizer.transform X": (
        lambda m: _fitted(ic.VoronoiDiscretizer, n_cells=4).transform(m(X)),
        "X",
    ),
    "GridDiscretizer.fit X": (lambda m: ic.GridDiscretizer(n_bins=3).fit(m(X)), "X"),
    "GridDiscretizer.predict X": (
        lambda m: _fitted(ic.GridDiscretizer, n_bins=3).predict(m(X)),
        "X",
    ),
    "control_information a (n, 1) column": (
        lambda m: ic.control_information(m(LABELS[:, None]), ACTIONS, NEXT),
        "states",
    ),
    "control_information policy": (
        lambda m: ic.control_information(LABELS, ACTIONS, NEXT, policy=m([0.5, 0.5])),
        "policy",
    ),
    "rank_correlation x": (
        lambda m: ic.rank_correlation(m([1.0, 2.0, 3.0, 4.0]), [1.0, 3.0, 2.0, 4.0]),
        "x",
    ),
}

# The wrappers' results are estimators or tuples, so only their refusal is tested.
_PARAMS = [pytest.param(*CALLS[k], id=k) for k in CALLS] + [
    pytest.param(*WRAPPERS[k], id=k) for k in WRAPPERS
]


@pytest.mark.parametrize("call, name", _PARAMS)
def test_a_masked_array_is_refused_naming_the_parameter(call, name):
    try:
        call(masked)
    except ValueError as exc:
        message = str(exc)
    else:
        message = ""
    assert f"'{name}'" in message and "masked" in message, message


@pytest.mark.parametrize("call, name", [pytest.param(*CALLS[k], id=k) for k in CALLS])
def test_a_masked_array_without_masked_entries_is_an_ordinary_array(call, name):
    def unmasked(a):
        return np.ma.array(a, mask=np.zeros(np.shape(a), dtype=bool))

    got, want = call(unmasked), call(np.asarray)
    if isinstance(got, tuple):  # channel_capacity: (capacity, input distribution)
        assert got[0] == want[0] and np.array_equal(got[1], want[1])
    else:
        assert getattr(got, "expected", got) == getattr(want, "expected", want)


def test_the_issues_example_no_longer_counts_the_masked_sample():
    x = np.ma.array([0, 1, 1, 2], mask=[0, 0, 0, 1])
    with pytest.raises(ValueError, match=r"'x' parameter .* 1 of 4 entries masked"):
        ic.mutual_information(x, [0, 1, 1, 0])
    assert ic.mutual_information(x.compressed(), [0, 1, 1]) == pytest.approx(np.log(3) - (
        2 / 3 * np.log(2)), abs=1e-12)  # fmt: skip

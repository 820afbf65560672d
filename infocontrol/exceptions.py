"""Exceptions and warnings raised by infocontrol."""

from sklearn.exceptions import NotFittedError as _SklearnNotFittedError


class NotFittedError(_SklearnNotFittedError):
    """Raised when a transformer or estimator is used before ``fit``.

    A subclass of scikit-learn's (itself a ValueError and an AttributeError), so that code and
    scikit-learn's estimator checks catching ``sklearn.exceptions.NotFittedError`` and plain
    ``except ValueError`` all work.
    """


class UndersampledWarning(UserWarning):
    """Emitted when an estimate rests on too few samples per state to be trusted."""


class StoreWarning(UserWarning):
    """Stored units could not be trusted (damaged, legacy, another configuration): they were
    moved to the store's ``quarantine/`` folder and are computed again."""

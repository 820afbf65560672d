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


class ResolutionWarning(UserWarning):
    """A cell estimate of control changed with the cells' resolution by more than the stated
    tolerance (or the ranking of the action sets changed): the cells measure control at their
    own resolution, which is then not the continuous M of the dynamics. The message gives both
    readings and how to get the other one (``method="knn"``)."""

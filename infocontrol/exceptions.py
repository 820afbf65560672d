"""Exceptions and warnings raised by infocontrol."""


class NotFittedError(ValueError, AttributeError):
    """Raised when a transformer or estimator is used before ``fit``.

    Inherits from both ValueError and AttributeError, as scikit-learn's does, so that
    ``sklearn.utils.validation.check_is_fitted`` callers and plain ``except ValueError`` both work.
    """


class UndersampledWarning(UserWarning):
    """Emitted when an estimate rests on too few samples per state to be trusted."""


class StoreWarning(UserWarning):
    """Stored units could not be trusted (damaged, legacy, another configuration): they were
    moved to the store's ``quarantine/`` folder and are computed again."""

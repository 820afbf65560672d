"""One way to turn a user's ``rng`` into generators and independent child seeds.

Every public function that takes ``rng`` goes through :func:`check_rng` (directly or via
:func:`as_generator` / :func:`as_seed_sequence`), so a bad value gets one message everywhere.
"""

from __future__ import annotations

import numbers

import numpy as np

_EXPECTED = (
    "None, an int in the range [0, inf), a numpy.random.SeedSequence or a numpy.random.Generator"
)


def check_rng(rng, owner: str | None = None, name: str = "rng"):
    """Return ``rng`` (ints as Python ints) if it is a valid seed, else raise naming ``name``."""
    if rng is None or isinstance(rng, (np.random.SeedSequence, np.random.Generator)):
        return rng
    where = f" of {owner}" if owner else ""
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool):
        if rng < 0:
            raise ValueError(
                f"The '{name}' parameter{where} must be {_EXPECTED}. Got {rng!r} instead."
            )
        return int(rng)
    raise TypeError(
        f"The '{name}' parameter{where} must be {_EXPECTED}. Got {rng!r} of type "
        f"{type(rng).__name__} instead."
    )


def as_generator(rng, owner: str | None = None) -> np.random.Generator:
    """``None``, an int, a SeedSequence or a Generator -> a Generator (converted once)."""
    return np.random.default_rng(check_rng(rng, owner))


def as_seed_sequence(rng, owner: str | None = None) -> np.random.SeedSequence:
    """``None``, an int, a SeedSequence or a Generator -> a SeedSequence to spawn children from.

    A Generator contributes fresh entropy drawn from it, so passing the same seeded Generator state
    gives the same children.
    """
    rng = check_rng(rng, owner)
    if isinstance(rng, np.random.SeedSequence):
        return rng
    if isinstance(rng, np.random.Generator):
        return np.random.SeedSequence(rng.integers(0, 2**63 - 1, size=4).tolist())
    if rng is None:
        return np.random.SeedSequence()
    return np.random.SeedSequence(rng)


def spawn(rng, n: int) -> list[np.random.SeedSequence]:
    """``n`` independent child SeedSequences of ``rng`` (never ``seed + i``)."""
    return as_seed_sequence(rng).spawn(n)

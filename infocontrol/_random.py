"""One way to turn a user's ``rng`` into generators and independent child seeds."""

from __future__ import annotations

import numpy as np


def as_generator(rng) -> np.random.Generator:
    """``None``, an int, a SeedSequence or a Generator -> a Generator (converted once)."""
    if isinstance(rng, np.random.SeedSequence):
        return np.random.default_rng(rng)
    return np.random.default_rng(rng)


def as_seed_sequence(rng) -> np.random.SeedSequence:
    """``None``, an int, a SeedSequence or a Generator -> a SeedSequence to spawn children from.

    A Generator contributes fresh entropy drawn from it, so passing the same seeded Generator state
    gives the same children.
    """
    if isinstance(rng, np.random.SeedSequence):
        return rng
    if isinstance(rng, np.random.Generator):
        return np.random.SeedSequence(rng.integers(0, 2**63 - 1, size=4).tolist())
    if rng is None:
        return np.random.SeedSequence()
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        if rng < 0:
            raise ValueError(f"'rng' must be a non-negative int seed; got {rng}.")
        return np.random.SeedSequence(int(rng))
    raise TypeError(
        "'rng' must be None, an int, a numpy.random.SeedSequence or a numpy.random.Generator; "
        f"got {type(rng).__name__}."
    )


def spawn(rng, n: int) -> list[np.random.SeedSequence]:
    """``n`` independent child SeedSequences of ``rng`` (never ``seed + i``)."""
    return as_seed_sequence(rng).spawn(n)

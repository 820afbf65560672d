"""Shared test configuration.

Hypothesis deadlines are off: the first call of a numba kernel compiles it, and the shared CI
machine is noisy. Timings belong in benchmarks/, never in tests.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    deadline=None,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, max_examples=25)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

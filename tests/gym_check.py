"""Gymnasium's env checker, failing on any warning but the ones a wrapper cannot avoid."""

import warnings

from gymnasium.utils.env_checker import check_env

# A wrapped env always draws the first; CartPole's own observation space draws the other two.
EXPECTED = (
    "is different from the unwrapped version",
    "Box observation space minimum value is -infinity",
    "Box observation space maximum value is infinity",
)


def check_gymnasium_contract(env) -> None:
    """Run ``check_env`` (rendering aside: no pygame here); assert it warns of nothing else."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    unexpected = [str(w.message) for w in caught if not any(e in str(w.message) for e in EXPECTED)]
    assert not unexpected, unexpected

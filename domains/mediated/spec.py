"""The mediated task's fixed numbers: action numbering, scenarios, world presets, layouts.

The lowest module of the domain's own code (below the environment, its placement and its step
table, and the compiled step): names that more than one of them needs are defined here once.
"""

from __future__ import annotations

import math
import operator
from types import MappingProxyType

import numpy as np

from .frames import PICKS

__all__ = ["SCENARIOS", "N_ACTIONS", "WORLDS", "action_meaning"]

SCENARIOS = ("single", "mediated", "mixed")
N_ACTIONS = 17
_DIRECTIONS = ("+e1", "-e1", "+e2", "-e2")
_OBS_PICK = 6  # index of the pick's one-hot in the observation
_BUFFER = 1024  # uniforms drawn per refill; plain floats are cheaper to use than Generator calls
_HOOK_PICKS = ("hook_tip", "corner", "hook_end")

#: The worlds as named presets: frozen constructor values of :class:`MediatedInteractionEnv`
#: (an explicit argument overrides its preset value). ``v1`` is the world of DOMAIN.md, kept
#: bit for bit; ``v2`` (the default) adds a half turn about the held hook end and starts the
#: ``mediated`` disc within 0.5 m of the range, chosen by the calibration study
#: ``paper/calibrate_world.py`` (reasons: paper/DOMAIN_CHANGES.md).
WORLDS = MappingProxyType(
    {
        "v1": MappingProxyType(
            {"mediated_band": 1.0, "turn_picks": (), "turn_angle": math.pi, "turn_substeps": 8}
        ),
        "v2": MappingProxyType(
            {
                "mediated_band": 0.5,
                "turn_picks": ("hook_end",),
                "turn_angle": math.pi,
                "turn_substeps": 8,
            }
        ),
    }
)


def action_meaning(action: int) -> tuple[str, str]:
    """The (pick, direction) of an action number.

    Action 0 is rest (pick ``center``, no force); action ``1 + 4*k + j`` picks ``k`` in
    (disc, hook_tip, corner, hook_end) and pushes along ``j`` in (+e1, -e1, +e2, -e2).

    Parameters
    ----------
    action : int
        An action number in [0, 16].

    Returns
    -------
    tuple of str
        The pick name and the direction (``"rest"`` for action 0).

    Raises
    ------
    ValueError
        If ``action`` is not an int (a bool is not) in [0, 16].

    Examples
    --------
    >>> action_meaning(0)
    ('center', 'rest')
    >>> action_meaning(1 + 4 * 2 + 3)
    ('corner', '-e2')
    """
    a = _as_action(action)
    if not 0 <= a < N_ACTIONS:
        raise ValueError(
            f"The 'action' parameter of action_meaning must be an int in the range [0, 16]. "
            f"Got {action!r} instead."
        )
    if a == 0:
        return "center", "rest"
    return PICKS[1 + (a - 1) // 4], _DIRECTIONS[(a - 1) % 4]


def _as_action(action) -> int:
    """``action`` as an int, or -1 for anything that is not an action number's type."""
    if isinstance(action, bool | np.bool_):  # True is not action 1, though operator.index takes it
        return -1
    try:
        return operator.index(action)
    except TypeError:
        return -1

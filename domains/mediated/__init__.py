"""The mediated-interaction domain of Fleer & Ritter (2017): a disc, an L-shaped hook, a goal.

Importing this package registers the Gymnasium id ``infocontrol/MediatedInteraction-v0``
(``max_episode_steps=100``). Without a prior import,
``gymnasium.make("domains.mediated:infocontrol/MediatedInteraction-v0")`` imports it first.

Examples
--------
>>> import gymnasium
>>> from domains.mediated import Frame
>>> my_frame = Frame("disc", "hook_tip", "goal")
>>> env = gymnasium.make("infocontrol/MediatedInteraction-v0", frame=my_frame)
>>> obs, info = env.reset(seed=1)
>>> obs.shape
(11,)
"""

import gymnasium

from .env import N_ACTIONS, SCENARIOS, WORLDS, MediatedInteractionEnv, action_meaning
from .frames import FRAMES, PICKS, POINTS, Frame, salient_points
from .physics import PhysicsConfig, TablePhysics

__all__ = [
    "ENV_ID",
    "FRAMES",
    "Frame",
    "MediatedInteractionEnv",
    "N_ACTIONS",
    "PICKS",
    "POINTS",
    "PhysicsConfig",
    "SCENARIOS",
    "WORLDS",
    "TablePhysics",
    "action_meaning",
    "salient_points",
]

ENV_ID = "infocontrol/MediatedInteraction-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="domains.mediated.env:MediatedInteractionEnv",
        max_episode_steps=100,
    )

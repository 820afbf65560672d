"""
The mediated-interaction world
==============================

The reference paper's world (:class:`domains.mediated.MediatedInteractionEnv`): a disc, an
L-shaped hook and a goal area on a table seen from above. Each action picks a location and
pushes it along one of four directions of a coordinate frame; the frame is the action set.
Here the start of an episode and the state after a few pushes of the disc.
"""

import matplotlib.pyplot as plt

from domains.mediated import MediatedInteractionEnv, action_meaning

env = MediatedInteractionEnv(frame="disc_hook_goal", scenario="single", render_mode="rgb_array")
env.reset(seed=3)
start = env.render()
for _ in range(4):
    env.step(1)  # action 1: pick the disc, push along +e1 (towards the hook's tip)
after = env.render()

fig, axes = plt.subplots(1, 2, figsize=(8, 4))
titles = ("reset(seed=3)", "after 4 x step(1)")
for ax, picture, title in zip(axes, (start, after), titles, strict=True):
    ax.imshow(picture)
    ax.set_title(title)
    ax.set_axis_off()
fig.tight_layout()
print(action_meaning(1))

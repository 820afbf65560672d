"""
Rank the move sets of a gridworld
=================================

Each move set of :class:`infocontrol.testing.GridWorldEnv` is an action set of the same world.
:func:`infocontrol.rank_action_sets` measures the control information of each from random walks
(four runs each here) and ranks them; :func:`infocontrol.plotting.plot_ranking` shows the means
with their standard errors. The gridworld's exact control information
(:meth:`~infocontrol.testing.GridWorldEnv.exact_control_information`) is marked on each bar.
"""

from functools import partial

import matplotlib.pyplot as plt

import infocontrol as ic
from infocontrol.plotting import plot_ranking
from infocontrol.testing import GridWorldEnv

moves = ["4", "4+stay", "8", "slippery4", "redundant"]
action_sets = {m: partial(GridWorldEnv, 5, m) for m in moves}
ranking = ic.rank_action_sets(
    action_sets, n_transitions=4_000, n_runs=4, executor="serial", progress=False, rng=0
)

ax = plot_ranking(ranking)
exact = {m: GridWorldEnv(5, m).exact_control_information() for m in moves}
order = [tick.get_text() for tick in ax.get_xticklabels()]
ax.scatter(order, [exact[m] for m in order], color="black", zorder=3, label="exact")
ax.legend()
plt.tight_layout()

# %%
# The ranks, 1 = most control:
print(ranking["rank"].to_series())

"""Check a ranking of action sets against learning: linear Q(lambda), learning curves.

A researcher builds a representation of the observation, a learner on top, and runs the
protocol of the reference paper (learn for a number of steps, evaluate the greedy policy at
checkpoints)::

    from infocontrol.learning import QLambda, RBF, FixedSparse, TileCoding, run_learning
    rep = RBF(low, high, n_centers=200, categorical=[6, 7, 8, 9, 10], rng=0)
    agent = QLambda(rep, n_actions=17, lam=0.9, gamma=0.95, epsilon=0.1, step_size="boyan", rng=0)
    ds = run_learning(env, agent, total_steps=500_000, n_checkpoints=25, eval_episodes=100, rng=0)

Features, action selection and the update run in one numba call per environment step
(``infocontrol._kernels.qlambda``); this subpackage imports neither pymunk nor matplotlib nor dask.
"""

from infocontrol.learning.protocol import run_learning
from infocontrol.learning.qlambda import QLambda
from infocontrol.learning.representations import RBF, FixedSparse, TileCoding

__all__ = ["QLambda", "RBF", "FixedSparse", "TileCoding", "run_learning"]

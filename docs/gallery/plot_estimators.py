"""
Control information from integer labels
=======================================

The control information of a finite MDP, M = I(A; S' | S) averaged over states (eq. 4 of Fleer &
Ritter), estimated from (s, a, s') integer labels at growing sample sizes and compared with the
exact value computed from the transition probabilities. With few samples per (state, action) pair
every estimate is off, each in its own way; all of them converge as the samples grow. The user
guide's page on choosing an estimator has the tables for the paper's setting.
"""

import matplotlib.pyplot as plt
import numpy as np

import infocontrol as ic
from infocontrol.testing import FiniteMDPEnv

gen = np.random.default_rng(0)
n_states, n_actions = 40, 4
# p(s' | s, a): each (state, action) pair reaches 5 next states with Dirichlet(1) probabilities
P = np.zeros((n_states, n_actions, n_states))
for s in range(n_states):
    for a in range(n_actions):
        reach = gen.choice(n_states, size=5, replace=False)
        P[s, a, reach] = gen.dirichlet(np.ones(5))

# With uniformly random actions and states, M_s = H(mean_a p(.|s,a)) - mean_a H(p(.|s,a)),
# averaged with equal weights over the states.
exact = FiniteMDPEnv(P).exact_control_information(state_weights="uniform")

sizes = [200, 500, 1_000, 2_000, 5_000, 10_000, 20_000, 50_000]
estimates = {"plugin": [], "grassberger": [], "jackknife": []}
for n in sizes:
    s = gen.integers(0, n_states, size=n)
    a = gen.integers(0, n_actions, size=n)
    cumulative = P[s, a].cumsum(axis=1)
    s_next = (gen.random(n)[:, None] > cumulative).sum(axis=1)
    for name, values in estimates.items():
        values.append(ic.control_information(s, a, s_next, estimator=name).expected)

fig, ax = plt.subplots(figsize=(6, 4))
for name, values in estimates.items():
    ax.plot(np.array(sizes) / (n_states * n_actions), values, marker="o", label=name)
ax.axhline(exact, color="black", linestyle="--", label=f"exact ({exact:.3f} nats)")
ax.set_xscale("log")
ax.set_xlabel("samples per (state, action) pair")
ax.set_ylabel("expected control information (nats)")
ax.legend()
fig.tight_layout()

# %%
# The estimates at the smallest and the largest sample size, against the exact value:
for name, values in estimates.items():
    print(f"{name:12s} {values[0]:.3f} -> {values[-1]:.3f} nats (exact {exact:.3f})")

"""
Continuous states: cells versus k-nearest neighbours
====================================================

A continuous system with a known control information
(:class:`infocontrol.testing.DisplacementSystem`: each action moves the state by a fixed
displacement plus Gaussian noise). The cell estimate tessellates the states into Voronoi cells
and estimates M over the cell labels; its value depends on how many cells there are, the
*resolution*. The kNN estimate (:func:`infocontrol.knn_control_information`) needs no cells.
"""

import matplotlib.pyplot as plt
import numpy as np

import infocontrol as ic
from infocontrol.testing import DisplacementSystem

steps = 0.1 * np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [0.0, 0.0]])
system = DisplacementSystem(steps, noise=0.05)
truth, truth_se = system.exact_control_information(20_000, rng=0)
obs, actions, next_obs = system.sample(10_000, rng=1)

cells = [25, 100, 250, 500, 1000]
by_cells = []
for n_cells in cells:
    disc = ic.VoronoiDiscretizer(n_cells=n_cells, rng=0).fit(np.vstack([obs, next_obs]))
    ci = ic.control_information(
        disc.predict(obs), actions, disc.predict(next_obs), estimator="grassberger"
    )
    by_cells.append(ci.expected)
knn = ic.knn_control_information(obs, actions, next_obs, k=3, rng=0).expected

fig, ax = plt.subplots(figsize=(6, 4))
ax.plot(cells, by_cells, marker="o", label="cells (grassberger)")
ax.axhline(knn, color="tab:orange", label=f"kNN, k=3 ({knn:.3f})")
ax.axhline(truth, color="black", linestyle="--", label=f"exact ({truth:.3f})")
ax.set_xscale("log")
ax.set_xlabel("number of Voronoi cells")
ax.set_ylabel("expected control information (nats)")
ax.legend()
fig.tight_layout()

# %%
# The cell estimate moves with the number of cells, the kNN estimate does not depend on one:
print(f"exact {truth:.3f} +- {truth_se:.3f}, kNN {knn:.3f}, cells " +
      ", ".join(f"{n}: {m:.3f}" for n, m in zip(cells, by_cells, strict=True)))

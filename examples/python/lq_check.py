#!/usr/bin/python3
"""The paper's first result: for a potential LQ game, minimising the potential gives the exact
open-loop Nash equilibrium (two players, 200 random initial conditions).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/lq_check.py [figure.png]
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import gameplan

check = gameplan.lq_check(samples=200, seed=1)
print(check)
steps = np.arange(check.potential_mean_states.shape[0])
fig, axes = plt.subplots(1, check.potential_mean_states.shape[1], figsize=(12, 3), sharex=True)
for i, ax in enumerate(axes):
    ax.plot(steps, check.nash_mean_states[:, i], lw=3, alpha=0.4, label="exact Nash")
    ax.plot(steps, check.potential_mean_states[:, i], "k--", lw=1, label="potential")
    ax.set_title(f"x[{i}] (mean of {check.samples})")
    ax.set_xlabel("step")
axes[0].legend()
figure = sys.argv[1] if len(sys.argv) > 1 else "lq_check.png"
fig.tight_layout()
fig.savefig(figure, dpi=120)
print(f"largest state difference {check.max_state_difference:.1e}; figure: {figure}")
sys.exit(0 if check.max_state_difference < 1e-6 else 1)

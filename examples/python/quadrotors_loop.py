#!/usr/bin/python3
"""The paper's experiment from a Python loop: two quadrotors carry a rod among two people.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/quadrotors_loop.py

The world is this script's: the drones execute the first control of each plan (their own
dynamics, gameplan.step), and the people walk straight to their goals at 1 m/s whatever the
drones do — not the planner's prediction of them. The planner only plans.
"""
import os
import sys

import numpy as np

import gameplan

here = os.path.dirname(os.path.abspath(__file__))
scene = gameplan.load(os.path.join(here, "..", "quadrotors_rod_humans.yaml"))
planner = gameplan.Planner(scene)  # the scenario's mpc: section (20 ms budget per plan)
people = {"person1": np.array([0.4, 2.5]), "person2": np.array([-0.4, -2.5])}

states = scene.initial_states()
closest, rod_error, times, flagged = np.inf, 0.0, [], 0
for k in range(120):
    plan = planner.plan(states)
    times.append(plan.solve_time_ms)
    flagged += plan.flagged
    moved = gameplan.step(scene, states, plan.controls)
    for i, name in enumerate(scene.agents):
        if name in people:
            x = states[i].copy()
            gap = people[name] - x[:2]
            x[:2] += gap * min(1.0, 1.0 * scene.dt / max(np.linalg.norm(gap), 1e-12))
            moved[i] = x
    states = moved
    closest = min(closest, gameplan.min_clearance(scene, states))
    rod_error = max(rod_error, abs(np.linalg.norm(states[0][:3] - states[1][:3]) - 0.5))

goals = {"quad1": [2.5, -0.25, 1.0], "quad2": [2.5, 0.25, 1.0]}
arrived = all(np.linalg.norm(states[scene.agents.index(n)][:3] - g) < 0.1 for n, g in goals.items())
print(f"120 steps: median plan {np.median(times):.2f} ms (max {np.max(times):.1f}), {flagged} flagged")
print(f"least clearance {closest:+.3f} m, rod length error {rod_error:.1e} m, drones at their goals: {arrived}")
sys.exit(0 if closest >= 0 and arrived else 1)

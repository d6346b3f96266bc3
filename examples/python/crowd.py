#!/usr/bin/python3
"""A random crowd built in Python: N unicycles at constant density, each walking to its goal,
a proximity cost within 1 m and at least 0.3 m between any two (the crowd family of
`gameplan generate crowd`). The scenario is a dict of the YAML schema.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/crowd.py [N] [seed]
"""
import sys

import numpy as np

import gameplan

n = int(sys.argv[1]) if len(sys.argv) > 1 else 16
rng = np.random.default_rng(int(sys.argv[2]) if len(sys.argv) > 2 else 1)
side = 3.0 * np.sqrt(n)


def spread_points(count):
    """Uniform in the square, at least 0.5 m apart."""
    points = []
    while len(points) < count:
        p = rng.uniform(0.0, side, 2)
        if all(np.linalg.norm(p - q) >= 0.5 for q in points):
            points.append(p)
    return np.array(points)


starts, goals = spread_points(n), spread_points(n)
agents = []
for i, (s, g) in enumerate(zip(starts, goals)):
    heading = float(np.arctan2(*(g - s)[::-1]))
    agents.append({"name": f"p{i}", "dynamics": {"type": "unicycle"},
                   "initial_state": [s[0], s[1], heading, 0.0],
                   "cost": {"goal": [g[0], g[1], heading, 0.0], "Q": [0.1, 0.1, 0, 0], "R": [1, 1],
                            "Q_terminal": [50, 50, 0, 5]}})
scene = gameplan.Scenario.from_dict({
    "name": f"crowd of {n}", "horizon": 50, "dt": 0.1, "agents": agents,
    "interactions": [{"type": "proximity", "d_m": 1.0, "form": "treats_others_alike",
                      "coefficients": {a["name"]: 1.0 for a in agents}}],
    "constraints": [{"type": "min_distance", "distance": 0.3},
                    {"type": "control_bounds", "lower": [-3, -3], "upper": [3, 3]}],
})
result = gameplan.solve(scene)
print(result)
print(f"{len(result.groups)} interaction group(s); closest pair {result.min_distance:.3f} m; "
      f"certificate took {result.certificate.time_ms:.0f} ms")
sys.exit(0 if result.certified else 1)

#!/usr/bin/python3
"""The paper's crossing: four unicycles swap corners of a 3 m square (Fig. four_agents).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/crossing.py [figure.png]

Solves the potential game, checks the answer with the Nash certificate, and draws it.
"""
import os
import sys

import gameplan

here = os.path.dirname(os.path.abspath(__file__))
scene = gameplan.load(os.path.join(here, "..", "four_unicycles.yaml"))
print(scene)
print(gameplan.analyze(scene).structure)

result = gameplan.solve(scene)
print(result)
for agent in result.agents:
    x, y = agent.states[-1, :2]
    print(f"  {agent.name}: cost {agent.cost:.3f}, ends at ({x:.2f}, {y:.2f}), "
          f"{agent.goal_distance:.3f} m from its goal")

# The certificate again, from the trajectories alone (what `gameplan verify` does).
check = gameplan.verify(scene, {a.name: (a.states, a.controls) for a in result.agents})
print(f"certified: {check.certified} (largest relative gain {check.max_relative_gain:.1e})")

figure = sys.argv[1] if len(sys.argv) > 1 else "crossing.png"
gameplan.plot(result, figure)
print(f"figure: {figure}")
sys.exit(0 if check.certified else 1)

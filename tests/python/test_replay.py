"""Planning among recorded people from Python: gameplan.mpc(scene, episodes=...) as the command
line runs it, and the replayed world as recorded."""
import json
import os
import subprocess

import numpy as np
import pytest

import gameplan

EXAMPLES = os.environ.get("GAMEPLAN_EXAMPLES", os.path.join(os.path.dirname(__file__), "..", "..", "examples"))
HOTEL = os.path.join(EXAMPLES, "..", "data", "eth_ucy", "biwi_hotel.txt")


def test_episodes_are_the_command_lines_and_reproducible():
    scene = gameplan.load(os.path.join(EXAMPLES, "replay", "hotel.yaml"))
    # Without a time budget (which makes a plan depend on the machine's speed).
    a = gameplan.mpc(scene, episodes=2, seed=3, time_budget_ms=0)
    b = gameplan.mpc(scene, episodes=2, seed=3, time_budget_ms=0)
    assert [e["min_distance"] for e in a] == [e["min_distance"] for e in b]
    cli = os.environ.get("GAMEPLAN_CLI")
    if cli:
        out = subprocess.run([cli, "mpc", os.path.join(EXAMPLES, "replay", "hotel.yaml"), "--episodes", "2",
                              "--seed", "3", "--time-budget", "0", "--json"], capture_output=True, text=True)
        j = json.loads(out.stdout)
        for mine, theirs in zip(a, j["episodes"]):
            assert mine["start_frame"] == theirs["start_frame"] and mine["collisions"] == theirs["collisions"]
            assert abs(mine["min_distance"] - theirs["min_distance"]) < 1e-12
    for e in a:
        assert 0 <= e["collisions_on_appearance"] <= e["collisions"]
        assert e["robot_positions"].shape == (e["steps"] + 1, 2)
        assert np.linalg.norm(e["robot_positions"][0] - e["start"]) < 1e-9
    with pytest.raises(gameplan.InputError, match="replay"):
        gameplan.mpc(gameplan.load(os.path.join(EXAMPLES, "four_unicycles.yaml")), episodes=1)


def test_the_replayed_world_is_the_recording():
    rows = [line.split() for line in open(HOTEL)]
    first = min(int(float(r[0])) for r in rows)
    world = gameplan.ReplayWorld(HOTEL)
    at_start = world.at(0.0)
    for r in rows:
        if int(float(r[0])) == first:
            position, _ = at_start[int(float(r[1]))]
            assert np.allclose(position, [float(r[2]), float(r[3])], atol=1e-12)
    lo, hi = world.walkable_box
    assert np.all(hi - lo > 1.0) and world.duration > 100

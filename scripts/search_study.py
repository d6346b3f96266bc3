#!/usr/bin/python3
"""The family of issue 23's stalls: four unicycles that start close together (every start at
least 0.05 m from the others, all inside a 0.5 m square) and drive to random goals in a 6 m
square, coupled only by a soft proximity cost 200 (d - 0.5)^2 within 0.5 m (no constraints).
Each scene is solved by `gameplan solve` in a fresh process, with the search's fallback (the
default) and without it (--fallback-starts 0), and `gameplan equilibria` lists its equilibria.

  /usr/bin/python3 scripts/search_study.py [--scenes 5] [--seed 1] [--starts 16] [--gameplan build/gameplan]
"""
import argparse
import json
import math
import os
import random
import subprocess
import tempfile


def scene(rng, index, goal_square):
    starts = []
    while len(starts) < 4:
        p = (rng.uniform(0, 0.5), rng.uniform(0, 0.5))
        if all(math.dist(p, q) >= 0.05 for q in starts):
            starts.append(p)
    lines = [f"name: soft proximity scene {index}", "horizon: 50", "dt: 0.1", "agents:"]
    for i, (x, y) in enumerate(starts):
        gx = rng.uniform(0.25 - goal_square / 2, 0.25 + goal_square / 2)
        gy = rng.uniform(0.25 - goal_square / 2, 0.25 + goal_square / 2)
        heading = math.atan2(gy - y, gx - x)
        lines += [f"  - name: agent{i + 1}",
                  "    dynamics: {type: unicycle}",
                  f"    initial_state: [{x:.4f}, {y:.4f}, {heading:.4f}, 0.0]",
                  f"    cost: {{goal: [{gx:.4f}, {gy:.4f}, {heading:.4f}, 0.0], Q: [0.1, 0.1, 0.0, 0.0], "
                  "R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]}"]
    lines += ["interactions:", "  - type: proximity", "    d_m: 0.5", "    form: treats_others_alike",
              "    coefficients: {" + ", ".join(f"agent{i + 1}: 200.0" for i in range(4)) + "}"]
    return "\n".join(lines) + "\n"


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    try:
        return p.returncode, json.loads(p.stdout)
    except json.JSONDecodeError:
        return p.returncode, {"error": p.stderr.strip()}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--gameplan", default="build/gameplan")
    ap.add_argument("--goal-square", type=float, default=6.0, help="side (m) of the square of the goals")
    ap.add_argument("--keep", help="write the scenes into this folder")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    with tempfile.TemporaryDirectory() as tmp:
        folder = a.keep or tmp
        os.makedirs(folder, exist_ok=True)
        for s in range(a.scenes):
            path = os.path.join(folder, f"soft_proximity_{a.seed}_{s}.yaml")
            with open(path, "w") as f:
                f.write(scene(rng, s, a.goal_square))
            _, plain = run([a.gameplan, "solve", path, "--json", "--fallback-starts", "0"])
            _, searched = run([a.gameplan, "solve", path, "--json"])
            _, eq = run([a.gameplan, "equilibria", path, "--json", "--starts", str(a.starts)])

            def line(j):
                if "error" in j:
                    return "error: " + j["error"]
                cert = (j.get("certificate") or {}).get("certified")
                return (f"{j['status']}, {'certified' if cert else 'NOT certified'}, potential "
                        f"{j['potential_value']:.6g}, {j['restarts']} restarts, {j.get('search_starts', 0)} "
                        f"further starts, solve {j['solve_time_ms']:.0f} ms")
            print(f"scene {s}: {os.path.basename(path)}")
            print(f"  solve, no fallback: {line(plain)}")
            print(f"  solve (default):    {line(searched)}")
            if "error" in eq:
                print(f"  equilibria: error: {eq['error']}")
            else:
                pots = ", ".join(f"{e['potential']:.6g}" for e in eq["equilibria"])
                print(f"  equilibria: {len(eq['equilibria'])} from {eq['solved']} starts ({eq['pruned']} pruned), "
                      f"{eq['wall_time_ms']:.0f} ms wall: potentials {pots}")


if __name__ == "__main__":
    main()

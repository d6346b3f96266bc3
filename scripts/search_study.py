#!/usr/bin/python3
"""The family of issue 23's stalls: four unicycles that start close together (every start at
least 0.05 m from the others, all inside a 0.5 m square) and drive to random goals in a 6 m
square, coupled only by a soft proximity cost 200 (d - 0.5)^2 within 0.5 m (no constraints).
Each scene is solved by `gameplan solve` in a fresh process, with the search's fallback (the
default) and without it (--fallback-starts 0), and `gameplan equilibria` lists its equilibria.

  /usr/bin/python3 scripts/search_study.py [--scenes 5] [--seed 1] [--starts 16] [--gameplan build/gameplan]

With --scenario, compares `gameplan equilibria --starts N` on that scene with R random starts
(fresh `gameplan solve` processes from zero controls plus a seeded perturbation of std
--random-spread, no fallback): the distinct certified equilibria each finds (positions within
--tolerance m are one), which of the random ones the search missed, and the wall times beside
one default `gameplan solve`.

  /usr/bin/python3 scripts/search_study.py --scenario examples/four_unicycles.yaml --random 256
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


def positions(result):
    out = []
    for a in result["agents"]:
        pos = a.get("position_indices") or [0, 1]
        out.append([[row[p] for p in pos[:2]] for row in a["states"]])
    return out


def gap(a, b):
    return max(abs(x - y) for pa, pb in zip(a, b) for ra, rb in zip(pa, pb) for x, y in zip(ra, rb))


def compare(a):
    import time
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.time()
        subprocess.run([a.gameplan, "solve", a.scenario, "--json"], capture_output=True)
        one = time.time() - t0
        t0 = time.time()
        eq_file = os.path.join(tmp, "eq.json")
        subprocess.run([a.gameplan, "equilibria", a.scenario, "--starts", str(a.starts), "--out", eq_file],
                       capture_output=True)
        search_wall = time.time() - t0
        found = [(e["potential"], positions(e["result"])) for e in json.load(open(eq_file))["equilibria"]]
        randoms = []
        t0 = time.time()
        for s in range(a.random):
            out = os.path.join(tmp, f"r{s}.json")
            p = subprocess.run([a.gameplan, "solve", a.scenario, "--fallback-starts", "0", "--seed", str(s + 1),
                                "--perturbation", str(a.random_spread), "--out", out], capture_output=True)
            if p.returncode != 0 or not os.path.exists(out):
                continue
            r = json.load(open(out))
            x = positions(r)
            if all(gap(x, y) > a.tolerance for _, y in randoms):
                randoms.append((r["potential_value"], x))
        random_wall = time.time() - t0
    missed = [p for p, x in randoms if all(gap(x, y) > a.tolerance for _, y in found)]
    print(f"{a.scenario}: one default solve {one * 1e3:.0f} ms wall (a fresh process)")
    print(f"  equilibria --starts {a.starts}: {len(found)} distinct, {search_wall * 1e3:.0f} ms wall "
          f"({search_wall / one:.1f}x): potentials {', '.join(f'{p:.6g}' for p, _ in found)}")
    print(f"  {a.random} random starts (std {a.random_spread}): {len(randoms)} distinct certified, "
          f"{random_wall:.1f} s: potentials {', '.join(f'{p:.6g}' for p, _ in sorted(randoms))}")
    print(f"  found by the random starts and missed by the search: {len(missed)}"
          + (f" (potentials {', '.join(f'{p:.6g}' for p in sorted(missed))})" if missed else ""))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--gameplan", default="build/gameplan")
    ap.add_argument("--goal-square", type=float, default=6.0, help="side (m) of the square of the goals")
    ap.add_argument("--keep", help="write the scenes into this folder")
    ap.add_argument("--scenario", help="compare the search with random starts on this scene")
    ap.add_argument("--random", type=int, default=256)
    ap.add_argument("--random-spread", type=float, default=0.5)
    ap.add_argument("--tolerance", type=float, default=0.05)
    a = ap.parse_args()
    if a.scenario:
        return compare(a)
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

#!/usr/bin/python3
"""The equilibrium search's wall time against one default solve, as a user meets them: each a
fresh `gameplan` process, the two alternated, the medians (and the slowest) of --runs of each.

  /usr/bin/python3 scripts/search_ratio.py examples/four_unicycles.yaml [--starts 16] [--runs 5]
  /usr/bin/python3 scripts/search_ratio.py --crowds 1-14 [--agents 16]

--crowds generates `gameplan generate crowd --agents N --seed S` for each seed (into a temporary
folder) and measures each."""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time


def seeds(text):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def timed(cmd):
    t = time.perf_counter()
    done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    if done.returncode not in (0, 1):  # 1: ran, but nothing certified (reported below)
        sys.exit(f"failed ({done.returncode}): {' '.join(cmd)}")
    return wall, json.loads(done.stdout)


def measure(gameplan, scene, starts, runs):
    solve, search, found = [], [], None
    for r in range(runs):
        print(f"\r{os.path.basename(scene)}: run {r + 1} of {runs}", end="", file=sys.stderr, flush=True)
        solve.append(timed([gameplan, "solve", scene, "--json"])[0])
        wall, result = timed([gameplan, "equilibria", scene, "--starts", str(starts), "--json"])
        search.append(wall)
        found = len(result["equilibria"])
    print("\r" + " " * 60 + "\r", end="", file=sys.stderr)
    a, b = statistics.median(solve), statistics.median(search)
    print(f"{scene}: solve {a * 1e3:.1f} ms (slowest {max(solve) * 1e3:.1f}), equilibria --starts {starts} "
          f"{b * 1e3:.1f} ms (slowest {max(search) * 1e3:.1f}), {found} found: {b / a:.2f}x")
    return b / a


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenes", nargs="*")
    p.add_argument("--crowds", type=seeds, default=[], help="crowd seeds, e.g. 1-14 or 1,3,5")
    p.add_argument("--agents", type=int, default=16)
    p.add_argument("--starts", type=int, default=16)
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--gameplan", default="build/gameplan")
    a = p.parse_args()
    if not a.scenes and not a.crowds:
        p.error("give scenes or --crowds")
    if a.runs < 1 or a.starts < 1:
        p.error("--runs and --starts must be >= 1")
    ratios = []
    with tempfile.TemporaryDirectory() as folder:
        scenes = list(a.scenes)
        for s in a.crowds:
            path = os.path.join(folder, f"crowd{a.agents}_{s}.yaml")
            subprocess.run([a.gameplan, "generate", "crowd", "--agents", str(a.agents), "--seed", str(s), "--out", path],
                           check=True, stdout=subprocess.DEVNULL)
            scenes.append(path)
        for scene in scenes:
            ratios.append(measure(a.gameplan, scene, a.starts, a.runs))
    if len(ratios) > 1:
        print(f"{len(ratios)} scenes: {min(ratios):.2f}-{max(ratios):.2f}x, mean {statistics.mean(ratios):.2f}x")


if __name__ == "__main__":
    main()

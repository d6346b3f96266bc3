#!/usr/bin/python3
"""Synthetic recovery, the inverse-game field's test of `gameplan fit`: a game with known
parameters is solved, its positions (every agent, every step) observed with Gaussian noise
sigma, and the parameters fitted from a start 20 % away (each parameter scaled by a random
factor in [0.8, 1.2], a goal entry moved by +-0.5 m). Prints, per scene and sigma, the median
and 90th-percentile error of each parameter (relative to max(|truth|, 1): goals in metres), how
many fits converged, and the fit's median time against one equilibrium solve of the scene.

  PYTHONPATH=build/python /usr/bin/python3 scripts/fit_recovery.py [--draws 20] [--seed 1]
      [--method likelihood|residual]
"""
import argparse
import os
import statistics
import sys
import time

import numpy as np

import gameplan

HERE = os.path.dirname(os.path.abspath(__file__))
EXAMPLES = os.path.join(HERE, "..", "examples")

SCENES = {
    "crossing (four_unicycles)": (
        lambda: gameplan.load(os.path.join(EXAMPLES, "four_unicycles.yaml")),
        ["agents.agent1.cost.goal.0", "agents.agent2.cost.goal.1", "agents.agent3.cost.R.0",
         "constraints.0.distance"]),
    "three unicycles": (
        lambda: gameplan.load(os.path.join(EXAMPLES, "three_unicycles.yaml")),
        ["agents.agent1.cost.goal.0", "agents.agent2.cost.R.1", "interactions.0.coefficients.agent1",
         "interactions.0.d_m"]),
    "crowd of 8": (
        lambda: gameplan.generate_crowd(8, seed=3),
        ["agents.p0.cost.goal.0", "agents.p3.cost.R.0", "interactions.0.coefficients.p1", "interactions.0.d_m"]),
}


def perturbed(scene, paths, rng):
    start = {}
    for p in paths:
        v = scene.parameter(p)
        start[p] = v + rng.uniform(-0.5, 0.5) if ".goal." in p else v * rng.uniform(0.8, 1.2)
    return scene.with_parameters(start)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sigmas", default="0,0.02,0.05,0.1")
    ap.add_argument("--method", default="likelihood", choices=["likelihood", "residual"])
    a = ap.parse_args()
    sigmas = [float(s) for s in a.sigmas.split(",")]
    rng = np.random.default_rng(a.seed)
    for name, (make, paths) in SCENES.items():
        scene = make()
        truth = {p: scene.parameter(p) for p in paths}
        solve_ms = []
        for _ in range(5):
            t0 = time.perf_counter()
            r = gameplan.solve(scene, certify=False)
            solve_ms.append(1e3 * (time.perf_counter() - t0))
        solve = statistics.median(solve_ms)
        exact = {ag.name: ag.states[:, :2] for ag in r.agents}
        print(f"\n{name}: one solve {solve:.1f} ms (median of 5, Python call)")
        print(f"  {'sigma':>6} {'conv.':>6} {'fit ms':>8} {'x solve':>8}  " +
              "  ".join(f"{p.split('.', 1)[1][:28]:>28}" for p in paths))
        for sigma in sigmas:
            errors = {p: [] for p in paths}
            stderrs = {p: [] for p in paths}
            times, converged = [], 0
            for d in range(a.draws):
                obs = {k: v + sigma * rng.standard_normal(v.shape) for k, v in exact.items()}
                start = perturbed(scene, paths, rng)
                t0 = time.perf_counter()
                try:
                    f = gameplan.fit(start, obs, parameters=paths, noise=sigma if sigma > 0 else None, method=a.method)
                except gameplan.InputError as e:  # counted as not converged, its error 1
                    print(f"\n  sigma {sigma}, draw {d + 1}: {e}", file=sys.stderr)
                    times.append(1e3 * (time.perf_counter() - t0))
                    for p in paths:
                        errors[p].append(1.0)
                    continue
                times.append(1e3 * (time.perf_counter() - t0))
                converged += f.converged
                for p in paths:
                    errors[p].append(abs(f.parameters[p] - truth[p]) / max(abs(truth[p]), 1.0))
                    se = f.stderr[p]
                    stderrs[p].append(float("inf") if se is None else se / max(abs(truth[p]), 1.0))
                print(f"\r  sigma {sigma}: draw {d + 1} of {a.draws}", end="", file=sys.stderr, flush=True)
            print("\r" + " " * 40 + "\r", end="", file=sys.stderr)
            cells = []
            for p in paths:
                e = sorted(errors[p])
                cells.append(f"{statistics.median(e):>12.2e} / {e[int(0.9 * (len(e) - 1))]:.2e}")
            t = statistics.median(times)
            print(f"  {sigma:>6} {converged:>3}/{a.draws:<2} {t:>8.1f} {t / solve:>8.1f}  " +
                  "  ".join(f"{c:>28}" for c in cells))
            if sigma > 0:  # the fits' own standard errors: what the data allow at this noise
                print(f"  {'stderr':>6} {'':>6} {'':>8} {'':>8}  " +
                      "  ".join(f"{statistics.median(stderrs[p]):>28.2e}" for p in paths))
    print("\n(each parameter: median / 90th-percentile error, relative to max(|truth|, 1); stderr: the median of")
    print(" the fits' standard errors at the noise, relative alike: the Cramer-Rao scale of what the data determine)")


if __name__ == "__main__":
    main()

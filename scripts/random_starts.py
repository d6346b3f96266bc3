#!/usr/bin/python3
"""Solve a unicycle scenario from random starts, one fresh `gameplan solve` process each, and
report how many converged and were certified, the solve times (mean, median, 90th and 99th
percentile, max) and the certificate's (mean, median). The starts perturb every agent's position uniformly within +-SPREAD m and its
heading within +-HEADING rad (the paper does not state its spread).

  /usr/bin/python3 scripts/random_starts.py examples/four_unicycles.yaml [--samples 200]
      [--spread 0.5] [--heading 0.3] [--seed 1] [--gameplan build/gameplan]
"""
import argparse
import json
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario")
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--spread", type=float, default=0.5)
    p.add_argument("--heading", type=float, default=0.3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--gameplan", default="build/gameplan")
    a = p.parse_args()
    text = open(a.scenario).read()
    pattern = re.compile(r"initial_state: \[([^\]]*)\]")
    if not pattern.search(text):
        sys.exit("error: no 'initial_state: [...]' lists in " + a.scenario)
    rng = random.Random(a.seed)
    times, cert_times, converged, certified, failures = [], [], 0, 0, []
    with tempfile.TemporaryDirectory() as tmp:
        for s in range(a.samples):
            def perturb(m):
                x = [float(v) for v in m.group(1).split(",")]
                x[0] += rng.uniform(-a.spread, a.spread)
                x[1] += rng.uniform(-a.spread, a.spread)
                if len(x) > 2:
                    x[2] += rng.uniform(-a.heading, a.heading)
                return "initial_state: [" + ", ".join(repr(v) for v in x) + "]"
            path = os.path.join(tmp, f"start{s}.yaml")
            with open(path, "w") as f:
                f.write(pattern.sub(perturb, text))
            run = subprocess.run([a.gameplan, "solve", path, "--json"], capture_output=True, text=True)
            if run.returncode == 2:  # e.g. a start that violates a constraint: not a sample
                failures.append(f"start {s}: {run.stderr.strip()}")
                continue
            r = json.loads(run.stdout)
            times.append(r["solve_time_ms"])
            converged += r["status"] == "converged"
            if r["certificate"]:
                cert_times.append(r["certificate"]["time_ms"])
            ok = bool(r["certificate"] and r["certificate"]["certified"])
            certified += ok
            if not ok:
                reason = r["certificate"].get("reason") if r["certificate"] else r["status"]
                failures.append(f"start {s}: {r['status']}, not certified: {reason}")
    times.sort()
    pct = lambda q: times[min(len(times) - 1, int(q * len(times)))]
    print(json.dumps({"scenario": a.scenario, "samples": len(times), "converged": converged,
                      "certified": certified, "mean_ms": statistics.mean(times),
                      "median_ms": statistics.median(times), "p90_ms": pct(0.9), "p99_ms": pct(0.99),
                      "max_ms": times[-1],
                      "certificate_mean_ms": statistics.mean(cert_times) if cert_times else None,
                      "certificate_median_ms": statistics.median(cert_times) if cert_times else None,
                      "not_certified_or_skipped": failures}, indent=2))


if __name__ == "__main__":
    main()

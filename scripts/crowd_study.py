#!/usr/bin/python3
"""Random crowds as a new user meets them: for each N, SEEDS scenes from `gameplan generate crowd`,
each solved by a fresh `gameplan solve --json` process with its defaults (certificate included),
and the crossing's nominal solve (examples/four_unicycles.yaml) timed the same way in the same
run, between the crowds, so that the times can be stated as multiples of it. Reports per N:
converged, certified, restarts, groups, inner iterations, the joint problem's accepted Newton
steps, solve time (median, mean, max), the median's ratio to the crossing's median and the largest
peak memory; with several N, the fitted exponent of the median time.

  /usr/bin/python3 scripts/crowd_study.py [--agents 8 16 32] [--seeds 10] [--timeout 900]
      [--linear-solver auto|riccati|sparse] [--initial-guess zero|solo] [--gameplan build/gameplan] [--generate-with build/gameplan]
      [--json out.json] [--plot scaling.png]
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time


def solve(gameplan, scenario, extra, timeout):
    """The solve's JSON, with its process's peak resident memory (MB) as "peak_mb"; None on timeout."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen([gameplan, "solve", scenario, "--json"] + extra, stdout=out, stderr=err, text=True)
        deadline = time.monotonic() + timeout
        while True:  # os.wait4 for the child's own rusage (its peak memory)
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid == proc.pid:
                proc.returncode = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() > deadline:
                proc.kill()
                proc.wait()
                return None
            time.sleep(0.005)
        peak_mb = usage.ru_maxrss / 1024
        out.seek(0)
        err.seek(0)
        text = out.read()
        try:
            j = json.loads(text)
        except json.JSONDecodeError:
            sys.exit(f"error: gameplan solve {scenario} printed no JSON (exit {proc.returncode}):\n{err.read()}")
    j["peak_mb"] = peak_mb
    return j


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agents", type=int, nargs="+", default=[8, 16, 32])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per solve")
    p.add_argument("--linear-solver", default="auto", choices=["auto", "riccati", "sparse"])
    p.add_argument("--initial-guess", choices=["zero", "solo"], help="the cold start (default: gameplan's own)")
    p.add_argument("--gameplan", default="build/gameplan")
    p.add_argument("--generate-with", help="the gameplan that writes the scenes (default --gameplan): "
                   "to solve the same scenes with an older build")
    p.add_argument("--crossing", default=os.path.join(os.path.dirname(__file__), "..", "examples", "four_unicycles.yaml"))
    p.add_argument("--json", help="write every run's figures here")
    p.add_argument("--plot", help="draw every solve's time against N (log-log) beside the crossing's, as PNG")
    a = p.parse_args()
    crossing, rows, runs = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for n in a.agents:
            r = {"agents": n, "times": [], "inner": [], "steps": [], "peak_mb": [], "converged": 0, "certified": 0,
                 "restarts": 0, "groups": [], "timeouts": 0}
            for seed in range(1, a.seeds + 1):
                path = os.path.join(tmp, f"crowd{n}_{seed}.yaml")
                subprocess.run([a.generate_with or a.gameplan, "generate", "crowd", "--agents", str(n), "--seed", str(seed),
                                "-o", path], check=True, capture_output=True)
                c = solve(a.gameplan, a.crossing, ["--no-certify"], 60)
                if c:
                    crossing.append(c["solve_time_ms"])
                extra = [] if a.linear_solver == "auto" else ["--linear-solver", a.linear_solver]
                if a.initial_guess:
                    extra += ["--initial-guess", a.initial_guess]
                j = solve(a.gameplan, path, extra, a.timeout)
                if j is None:
                    r["timeouts"] += 1
                    print(f"  N = {n} seed {seed}: no answer in {a.timeout:.0f} s", file=sys.stderr, flush=True)
                    continue
                cert = j.get("certificate") or {}
                ok = j["status"] == "converged"
                r["converged"] += ok
                r["certified"] += bool(cert.get("certified"))
                r["restarts"] += j["restarts"]
                r["times"].append(j["solve_time_ms"])
                r["inner"].append(j["inner_iterations"])
                r["groups"].append(len(j["groups"]))
                steps = (j.get("newton_steps") or {}).get("accepted", 0)
                r["steps"].append(steps)
                r["peak_mb"].append(j["peak_mb"])
                runs.append({"agents": n, "seed": seed, "status": j["status"], "certified": cert.get("certified"),
                             "solve_time_ms": j["solve_time_ms"], "inner_iterations": j["inner_iterations"],
                             "newton_steps": steps, "peak_mb": j["peak_mb"],
                             "restarts": j["restarts"], "groups": len(j["groups"]),
                             "linear_solver": (j.get("linear_solver") or {}).get("used")})
                print(f"  N = {n} seed {seed}: {j['status']}, certified {cert.get('certified')}, "
                      f"{j['solve_time_ms']:.0f} ms, {j['inner_iterations']} inner ({steps} joint steps), "
                      f"{j['restarts']} restarts, {j['peak_mb']:.0f} MB", file=sys.stderr, flush=True)
            rows.append(r)
    xmed = statistics.median(crossing) if crossing else float("nan")
    print(f"crossing (four_unicycles.yaml, fresh process, no certificate): median {xmed:.2f} ms over {len(crossing)} runs")
    print(f"{'N':>5} {'conv':>6} {'cert':>6} {'restarts':>9} {'groups':>7} {'inner med':>10} {'steps med':>10} "
          f"{'median ms':>10} {'mean ms':>9} {'max ms':>9} {'x crossing':>11} {'peak MB':>8}")
    for r in rows:
        t = r["times"]
        med = statistics.median(t) if t else float("nan")
        total = a.seeds
        print(f"{r['agents']:>5} {r['converged']:>3}/{total:<2} {r['certified']:>3}/{total:<2} {r['restarts']:>9} "
              f"{statistics.median(r['groups']) if r['groups'] else 0:>7.0f} "
              f"{statistics.median(r['inner']) if r['inner'] else 0:>10.0f} "
              f"{statistics.median(r['steps']) if r['steps'] else 0:>10.0f} {med:>10.1f} "
              f"{statistics.mean(t) if t else float('nan'):>9.1f} {max(t) if t else float('nan'):>9.1f} "
              f"{med / xmed:>11.0f} {max(r['peak_mb']) if r['peak_mb'] else float('nan'):>8.0f}"
              + (f"  ({r['timeouts']} timed out)" if r["timeouts"] else ""))
    pts = [(math.log(r["agents"]), math.log(statistics.median(r["times"]))) for r in rows if r["times"]]
    if len(pts) >= 2:
        mx = sum(x for x, _ in pts) / len(pts)
        my = sum(y for _, y in pts) / len(pts)
        slope = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)
        print(f"fitted exponent of the median solve time against N: {slope:.2f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"crossing_median_ms": xmed, "runs": runs}, f, indent=1)
    if a.plot:
        plot(a.plot, rows, xmed, a.seeds)


def plot(path, rows, crossing_ms, seeds):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for r in rows:
        ax.scatter([r["agents"]] * len(r["times"]), r["times"], color="C0", alpha=0.5, s=18)
    ns = [r["agents"] for r in rows if r["times"]]
    ax.plot(ns, [statistics.median(r["times"]) for r in rows if r["times"]], color="C0", marker="o",
            label=f"random crowds, median of {seeds} seeds")
    ax.axhline(crossing_ms, color="C1", linestyle="--", label=f"the crossing (4 agents), {crossing_ms:.1f} ms")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.set_xlabel("agents N")
    ax.set_ylabel("solve time (ms), a fresh gameplan solve each")
    ax.set_title("random crowds at constant density (gameplan generate crowd)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=150)


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Figures for gameplan results (run with Debian's /usr/bin/python3 and python3-matplotlib).

  gameplan_plot.py lq-check DATA.json -o FIG.png
  gameplan_plot.py trajectories RESULT.json -o FIG.png [--gif ANIM.gif] [--snapshots N]
  gameplan_plot.py bench REPORT.json -o FIG.png
"""
import argparse
import json
import os
import sys

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Circle
except ImportError as missing:
    print(f"error: {missing}; run with Debian's /usr/bin/python3 and install python3-matplotlib "
          "python3-numpy python3-pil", file=sys.stderr)
    sys.exit(2)


def fail(msg):
    print(f"error: {msg}", file=sys.stderr)
    sys.exit(2)


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except OSError as e:
        fail(f"cannot read {path}: {e.strerror}")
    except json.JSONDecodeError as e:
        fail(f"{path}: not valid JSON: {e}")


FIGURE_EXTENSIONS = (".png", ".pdf", ".svg", ".jpg")


def check_output(path, extensions):
    """Fail before drawing anything when the figure could not be written."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in extensions:
        fail(f"cannot write {path}: the file name must end in {' or '.join(extensions)}")
    if os.path.isdir(path):
        fail(f"cannot write {path}: it is a folder")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        fail(f"cannot write {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        fail(f"cannot write {path}: the folder {folder} is not writable")


def save_atomically(fig, path, **kw):
    """Write the whole figure or nothing."""
    root, ext = os.path.splitext(path)
    tmp = f"{root}.tmp-{os.getpid()}{ext}"
    try:
        fig.savefig(tmp, **kw)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def save_gif(path, draw, frames, dt, size):
    """An animation, each frame drawn by draw(ax, k), written whole or not at all: to a
    temporary file renamed into place."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = plt.subplots(figsize=size)

    def update(k):
        ax.clear()
        draw(ax, k)

    anim = FuncAnimation(fig, update, frames=range(frames), interval=1000 * dt)
    tmp = f"{os.path.splitext(path)[0]}.tmp-{os.getpid()}.gif"
    try:
        anim.save(tmp, writer=PillowWriter(fps=max(1, int(round(1.0 / dt)))))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def plot_lq_check(args):
    check_output(args.out, FIGURE_EXTENSIONS)
    d = load(args.data)
    pot, nash = d["potential"], d["nash"]
    mean_p, std_p = np.array(pot["mean_states"]), np.array(pot["std_states"])
    mean_n, std_n = np.array(nash["mean_states"]), np.array(nash["std_states"])
    n, steps = mean_p.shape
    k = np.arange(steps)
    dims = d.get("state_dims", [n])
    names = d.get("agents", ["agent"])
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.2), sharex=True, squeeze=False)
    row = 0
    for a, nd in enumerate(dims):
        for s in range(nd):
            ax = axes[0][row]
            ax.fill_between(k, mean_p[row] - std_p[row], mean_p[row] + std_p[row], color="C0", alpha=0.25,
                            label="potential ±1σ")
            ax.plot(k, mean_p[row], color="C0", lw=2.5, label="potential minimisation")
            ax.plot(k, mean_n[row], color="C3", lw=1.2, ls="--", label="exact open-loop Nash")
            ax.fill_between(k, mean_n[row] - std_n[row], mean_n[row] + std_n[row], facecolor="none",
                            edgecolor="C3", hatch="//", lw=0.0, alpha=0.5, label="Nash ±1σ")
            ax.set_title(f"{names[a] if a < len(names) else a}: $x_{s + 1}$")
            ax.set_xlabel("step k")
            ax.grid(alpha=0.3)
            row += 1
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{d.get('title', 'LQ game')}: potential minimisation vs. exact open-loop Nash")
    fig.tight_layout()
    save_atomically(fig, args.out, dpi=120)


def positive_dt(result):
    dt = result.get("dt", 0.1)
    if not isinstance(dt, (int, float)) or isinstance(dt, bool) or not np.isfinite(dt) or dt <= 0:
        fail(f"result: dt: expected a positive number, got {dt!r}")
    return float(dt)


def agent_arrays(result):
    agents = result.get("agents")
    if not isinstance(agents, list) or not agents:
        fail("result: agents: expected a non-empty list")
    out = []
    steps = None
    for i, a in enumerate(agents):
        if not isinstance(a, dict):
            fail(f"result: agents[{i}]: expected an object")
        if "states" not in a:
            fail(f"result: agents[{i}] has no states (the solve wrote no trajectory)")
        try:
            X = np.array(a["states"], dtype=float)
        except (TypeError, ValueError):
            fail(f"result: agents[{i}].states: expected rows of numbers of one length")
        if X.ndim != 2 or X.shape[0] < 1 or X.shape[1] < 1:
            fail(f"result: agents[{i}].states: expected a non-empty list of rows")
        if not np.isfinite(X).all():
            fail(f"result: agents[{i}].states: contains non-finite numbers")
        if steps is not None and len(X) != steps:
            fail(f"result: agents[{i}].states has {len(X)} rows, agents[0] has {steps}")
        steps = len(X)
        pos = a.get("position_indices") or [0, 1]
        if (not isinstance(pos, list) or not all(isinstance(p, int) and not isinstance(p, bool) for p in pos)
                or min(pos) < 0 or max(pos[:2]) >= X.shape[1]):
            fail(f"result: agents[{i}].position_indices: expected state indices below {X.shape[1]}, got {pos!r}")
        P = X[:, pos[:2]] if len(pos) >= 2 else np.stack([X[:, pos[0]], np.zeros(len(X))], 1)
        goal = a.get("goal")
        if goal is None:
            G = None
        else:
            try:
                g = np.array(goal, dtype=float)
            except (TypeError, ValueError):
                fail(f"result: agents[{i}].goal: expected a list of numbers")
            if g.ndim != 1 or len(g) <= max(pos[:2]) or not np.isfinite(g).all():
                fail(f"result: agents[{i}].goal: expected {X.shape[1]} finite numbers")
            G = g[pos[:2]] if len(pos) >= 2 else np.array([g[pos[0]], 0.0])
        lanes = []
        for lane in a.get("lanes", []) or []:
            try:
                L = np.array(lane, dtype=float)
            except (TypeError, ValueError):
                fail(f"result: agents[{i}].lanes: expected lists of [x, y] points")
            if L.ndim != 2 or L.shape[1] != 2 or not np.isfinite(L).all():
                fail(f"result: agents[{i}].lanes: expected lists of [x, y] points")
            lanes.append(L)
        r = a.get("radius")  # a drawn radius of its own (receding-horizon runs: people's cylinders)
        if r is not None and (not isinstance(r, (int, float)) or isinstance(r, bool) or not np.isfinite(r) or r < 0):
            fail(f"result: agents[{i}].radius: expected a number >= 0, got {r!r}")
        out.append((str(a.get("name", f"agent{i}")), P, G, lanes, r))
    rods = result.get("rods", [])
    if not isinstance(rods, list) or not all(
            isinstance(r, list) and len(r) == 2 and all(isinstance(x, int) and 0 <= x < len(out) for x in r)
            for r in rods):
        fail(f"result: rods: expected pairs of agent indices below {len(out)}")
    return out


def draw_frame(ax, result, agents, k, radius, show_history=True, proximity=0.0):
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    plans = result.get("step_log") if isinstance(result.get("step_log"), list) else None
    for i, (name, P, G, lanes, own_radius) in enumerate(agents):
        c = colors[i % len(colors)]
        for L in lanes:
            ax.plot(L[:, 0], L[:, 1], color=c, lw=6, alpha=0.12, solid_capstyle="butt")
        if G is not None:
            ax.plot([P[0, 0], G[0]], [P[0, 1], G[1]], ls="--", color=c, lw=0.8, alpha=0.6)
        if show_history:
            ax.plot(P[: k + 1, 0], P[: k + 1, 1], color=c, lw=1.8)
        ax.plot(P[0, 0], P[0, 1], "o", color=c, ms=6, mfc="white")
        if G is not None:
            ax.plot(G[0], G[1], "*", color=c, ms=11)
        ax.plot(P[k, 0], P[k, 1], "o", color=c, ms=5)
        if plans is not None and k < len(plans):  # the plan made at step k, over the horizon
            plan = np.array(plans[k].get("plan", [])[i], dtype=float) if i < len(plans[k].get("plan", [])) else None
            if plan is not None and plan.ndim == 2 and plan.shape[1] >= 2:
                ax.plot(plan[:, 0], plan[:, 1], ":", color=c, lw=1.5)
        if own_radius is not None:
            if own_radius > 0:
                ax.add_patch(Circle((P[k, 0], P[k, 1]), own_radius, color=c, alpha=0.25))
        elif radius > 0:
            ax.add_patch(Circle((P[k, 0], P[k, 1]), radius / 2, color=c, alpha=0.25))
        elif proximity > 0:  # no hard constraint: the proximity cost acts inside d_m
            ax.add_patch(Circle((P[k, 0], P[k, 1]), proximity / 2, fill=False, ls=":", color=c, alpha=0.7))
    for a, b in result.get("rods", []):  # agents joined by a distance equality
        ax.plot([agents[a][1][k, 0], agents[b][1][k, 0]], [agents[a][1][k, 1], agents[b][1][k, 1]],
                color="black", lw=2.5, solid_capstyle="round")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_title(f"t = {k * positive_dt(result):.2f} s")


def plot_trajectories(args):
    check_output(args.out, FIGURE_EXTENSIONS)
    if args.gif:
        check_output(args.gif, (".gif",))
    result = load(args.result)
    if not isinstance(result, dict):
        fail(f"{args.result}: expected a JSON object (a gameplan result file)")
    if result.get("kind") == "equilibria":  # gameplan equilibria --out: one panel each
        if args.gif:
            fail(f"{args.result} holds several equilibria: --gif animates one result file")
        return plot_equilibria(args)
    agents = agent_arrays(result)
    dt = positive_dt(result)
    steps = len(agents[0][1])
    radius = float(result.get("collision_distance") or 0.0)
    proximity = float(result.get("proximity_distance") or 0.0)
    if not (np.isfinite(radius) and np.isfinite(proximity) and radius >= 0 and proximity >= 0):
        fail("result: collision_distance and proximity_distance must be non-negative numbers")
    n = max(1, min(args.snapshots, steps))
    frames = sorted(set(int(round(x)) for x in np.linspace(0, steps - 1, n)))
    allp = np.concatenate([P if G is None else np.vstack([P, G[None, :]]) for _, P, G, _, _ in agents])
    margin = 0.5 + max(radius, proximity) / 2
    lo, hi = allp.min(0) - margin, allp.max(0) + margin
    fig, axes = plt.subplots(1, len(frames), figsize=(3.6 * len(frames), 3.8), squeeze=False)
    for ax, k in zip(axes[0], frames):
        draw_frame(ax, result, agents, k, radius, proximity=proximity)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    handles = [plt.Line2D([], [], color=plt.rcParams["axes.prop_cycle"].by_key()["color"][i % 10], lw=2,
                          label=name) for i, (name, _, _, _, _) in enumerate(agents)]
    axes[0][-1].legend(handles=handles, fontsize=7, loc="best")
    cert = result.get("certificate") or {}
    status = result.get("status", "?")
    if result.get("kind") == "mpc":
        tag = (f"min clearance {result.get('min_clearance', float('nan')):.2f} m, "
               f"solve median {((result.get('step_time_ms') or {}).get('median') or float('nan')):.2f} ms "
               f"({result.get('backend', '?')}); dotted: the step's plan")
        radius_note = ""
    else:
        tag = "certified equilibrium" if cert.get("certified") else "NOT certified"
        radius_note = f"; safety radius drawn as d_c/2 = {radius / 2:.2f} m" if radius > 0 else ""
    fig.suptitle(f"{result.get('name', '')} — {status}, {tag}" + radius_note
                 + (f"; dotted: d_m/2 = {proximity / 2:.2f} m" if radius <= 0 < proximity else ""))
    fig.tight_layout()
    save_atomically(fig, args.out, dpi=110)
    if args.gif:
        def frame(ax, k):
            draw_frame(ax, result, agents, k, radius, proximity=proximity)
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])

        save_gif(args.gif, frame, steps, dt, (5, 5))


def plot_equilibria(args):
    """One panel per equilibrium of `gameplan equilibria --out`, lowest potential first."""
    check_output(args.out, FIGURE_EXTENSIONS)
    doc = load(args.result)
    if not isinstance(doc, dict) or not isinstance(doc.get("equilibria"), list):
        fail(f"{args.result}: expected the JSON of gameplan equilibria --out (an equilibria list)")
    eqs = doc["equilibria"]
    if not eqs:
        fail(f"{args.result}: no equilibrium to draw (none was found)")
    panels = []
    for e, eq in enumerate(eqs):
        if not isinstance(eq, dict) or not isinstance(eq.get("result"), dict):
            fail(f"{args.result}: equilibria[{e}] has no result (written with --json only?)")
        panels.append((eq, agent_arrays(eq["result"])))
    allp = np.concatenate([P if G is None else np.vstack([P, G[None, :]])
                           for _, agents in panels for _, P, G, _, _ in agents])
    first = panels[0][0]["result"]
    radius = float(first.get("collision_distance") or 0.0)
    proximity = float(first.get("proximity_distance") or 0.0)
    margin = 0.5 + max(radius, proximity) / 2
    lo, hi = allp.min(0) - margin, allp.max(0) + margin
    cols = min(4, len(panels))
    rows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols, 4.0 * rows), squeeze=False)
    for n, (eq, agents) in enumerate(panels):
        ax = axes[n // cols][n % cols]
        draw_frame(ax, eq["result"], agents, len(agents[0][1]) - 1, radius, proximity=proximity)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        pot = eq.get("potential")
        ax.set_title(f"#{eq.get('rank', n + 1)}: potential {pot:.6g}" if isinstance(pot, (int, float)) else
                     f"#{eq.get('rank', n + 1)}", fontsize=9)
    for n in range(len(panels), rows * cols):
        axes[n // cols][n % cols].axis("off")
    handles = [plt.Line2D([], [], color=plt.rcParams["axes.prop_cycle"].by_key()["color"][i % 10], lw=2,
                          label=name) for i, (name, _, _, _, _) in enumerate(panels[0][1])]
    axes[0][cols - 1].legend(handles=handles, fontsize=7, loc="best")
    fig.suptitle(f"{len(panels)} certified equilibria of {doc.get('name', '?')} "
                 f"({doc.get('solved', '?')} starts solved)", fontsize=10)
    fig.tight_layout()
    save_atomically(fig, args.out, dpi=150)


def plot_bench(args):
    """Histogram of the solve times per solver (log-spaced bins), like the paper's comparison."""
    check_output(args.out, FIGURE_EXTENSIONS)
    report = load(args.report)
    runs = report["runs"]
    if not isinstance(runs, list) or not runs:
        fail(f"{args.report}: no runs to plot")
    series = {}
    for r in runs:
        t = float(r["solve_ms"])
        if not np.isfinite(t) or t <= 0:
            fail(f"{args.report}: a run has solve_ms {r['solve_ms']!r}")
        name = r["solver"] + (" (warm)" if r["warm"] else "")
        series.setdefault(name, []).append(t)
    summaries = {s["name"]: s for s in report["solvers"]}
    everything = [t for ts in series.values() for t in ts]
    lo, hi = min(everything), max(everything)
    bins = np.logspace(np.log10(lo * 0.9), np.log10(hi * 1.1), 40)
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, ts in series.items():
        s = summaries.get(name, {})
        label = f"{name}: {s.get('mean_ms', np.mean(ts)):.1f} +- {s.get('std_ms', np.std(ts)):.1f} ms"
        if s:
            label += f" ({s['converged']}/{s['samples']} converged, {s['certified']} certified)"
        ax.hist(ts, bins=bins, alpha=0.6, label=label)
    ax.set_xscale("log")
    ax.set_xlabel("solve time (ms, log scale)")
    ax.set_ylabel("random starts")
    ax.set_title(f"{report['samples']} random starts of {os.path.basename(report['scenario'])}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_atomically(fig, args.out, dpi=150)


def plot_prediction(args):
    """One window of recorded pedestrians: observed paths, the equilibrium's prediction, constant
    velocity and the truth (gameplan predict --plot)."""
    check_output(args.out, FIGURE_EXTENSIONS)
    doc = load(args.data)
    fig, ax = plt.subplots(figsize=(6, 6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, obs in enumerate(doc["observed"]):
        c = colors[i % len(colors)]
        o = np.array(obs, dtype=float)
        last = o[-1]
        ax.plot(o[:, 0], o[:, 1], "-", color=c, lw=2, alpha=0.9)
        for key, style, width in (("truth", ":", 1.5), ("predicted", "-", 1.2), ("constant_velocity", "--", 0.8)):
            q = np.vstack([last, np.array(doc[key][i], dtype=float)])
            ax.plot(q[:, 0], q[:, 1], style, color=c, lw=width, alpha=0.8)
        ax.plot(*last, "o", color=c, ms=4)
    handles = [plt.Line2D([], [], color="k", lw=2, label="observed (3.2 s)"),
               plt.Line2D([], [], color="k", ls=":", lw=1.5, label="true future"),
               plt.Line2D([], [], color="k", lw=1.2, label="equilibrium prediction"),
               plt.Line2D([], [], color="k", ls="--", lw=0.8, label="constant velocity")]
    ax.legend(handles=handles, fontsize=8, loc="best")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{os.path.basename(doc.get('scene', ''))}: {len(doc['observed'])} pedestrians", fontsize=10)
    fig.tight_layout()
    save_atomically(fig, args.out, dpi=150)


def plot_replay(args):
    """A robot among recorded people (gameplan mpc --episodes --plot/--gif): the robot's path,
    the people, and in the GIF at every step the robot's plan and the people's predictions."""
    check_output(args.out, FIGURE_EXTENSIONS)
    doc = load(args.data)
    frames = doc["frames"]
    if not frames:
        fail("the episode has no steps to draw")
    path = np.array(doc["path"], dtype=float)
    everyone = [np.array(f["people"], dtype=float).reshape(-1, 2) for f in frames]
    pts = np.vstack([path] + [p for p in everyone if len(p)] + [np.array([doc["start"], doc["goal"]], dtype=float)])
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    rr, pr = float(doc["robot_radius"]), float(doc["person_radius"])
    outcome = "success" if doc["success"] else f"{doc['collisions']} collision step(s)"
    title = f"{doc.get('name', '')}: frame {doc['start_frame']}, {outcome}"

    def draw(ax, k, snapshot):
        f = frames[k]
        ax.plot(path[:, 0], path[:, 1], "-", color="C0", lw=1, alpha=0.4 if not snapshot else 0.8)
        ax.plot(path[: k + 1, 0], path[: k + 1, 1], "-", color="C0", lw=2)
        ax.plot(*doc["start"], "o", color="C0", ms=5)
        ax.plot(*doc["goal"], "*", color="C0", ms=12)
        for p in everyone[k]:
            ax.add_patch(plt.Circle(p, pr, color="C3", alpha=0.35))
        for q in f["predicted"]:
            q = np.array(q, dtype=float)
            ax.plot(q[:, 0], q[:, 1], ":", color="C3", lw=1)
        plan = np.array(f["plan"], dtype=float)
        ax.plot(plan[:, 0], plan[:, 1], "--", color="C2", lw=1.5)
        for r in f["robots"]:
            ax.add_patch(plt.Circle(r, rr, color="C0", alpha=0.6))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"t = {f['t']:.1f} s", fontsize=9)

    shots = sorted(set([0, len(frames) // 3, 2 * len(frames) // 3, len(frames) - 1]))
    fig, axes = plt.subplots(1, len(shots), figsize=(4 * len(shots), 4.2))
    for ax, k in zip(np.atleast_1d(axes), shots):
        draw(ax, k, True)
    handles = [plt.Line2D([], [], color="C0", lw=2, label="robot"),
               plt.Line2D([], [], color="C2", ls="--", lw=1.5, label="its plan"),
               plt.Line2D([], [], color="C3", marker="o", ls="", alpha=0.5, label="recorded people"),
               plt.Line2D([], [], color="C3", ls=":", lw=1, label="their predictions")]
    np.atleast_1d(axes)[-1].legend(handles=handles, fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_atomically(fig, args.out, dpi=110)
    if args.gif:
        def frame(ax, k):
            draw(ax, k, False)
            ax.set_title(f"{title}\nt = {frames[k]['t']:.1f} s", fontsize=9)

        save_gif(args.gif, frame, len(frames), float(doc["dt"]), (6, 6))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("lq-check")
    a.add_argument("data")
    a.add_argument("-o", "--out", required=True)
    t = sub.add_parser("trajectories")
    t.add_argument("result")
    t.add_argument("-o", "--out", required=True)
    t.add_argument("--gif")
    t.add_argument("--snapshots", type=int, default=4)
    e = sub.add_parser("equilibria")
    e.add_argument("result")
    e.add_argument("-o", "--out", required=True)
    b = sub.add_parser("bench")
    b.add_argument("report")
    b.add_argument("-o", "--out", required=True)
    w = sub.add_parser("prediction")
    w.add_argument("data")
    w.add_argument("-o", "--out", required=True)
    r = sub.add_parser("replay")
    r.add_argument("data")
    r.add_argument("-o", "--out", required=True)
    r.add_argument("--gif")
    args = p.parse_args()
    try:
        if args.cmd == "lq-check":
            plot_lq_check(args)
        elif args.cmd == "bench":
            plot_bench(args)
        elif args.cmd == "equilibria":
            plot_equilibria(args)
        elif args.cmd == "prediction":
            plot_prediction(args)
        elif args.cmd == "replay":
            plot_replay(args)
        else:
            plot_trajectories(args)
    except (KeyError, ValueError, TypeError, IndexError, AttributeError) as e:
        fail(f"malformed input: {type(e).__name__}: {e}")
    except OSError as e:
        fail(f"cannot write the figure: {e}")


if __name__ == "__main__":
    main()

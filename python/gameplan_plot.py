#!/usr/bin/python3
"""Figures for gameplan results (run with Debian's /usr/bin/python3 and python3-matplotlib).

  gameplan_plot.py lq-check DATA.json -o FIG.png
  gameplan_plot.py trajectories RESULT.json -o FIG.png [--gif ANIM.gif] [--snapshots N]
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


def save_atomically(fig, path, **kw):
    """Write the whole figure or nothing."""
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        fail(f"cannot write {path}: the folder {folder} does not exist")
    root, ext = os.path.splitext(path)
    tmp = f"{root}.tmp-{os.getpid()}{ext}"
    try:
        fig.savefig(tmp, **kw)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def plot_lq_check(args):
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


def agent_arrays(result):
    agents = result.get("agents")
    if not isinstance(agents, list) or not agents:
        fail("result: agents: expected a non-empty list")
    out = []
    for i, a in enumerate(agents):
        if "states" not in a:
            fail(f"result: agents[{i}] has no states (the solve wrote no trajectory)")
        X = np.array(a["states"], dtype=float)
        pos = a.get("position_indices") or [0, 1]
        if X.ndim != 2 or X.shape[1] <= max(pos[:2]):
            fail(f"result: agents[{i}].states has no planar position")
        P = X[:, pos[:2]] if len(pos) >= 2 else np.stack([X[:, pos[0]], np.zeros(len(X))], 1)
        goal = a.get("goal")
        G = np.array(goal, dtype=float)[pos[:2]] if goal is not None else P[-1]
        out.append((a.get("name", f"agent{i}"), P, G))
    return out


def draw_frame(ax, result, agents, k, radius, show_history=True, proximity=0.0):
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, P, G) in enumerate(agents):
        c = colors[i % len(colors)]
        ax.plot([P[0, 0], G[0]], [P[0, 1], G[1]], ls="--", color=c, lw=0.8, alpha=0.6)
        if show_history:
            ax.plot(P[: k + 1, 0], P[: k + 1, 1], color=c, lw=1.8)
        ax.plot(P[0, 0], P[0, 1], "o", color=c, ms=6, mfc="white")
        ax.plot(G[0], G[1], "*", color=c, ms=11)
        ax.plot(P[k, 0], P[k, 1], "o", color=c, ms=5)
        if radius > 0:
            ax.add_patch(Circle((P[k, 0], P[k, 1]), radius / 2, color=c, alpha=0.25))
        elif proximity > 0:  # no hard constraint: the proximity cost acts inside d_m
            ax.add_patch(Circle((P[k, 0], P[k, 1]), proximity / 2, fill=False, ls=":", color=c, alpha=0.7))
    for a, b in result.get("rods", []):  # agents joined by a distance equality
        ax.plot([agents[a][1][k, 0], agents[b][1][k, 0]], [agents[a][1][k, 1], agents[b][1][k, 1]],
                color="black", lw=2.5, solid_capstyle="round")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_title(f"t = {k * result.get('dt', 1.0):.2f} s")


def plot_trajectories(args):
    result = load(args.result)
    agents = agent_arrays(result)
    steps = len(agents[0][1])
    radius = float(result.get("collision_distance") or 0.0)
    proximity = float(result.get("proximity_distance") or 0.0)
    n = max(1, min(args.snapshots, steps))
    frames = sorted(set(int(round(x)) for x in np.linspace(0, steps - 1, n)))
    allp = np.concatenate([np.vstack([P, G[None, :]]) for _, P, G in agents])
    margin = 0.5 + max(radius, proximity) / 2
    lo, hi = allp.min(0) - margin, allp.max(0) + margin
    fig, axes = plt.subplots(1, len(frames), figsize=(3.6 * len(frames), 3.8), squeeze=False)
    for ax, k in zip(axes[0], frames):
        draw_frame(ax, result, agents, k, radius, proximity=proximity)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    handles = [plt.Line2D([], [], color=plt.rcParams["axes.prop_cycle"].by_key()["color"][i % 10], lw=2,
                          label=name) for i, (name, _, _) in enumerate(agents)]
    axes[0][-1].legend(handles=handles, fontsize=7, loc="best")
    cert = result.get("certificate") or {}
    status = result.get("status", "?")
    tag = "certified equilibrium" if cert.get("certified") else "NOT certified"
    fig.suptitle(f"{result.get('name', '')} — {status}, {tag}"
                 + (f"; safety radius drawn as d_c/2 = {radius / 2:.2f} m" if radius > 0 else "")
                 + (f"; dotted: d_m/2 = {proximity / 2:.2f} m" if radius <= 0 < proximity else ""))
    fig.tight_layout()
    save_atomically(fig, args.out, dpi=110)
    if args.gif:
        from matplotlib.animation import FuncAnimation, PillowWriter

        fig2, ax2 = plt.subplots(figsize=(5, 5))

        def update(k):
            ax2.clear()
            draw_frame(ax2, result, agents, k, radius, proximity=proximity)
            ax2.set_xlim(lo[0], hi[0])
            ax2.set_ylim(lo[1], hi[1])

        anim = FuncAnimation(fig2, update, frames=range(steps), interval=1000 * result.get("dt", 0.1))
        folder = os.path.dirname(os.path.abspath(args.gif))
        if not os.path.isdir(folder):
            fail(f"cannot write {args.gif}: the folder {folder} does not exist")
        tmp = f"{os.path.splitext(args.gif)[0]}.tmp-{os.getpid()}.gif"
        try:
            anim.save(tmp, writer=PillowWriter(fps=max(1, int(round(1.0 / result.get("dt", 0.1))))))
            os.replace(tmp, args.gif)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)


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
    args = p.parse_args()
    try:
        if args.cmd == "lq-check":
            plot_lq_check(args)
        else:
            plot_trajectories(args)
    except (KeyError, ValueError, TypeError) as e:
        fail(f"malformed input: {e}")


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""People from data: fit gameplan's pedestrian game to three recorded scenes (ETH / UCY), then
predict the fourth, each pedestrian from 3.2 s observed to 4.8 s ahead, and score the
equilibrium's predictions against constant velocity and social force; a figure of the most
interacting window (observed, predicted and true paths).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/fit_pedestrians.py [--test students003]
        [--max-windows 150] [--stride 1] [--figure fit_pedestrians.png] [--model-out fitted.yaml]

The tracks are the project's copy in data/eth_ucy (see its README for their provenance).
"""
import argparse
import os
import sys

import numpy as np

import gameplan

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "data", "eth_ucy")
SCENES = ["biwi_hotel", "crowds_zara01", "crowds_zara02", "students003"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--test", default="students003", choices=SCENES, help="the scene predicted (the others fit)")
    ap.add_argument("--max-windows", type=int, default=150, help="windows the fit uses")
    ap.add_argument("--max-iterations", type=int, default=50)
    ap.add_argument("--stride", type=int, default=1, help="predict every K-th window")
    ap.add_argument("--figure", default="fit_pedestrians.png")
    ap.add_argument("--model-out", help="write the fitted model (YAML, gameplan predict --model reads it)")
    a = ap.parse_args()

    train = [os.path.join(DATA, s + ".txt") for s in SCENES if s != a.test]
    print(f"fitting the pedestrian model on {', '.join(os.path.basename(t) for t in train)} ...", file=sys.stderr)
    fit = gameplan.fit_pedestrians(train, max_windows=a.max_windows, max_iterations=a.max_iterations)
    print(fit)
    if a.model_out:
        fit.save(a.model_out)

    test = os.path.join(DATA, a.test + ".txt")
    print(f"predicting {a.test} ...", file=sys.stderr)
    r = gameplan.predict_pedestrians(test, model=fit, stride=a.stride)
    rows = [("equilibrium (fitted)", r["equilibrium"], r["interacting"]),
            ("constant velocity", r["constant_velocity"]["all"], r["constant_velocity"]["interacting"]),
            ("social force", r["social_force"]["all"], r["social_force"]["interacting"])]
    print(f"{a.test}: {r['equilibrium']['windows']} windows, {r['equilibrium']['pedestrians']} pedestrians scored "
          f"({r['interacting']['windows']} interacting windows)")
    print(f"  {'':<22}{'ADE':>8}{'FDE':>8}{'ADE int.':>10}{'FDE int.':>10}")
    for name, s, i in rows:
        print(f"  {name:<22}{s['ade']:>8.3f}{s['fde']:>8.3f}{i['ade']:>10.3f}{i['fde']:>10.3f}")
    ms = np.array(r["window_ms"])
    print(f"  time per window: median {np.median(ms):.1f} ms, max {ms.max():.1f} ms; {r['failed']} window(s) failed")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ex = r["example"]
    fig, ax = plt.subplots(figsize=(6, 6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, obs in enumerate(ex["observed"]):
        c = colors[i % len(colors)]
        o = np.asarray(obs)
        ax.plot(o[0], o[1], "-", color=c, lw=2)
        for key, style in (("truth", ":"), ("predicted", "-"), ("constant_velocity", "--")):
            q = np.hstack([o[:, -1:], np.asarray(ex[key][i])])
            ax.plot(q[0], q[1], style, color=c, lw=1, alpha=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{a.test}: observed (thick), true (dotted), equilibrium (solid), constant velocity (dashed)",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(a.figure, dpi=130)
    print(f"figure: {a.figure}")


if __name__ == "__main__":
    main()

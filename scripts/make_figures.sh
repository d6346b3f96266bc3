#!/bin/bash
# The documentation's figures (docs/figures/*.png), each from the command its page shows.
# Run from the project's folder after `bash scripts/setup.sh run`:
#     bash scripts/make_figures.sh
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/figures
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$out"
echo "the crossing's equilibrium (README, guide)"
build/gameplan solve examples/four_unicycles.yaml --out "$work/crossing.json" > /dev/null
build/gameplan plot "$work/crossing.json" -o "$out/crossing.png" > /dev/null
echo "200 random starts of the crossing, every solver (benchmarks.md)"
build/gameplan bench examples/four_unicycles.yaml --samples 200 --solvers potential,mcp,algames-tight \
    --plot "$out/bench_four_unicycles.png" > /dev/null
echo "the quadrotors carrying a rod among two people (guide, benchmarks.md)"
build/gameplan mpc examples/quadrotors_rod_humans.yaml --plot "$out/mpc_quadrotors_rod_humans.png" > /dev/null
echo "random crowds: the solve time against N (benchmarks.md)"
/usr/bin/python3 scripts/crowd_study.py --agents 8 16 32 64 --seeds 3 --plot "$out/crowd_scaling.png" > /dev/null 2>&1
echo "a robot among the recorded people of Hotel (guide, benchmarks.md)"
build/gameplan mpc examples/replay/hotel.yaml --episodes 1 --seed 1 --plot "$out/replay_hotel.png" > /dev/null || [ -s "$out/replay_hotel.png" ]  # exit 1: an episode that collided, drawn all the same
echo "recorded pedestrians predicted (people.md)"
build/gameplan predict data/eth_ucy/biwi_hotel.txt --stride 10 --plot "$out/prediction_hotel.png" > /dev/null
echo "written: $(ls "$out" | tr '\n' ' ')"

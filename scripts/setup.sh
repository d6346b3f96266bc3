#!/usr/bin/env bash
# gameplan set-up: installs what is missing (Debian 12 packages), builds a release build, then
#   run  - runs the main job on the default examples, or
#   test - runs the whole test suite.
# Usage: bash scripts/setup.sh run|test
set -euo pipefail
mode="${1:-run}"
case "$mode" in run|test) ;; *) echo "usage: bash scripts/setup.sh run|test" >&2; exit 2 ;; esac
cd "$(dirname "$0")/.."

packages=(g++ cmake make pkg-config libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev
          libfmt-dev libgtest-dev libgmock-dev libbenchmark-dev python3 python3-matplotlib python3-numpy
          python3-pil)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

jobs="$(nproc 2>/dev/null || echo 2)"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j "$jobs"

if [ "$mode" = run ]; then
  ./build/gameplan lq-check --plot build/lq_check.png
  ./build/gameplan solve examples/four_unicycles.yaml --out build/four_unicycles.json --plot build/four_unicycles.png
else
  ctest --test-dir build --output-on-failure -j "$jobs"
fi

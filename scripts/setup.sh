#!/usr/bin/env bash
# gameplan set-up: installs what is missing (Debian 12 packages), then
#   run      - builds a release build and runs the main job on the default examples,
#   test     - builds a release build and runs the whole test suite,
#   sanitize - builds with AddressSanitizer + UndefinedBehaviorSanitizer (build-sanitize/) and
#              runs the whole test suite there, the find_package consumer built the same way,
#   fuzz     - builds the libFuzzer targets with clang (build-fuzz/) and runs each for
#              FUZZ_SECONDS (default 60) on a corpus seeded from examples/.
# Usage: bash scripts/setup.sh run|test|sanitize|fuzz
set -euo pipefail
mode="${1:-run}"
case "$mode" in run|test|sanitize|fuzz) ;;
  *) echo "usage: bash scripts/setup.sh run|test|sanitize|fuzz" >&2; exit 2 ;; esac
cd "$(dirname "$0")/.."

packages=(g++ cmake make pkg-config libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev
          libfmt-dev libgtest-dev libgmock-dev libbenchmark-dev python3 python3-matplotlib python3-numpy
          python3-pil libopenmpi-dev openmpi-bin coinor-libipopt-dev libsuitesparse-dev libmetis-dev
          liblapack-dev libblas-dev libgfortran-12-dev  # these three: IPOPT's pkg-config link line
          libopenblas0-serial                           # the BLAS of CHOLMOD's supernodal factor (crowds)
          pybind11-dev python3-dev python3-pytest       # the Python module and its tests
          python3-torch)                                # gameplan.torch (optional at run time)
[ "$mode" = fuzz ] && packages+=(clang libclang-rt-14-dev)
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

if [ "$mode" = sanitize ]; then
  # -O1 keeps the instrumented build quick; no benchmarks; errors abort (no recovery).
  flags="-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all"
  # (MPI off: OpenMPI's own allocations would read as leaks; Python off: an instrumented module
  # needs an instrumented interpreter)
  cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=None -DGAMEPLAN_BUILD_BENCHMARKS=OFF -DGAMEPLAN_WITH_MPI=OFF \
    -DGAMEPLAN_BUILD_PYTHON=OFF \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined"
  cmake --build build-sanitize -j "$jobs"
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  ctest --test-dir build-sanitize --output-on-failure -j "$jobs"
  exit 0
fi
if [ "$mode" = fuzz ]; then
  exec bash scripts/fuzz.sh "${FUZZ_SECONDS:-60}"
fi

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j "$jobs"
echo "the Python module: export PYTHONPATH=$PWD/build/python  (then /usr/bin/python3 -c 'import gameplan')"

if [ "$mode" = run ]; then
  ./build/gameplan lq-check --plot build/lq_check.png
  ./build/gameplan solve examples/four_unicycles.yaml --out build/four_unicycles.json --plot build/four_unicycles.png
else
  ctest --test-dir build --output-on-failure -j "$jobs"
fi

#!/usr/bin/env bash
# Builds the libFuzzer targets with clang + ASan + UBSan (build-fuzz/) and runs each one for a
# fixed time on a corpus seeded from examples/ (scenario files, and result files solved from
# them). Crashes are saved in build-fuzz/findings/ and fail the run.
# Usage: bash scripts/fuzz.sh [seconds per target, default 60]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
jobs="$(nproc 2>/dev/null || echo 2)"
flags="-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fsanitize=fuzzer-no-link -fno-sanitize-recover=all"
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_COMPILER=clang++ \
  -DGAMEPLAN_BUILD_TESTS=OFF -DGAMEPLAN_BUILD_BENCHMARKS=OFF -DGAMEPLAN_BUILD_PYTHON=OFF -DGAMEPLAN_BUILD_FUZZERS=ON \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined"
cmake --build build-fuzz -j "$jobs"

corpus=build-fuzz/corpus
mkdir -p "$corpus/scenario" "$corpus/result" build-fuzz/findings
cp examples/*.yaml tests/data/*.yaml "$corpus/scenario/"
./build-fuzz/gameplan solve examples/three_unicycles.yaml --no-certify --out "$corpus/result/three.json" >/dev/null
export ASAN_OPTIONS="detect_leaks=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
status=0
for target in fuzz_scenario fuzz_result; do
  dir="$corpus/${target#fuzz_}"
  echo "== $target for ${seconds}s (corpus $dir)"
  ./build-fuzz/fuzz/$target "$dir" -max_total_time="$seconds" -max_len=8192 -timeout=10 \
    -artifact_prefix=build-fuzz/findings/$target- -print_final_stats=1 2>&1 | tail -n 12 || status=1
done
if [ "$status" -ne 0 ]; then
  echo "fuzzing found a problem: see build-fuzz/findings/" >&2
  exit 1
fi
echo "fuzzing: no crash, leak, hang or undefined behaviour in ${seconds}s per target"

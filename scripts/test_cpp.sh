#!/usr/bin/env bash
# Configure, build and run the C++ runtime tests (called by `make test-cpp`).
# The Python side first writes the test vectors that C++ must match bit for bit.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${IMPACT_CPP_BUILD:-$ROOT/runtime/build}"
PYTHON="${PYTHON:-python}"
command -v cmake >/dev/null || { echo "cmake is not installed: apt-get install cmake g++" >&2; exit 2; }
# clang++ is required, not optional (the sanitizer build and the fuzz run below): no skipping.
command -v clang++ >/dev/null || {
  echo "clang++ is not installed: make test builds the C++ runtime with sanitizers and runs its fuzzer with clang (apt-get install clang libclang-rt-14-dev)" >&2
  exit 2
}
GEN=()
if command -v ninja >/dev/null; then GEN=(-G Ninja); fi
if [ -f "$BUILD/CMakeCache.txt" ] && ! grep -q "CMAKE_GENERATOR:INTERNAL=${GEN[1]:-Unix Makefiles}" "$BUILD/CMakeCache.txt"; then
  GEN=()  # reuse the existing build folder's generator
fi
mkdir -p "$BUILD"
"$PYTHON" "$ROOT/runtime/tests/write_vectors.py" "$BUILD/vectors"
cmake -S "$ROOT/runtime" -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release -DIMPACT_PYTHON="$(command -v "$PYTHON")" >/dev/null
cmake --build "$BUILD" --parallel 2
(cd "$BUILD" && ctest --output-on-failure)
# The installable target: install into the build folder and build a downstream project against it.
cmake --install "$BUILD" --prefix "$BUILD/install" >/dev/null
cmake -S "$ROOT/runtime/tests/consumer" -B "$BUILD/consumer" "${GEN[@]}" -DCMAKE_PREFIX_PATH="$BUILD/install" >/dev/null
cmake --build "$BUILD/consumer" >/dev/null
"$BUILD/consumer/consumer" "$BUILD/vectors/mixed.imptab"
# The same consumer through pkg-config, and no compile flag forced on consumers by either route.
if grep -q "ffp-contract\|INTERFACE_COMPILE_OPTIONS" "$BUILD/install/lib/cmake/impact/impactTargets.cmake"; then
  echo "the installed CMake package forces compile options on consumers" >&2; exit 1
fi
PC_FLAGS="$(PKG_CONFIG_PATH="$BUILD/install/share/pkgconfig" pkg-config --cflags impact)"
case "$PC_FLAGS" in *-f*) echo "pkg-config impact forces a compile flag: $PC_FLAGS" >&2; exit 1;; esac
"${CXX:-c++}" -std=c++17 -O2 $PC_FLAGS "$ROOT/runtime/tests/consumer/main.cpp" -o "$BUILD/consumer/consumer_pc"
"$BUILD/consumer/consumer_pc" "$BUILD/vectors/mixed.imptab"

# Sanitizers (clang++): the same ctest suite built with AddressSanitizer and UndefinedBehaviorSanitizer in its
# own folder, then a libFuzzer run over Table::open_bytes and every lookup (runtime/fuzz/fuzz_table.cpp) for a
# bounded time. Any report fails the run.
ASAN_BUILD="${IMPACT_CPP_ASAN_BUILD:-$BUILD-asan}"
SAN_FLAGS="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
ASAN_GEN=()
if command -v ninja >/dev/null && ! [ -f "$ASAN_BUILD/CMakeCache.txt" ]; then ASAN_GEN=(-G Ninja); fi
cmake -S "$ROOT/runtime" -B "$ASAN_BUILD" "${ASAN_GEN[@]}" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_CXX_FLAGS="$SAN_FLAGS" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DIMPACT_BUILD_BENCH=OFF \
  -DIMPACT_TEST_VECTORS="$BUILD/vectors" -DIMPACT_PYTHON="$(command -v "$PYTHON")" >/dev/null
cmake --build "$ASAN_BUILD" --parallel 2
(cd "$ASAN_BUILD" && ctest --output-on-failure)

FUZZ="$ASAN_BUILD/fuzz"
mkdir -p "$FUZZ/corpus" "$FUZZ/artifacts"
clang++ -std=c++17 -g -O1 -ffp-contract=off -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
  -I"$ROOT/runtime/include" "$ROOT/runtime/fuzz/fuzz_table.cpp" -o "$FUZZ/fuzz_table"
SECONDS_FUZZ="${IMPACT_FUZZ_SECONDS:-60}"
# -malloc_limit_mb: a single allocation above 256 MB from an input of a few KB is a finding (counts are bounded).
if ! "$FUZZ/fuzz_table" -max_total_time="$SECONDS_FUZZ" -rss_limit_mb=2048 -malloc_limit_mb=256 -timeout=10 \
     -artifact_prefix="$FUZZ/artifacts/" -print_final_stats=1 "$FUZZ/corpus" "$ROOT/runtime/fuzz/corpus" \
     >"$FUZZ/log" 2>&1; then
  tail -60 "$FUZZ/log" >&2
  echo "fuzz_table found a defect; the input is in $FUZZ/artifacts (replay: $FUZZ/fuzz_table FILE)" >&2
  exit 1
fi
RUNS="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$FUZZ/log" | grep -o '[0-9]*$' || echo '?')"
echo "fuzz_table: $RUNS inputs in ${SECONDS_FUZZ} s under ASan/UBSan, 0 findings"

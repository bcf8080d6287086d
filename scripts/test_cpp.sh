#!/usr/bin/env bash
# Configure, build and run the C++ runtime tests (called by `make test-cpp`).
# The Python side first writes the test vectors that C++ must match bit for bit.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${IMPACT_CPP_BUILD:-$ROOT/runtime/build}"
PYTHON="${PYTHON:-python}"
command -v cmake >/dev/null || { echo "cmake is not installed: apt-get install cmake g++" >&2; exit 2; }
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

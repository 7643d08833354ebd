#!/usr/bin/env bash
# Builds grainflow (Release) and runs the whole test suite, then the same suite built with
# AddressSanitizer and UndefinedBehaviorSanitizer. Installs what it needs.
#   bash .ci/test.sh            both builds
#   bash .ci/test.sh --fast     Release only
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/deps.sh test
jobs=$(nproc)

echo "== Release build and tests"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DGRAINFLOW_WERROR=ON >/dev/null
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs"

if [ "${1:-}" != "--fast" ]; then
  echo "== AddressSanitizer + UndefinedBehaviorSanitizer build and tests"
  san="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all"
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGRAINFLOW_NATIVE=OFF \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_CXX_FLAGS="$san" \
    -DCMAKE_EXE_LINKER_FLAGS="$san" >/dev/null
  cmake --build build-asan -j"$jobs"
  ASAN_OPTIONS=detect_leaks=1 LSAN_OPTIONS="suppressions=$PWD/.ci/lsan.supp" \
    UBSAN_OPTIONS=print_stacktrace=1 GRAINFLOW_SANITIZED=1 \
    ctest --test-dir build-asan --output-on-failure -j"$jobs"
fi

#!/usr/bin/env bash
# Builds cls twice — optimised, and with AddressSanitizer + UndefinedBehaviorSanitizer —
# and runs the whole ctest suite on each. The README's test command.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$jobs"
(cd build && ctest --output-on-failure -j"$jobs")
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCLS_SANITIZE=ON
cmake --build build-asan -j"$jobs"
# detect_leaks stays on; fontconfig (under cairo) keeps its one-time configuration: suppressed
(cd build-asan && LSAN_OPTIONS=suppressions="$PWD/../tests/lsan.supp":print_suppressions=0 ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    CLS_TEST_SCALE=asan ctest --output-on-failure -j"$jobs")

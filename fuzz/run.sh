#!/usr/bin/env bash
# Builds the libFuzzer harnesses (clang, AddressSanitizer + UBSan, build-fuzz/) and runs each
# for SECONDS (default 60), one after the other; docs/FUZZING.md.
#   bash fuzz/run.sh [SECONDS] [HARNESS...]      (harnesses: tm25 ies ldt clsexr manifest calib scene)
# Each run starts from fuzz/seeds/NAME, the saved crash inputs and the real files of
# ../shared/corpus (read in place, never written); what it learns goes to
# build-fuzz/corpus/NAME, a crash, leak, timeout (10 s) or out-of-memory (2560 MB) input to
# build-fuzz/artifacts/. Prints one line per harness (runs, exec/s, coverage) and exits
# non-zero if any harness found anything.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
shift || true
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(tm25 ies ldt clsexr manifest calib scene)
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCLS_FUZZ=ON >/dev/null
cmake --build build-fuzz --target fuzzers -j"$(nproc 2>/dev/null || echo 2)"
corpus=$(cd .. && pwd)/shared/corpus
declare -A real=([tm25]=tm25 [ies]=ies [ldt]=ldt)
fail=0
summary=()
for n in "${names[@]}"; do
    work=build-fuzz/corpus/$n
    mkdir -p "$work" build-fuzz/artifacts
    dirs=("$work" fuzz/seeds/"$n")
    [ -d fuzz/crashes/"$n" ] && dirs+=(fuzz/crashes/"$n")
    [ "$n" = scene ] && dirs+=(examples)
    [ -n "${real[$n]:-}" ] && [ -d "$corpus/${real[$n]}" ] && dirs+=("$corpus/${real[$n]}")
    log=build-fuzz/fuzz_$n.log
    rc=0
    FUZZ_SCENE_LIGHT=$PWD/fuzz/seeds/clsexr/disk-2x2x2x2.cls.exr \
    UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
        build-fuzz/fuzz/fuzz_"$n" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2560 -print_final_stats=1 \
        -artifact_prefix=build-fuzz/artifacts/"$n"- "${dirs[@]}" >"$log" 2>&1 || rc=$?
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    eps=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
    ft=$(grep -o 'ft: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
    verdict=ok
    if [ "$rc" -ne 0 ]; then
        verdict="FOUND SOMETHING (exit $rc; see $log and build-fuzz/artifacts/)"
        fail=1
        grep -E "ERROR|SUMMARY|Test unit written" "$log" | head -5 || true
    fi
    summary+=("$(printf '%-9s %5ss  runs %-10s exec/s %-7s cov %-6s ft %-7s %s' "$n" "$secs" "${runs:-?}" "${eps:-?}" "${cov:-?}" "${ft:-?}" "$verdict")")
    echo "${summary[-1]}"
done
echo "fuzz summary:"
printf '  %s\n' "${summary[@]}"
exit $fail

#!/usr/bin/env bash
# Fault injection for the writers (issue 13). Every step of every output is made to fail in
# turn (CLS_FAULT=KIND:N, core/outfile.c): each write, the file's creation, its fsync, each
# rename, each temporary folder (a full disk's ENOSPC, EIO for a sync), and each allocation
# the output helpers make (ENOMEM). The command must exit 1 (3 when out of memory) with a
# message naming the cause, and the output folder must stay exactly as it was: the same
# names, sizes and contents (an older output of the same name included), and no temporary.
# A failed link (which names an unnamed file), or a failed allocation of the name it links
# under, is survived by copying into a named temporary: there the command must succeed, write
# its output and leave no temporary. A run with CLS_FAULT=count first
# says how many of each operation the command makes; the points are taken every one, or
# evenly spread over at most MAXPTS (CLS_TEST_SCALE=asan: fewer), the first and the last
# always included. Writers: the TM-25 file (a seekable stream), the canned source (OpenEXR
# tiles), a receiver image (EXR and PNG), a polar plot (cairo), a four-format export (one
# group of 20+ files), a measurement set (a folder of images and a manifest).
# usage: cli_faults.sh CLS CORPUS_DIR TMPDIR
set -u
cls="$1"; tmp="$3"
rm -rf "$tmp"; mkdir -p "$tmp/in" "$tmp/out"
fail=0
bad() { echo "FAILED: $*"; fail=1; }
maxpts=${CLS_FAULT_POINTS:-24}
[ "${CLS_TEST_SCALE:-}" = asan ] && maxpts=8

"$cls" synth rays disk -n 3000 -o "$tmp/in/d.tm25ray" > /dev/null || bad "synth rays"
"$cls" resample "$tmp/in/d.tm25ray" -o "$tmp/in/d.cls.exr" --res 4,4,8,8 > /dev/null 2>&1 || bad "resample"

# what the output folder holds: every entry's path, type, size and checksum
snapshot() { (cd "$tmp/out" && find . -printf '%p %y %s\n' | sort && find . -type f -exec md5sum {} + | sort); }

# the points to try among 1..n
points() {
    local n=$1
    if [ "$n" -le "$maxpts" ]; then seq 1 "$n"; return; fi
    for ((i = 0; i < maxpts; i++)); do echo $((1 + i * (n - 1) / (maxpts - 1))); done | uniq
}

total=0
# case NAME OLD COMMAND...: out/OLD is made beforehand as an older file (the output itself, or
# beside a folder output that must not exist)
case_() {
    local name=$1 old=$2
    shift 2
    rm -rf "$tmp/out"; mkdir -p "$tmp/out"
    echo "an older output" > "$tmp/out/$old"
    echo "unrelated" > "$tmp/out/keep.txt"
    local before counts
    before=$(snapshot)
    counts=$(CLS_FAULT=count "$@" 2>&1 >/dev/null | sed -n 's/^cls fault points: //p' | tail -1)
    [ -n "$counts" ] || { bad "$name: no fault-point counts (did it run?)"; return; }
    local tried=0 line="$name: $counts;"
    for kind in write create sync link rename mkdir alloc; do
        local n
        n=$(echo "$counts" | tr ' ' '\n' | grep -A1 -x "$kind" | tail -1)
        [ "${n:-0}" -gt 0 ] || continue
        for k in $(points "$n"); do
            rm -rf "$tmp/out"; mkdir -p "$tmp/out"
            echo "an older output" > "$tmp/out/$old"
            echo "unrelated" > "$tmp/out/keep.txt"
            CLS_FAULT="$kind:$k" timeout 120 "$@" > "$tmp/stdout" 2> "$tmp/err"; rc=$?
            tried=$((tried + 1))
            if [ $rc -eq 124 ]; then bad "$name, $kind $k of $n: still running after 120 s (a hang)"; continue; fi
            if [ "$kind" = link ] || { [ "$kind" = alloc ] && [ $rc -eq 0 ]; }; then
                # a file that cannot be linked (a sandbox without /proc's links), or whose
                # temporary name for the link cannot be allocated, is copied into a named
                # temporary instead: the output must appear whole all the same
                [ $rc -eq 0 ] || bad "$name, $kind $k of $n: exit $rc, expected 0 (the copy fallback): $(tail -2 "$tmp/err")"
                find "$tmp/out" -name '*.tmp' | grep -q . && bad "$name, $kind $k of $n: temporaries left"
                [ "$(snapshot)" != "$before" ] || bad "$name, $kind $k of $n: exit 0 but nothing written"
                continue
            fi
            if [ "$kind" = alloc ] && [ $rc -eq 3 ]; then rc=1; fi # out of memory: exit 3 (ARCHITECTURE.md §7)
            if [ $rc -ne 1 ]; then bad "$name, $kind $k of $n: exit $rc, expected 1: $(tail -2 "$tmp/err")"; continue; fi
            grep -q -E "No space left on device|Input/output error|out of memory|Cannot allocate memory" "$tmp/err" ||
                bad "$name, $kind $k of $n: the message does not say why: $(tail -2 "$tmp/err")"
            [ "$(snapshot)" = "$before" ] || bad "$name, $kind $k of $n: the folder changed: $(cd "$tmp/out" && ls -A | tr '\n' ' ')"
        done
    done
    rm -rf "$tmp/out"; mkdir -p "$tmp/out"
    "$@" > /dev/null 2> "$tmp/err" || bad "$name without a fault: $(tail -2 "$tmp/err")"
    echo "$line $tried failures injected: each exit 1 with the folder as it was (a failed link: the copy, exit 0)"
    total=$((total + tried))
}

o=$tmp/out
case_ "synth rays (TM-25)" r.tm25ray "$cls" synth rays parabolic -n 5000 -o "$o/r.tm25ray"
case_ "resample (.cls.exr)" m.cls.exr "$cls" resample "$tmp/in/d.tm25ray" -o "$o/m.cls.exr" --res 4,4,8,8
case_ "render (EXR image)" p.exr "$cls" render "$tmp/in/d.cls.exr" --plane z=0.2 --res 32 -o "$o/p.exr"
case_ "render (PNG)" p.png "$cls" render lamp:disk --plane z=0.2 --res 32 -o "$o/p.png"
case_ "plot polar (cairo)" polar.svg "$cls" plot polar "$tmp/in/d.cls.exr" -o "$o/polar.svg"
case_ "export ies+ldt+tm25+pbrt" e.ies "$cls" export "$tmp/in/d.cls.exr" --to ies,ldt,tm25,pbrt --rays 2000 \
    --pbrt-res 16 --pbrt-near-res 8 -o "$o/e"
case_ "synth camera (a set)" other-set.json "$cls" synth camera disk -o "$o/set" --cap-step 15 --sphere-step 40 \
    --survey-step 40 --target-poses 2 --exposures 3
echo "$total faults injected in all"
[ $total -gt 50 ] || bad "only $total faults injected"
exit $fail

#!/usr/bin/env bash
# A canned source cls writes is one cls reads (issue 13, finding 2): few rays on small grids
# (`cls resample d.tm25ray --res 4,4,4,4` of 1000 disk rays once wrote a NaN node that
# `cls info` then refused), with every estimator. Each output must read back (exit 0) and
# state a finite flux; a refusal by the writer would name the node instead of writing.
# usage: cli_small_grids.sh CLS CORPUS_DIR TMPDIR
set -u
cls="$1"; tmp="$3"
rm -rf "$tmp"; mkdir -p "$tmp"
fail=0
bad() { echo "FAILED: $*"; fail=1; }
for n in 1000 10000; do
    "$cls" synth rays disk -n $n -o "$tmp/d$n.tm25ray" --seed 7 > /dev/null || bad "synth $n"
    for res in 4,4,4,4 4,4,8,8; do
        for m in "" "--deposit nearest" "--method knn" "--method kde"; do
            out="$tmp/d$n-${res//,/_}${m// /}.cls.exr"
            # shellcheck disable=SC2086
            "$cls" resample "$tmp/d$n.tm25ray" -o "$out" --res $res $m > /dev/null 2> "$tmp/err"; rc=$?
            if [ $rc -ne 0 ]; then bad "resample $n rays --res $res $m: exit $rc: $(cat "$tmp/err")"; continue; fi
            "$cls" info --json "$out" > "$tmp/info.json" 2> "$tmp/err"; rc=$?
            [ $rc -eq 0 ] || bad "info of $n rays --res $res $m: exit $rc: $(cat "$tmp/err")"
            grep -q '"flux_lm":[0-9]' "$tmp/info.json" || bad "no finite flux for $n rays --res $res $m"
            echo "$n rays, --res $res ${m:-(default)}: written and read back"
        done
    done
done
if [ $fail -ne 0 ]; then echo "cli_small_grids: FAILED"; exit 1; fi
echo "cli_small_grids: every canned source written was read back"

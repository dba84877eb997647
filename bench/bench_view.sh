#!/bin/bash
# bench_view.sh CLS F.cls.exr [RES] [BASIS]: the figures of `cls view` (docs/VIEW.md, "Measured") — the
# page's size and the time to write it, then in headless Chromium (WebGL2 on SwiftShader unless
# a GPU is there) the load time and the time of one pass of RES x RES cells (default 256) with
# the uv basis BASIS (const, the default, or linear; docs/VIEW.md).
# Headless Chromium's own clock is virtual (--virtual-time-budget), so whole runs are timed from
# outside: a blank page; the page with 1 + 1 + 1 passes; with 1 + 9 + 1 passes. One pass = the
# difference of the last two / 8; load = the first page run - the blank run - 3 passes.
set -u
cls=$1 in=$2 res=${3:-256} basis=${4:-const}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
command -v chromium > /dev/null || { echo "bench_view: needs chromium (Debian's chromium package)"; exit 1; }
now() { date +%s%N; }
t0=$(now)
"$cls" view "$in" -o "$tmp/page.html" --quiet || exit 1
t1=$(now)
run() {
    timeout 600 chromium --headless --no-sandbox --user-data-dir="$tmp/profile" --use-angle=swiftshader \
        --enable-unsafe-swiftshader --window-size=1280,720 --virtual-time-budget=300000 --dump-dom "$1" 2> /dev/null |
        grep -o '<pre id="cls-test"[^>]*>[^<]*' | head -c 400 > "$tmp/out"
    grep -q '"cells"\|>{}' "$tmp/out" || { echo "bench_view: no result from $1: $(cat "$tmp/out")"; exit 1; }
}
printf '<!doctype html><pre id="cls-test">{}</pre>' > "$tmp/blank.html"
a=$(now); run "file://$tmp/blank.html"; b=$(now)
run "file://$tmp/page.html#test=res:$res,passes:1,basis:$basis"; c=$(now)
run "file://$tmp/page.html#test=res:$res,passes:9,basis:$basis"; d=$(now)
renderer=$(timeout 300 chromium --headless --no-sandbox --user-data-dir="$tmp/profile" --use-angle=swiftshader \
    --enable-unsafe-swiftshader --virtual-time-budget=300000 --dump-dom "file://$tmp/page.html#test=res:16,passes:1" 2> /dev/null |
    grep -o '"renderer":"[^"]*' | sed 's/.*"//')
/usr/bin/python3 - "$in" "$(stat -c %s "$tmp/page.html")" "$t0" "$t1" "$a" "$b" "$c" "$d" "$res" "$renderer" "$basis" <<'PY'
import sys
f, size = sys.argv[1], int(sys.argv[2])
t0, t1, a, b, c, d = (int(x) / 1e6 for x in sys.argv[3:9])
res, renderer, basis = int(sys.argv[9]), sys.argv[10], sys.argv[11]
frame = ((d - c) - (c - b)) / 8
print("bench_view %s: page %.1f MiB, written in %.2f s" % (f, size / 1048576, (t1 - t0) / 1e3))
print("  headless Chromium, %s" % renderer)
print("  load %.0f ms (blank page %.0f ms subtracted), one pass of %dx%d cells (%s uv basis) %.0f ms" % ((c - b) - (b - a) - 3 * frame, b - a, res, res, basis, frame))
PY

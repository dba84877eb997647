#!/bin/bash
# mpi_run.sh MPIRUN CLS LF_DIFF CORPUS TMP: the MPI build (-DCLS_MPI=ON, docs/SCALE.md) under
# `mpirun -np 2` against one process of the same binary.
#  - cls resample of 10^7 synthetic rays (CLS_TEST_SCALE=small: 10^6), of its even half
#    (--half even), of the OSRAM green file when the corpus is there, and of a small simulated
#    camera set: the canned sources within the stated bound (tests/lf_diff: etendue-weighted
#    relative L1 of the radiance and relative flux difference <= 1e-6); each process read
#    half of the rays / frames (to one), and says so;
#  - cls render SCENE: the image byte for byte the one process's;
#  - refusals, exit 2 and no file: a command that does not share its work (info), a receiver
#    plane, a far-field file's drawn rays, --method knn;
#  - a bad ray in the second process's share: both processes stop with exit 1 (the first
#    names the failing process, the second the ray), no file, no hang.
set -u
mpirun=$1 cls=$2 lfdiff=$3 corpus=$4 tmp=$5
src=$(cd "$(dirname "$0")/.." && pwd)
py=/usr/bin/python3
rm -rf "$tmp"; mkdir -p "$tmp"
fail=0
bad() { echo "FAIL: $*"; fail=1; }
# as root in CI; two processes on a 2-core machine (--oversubscribe where there are fewer)
mpi2() { timeout 600 "$mpirun" --allow-run-as-root --oversubscribe -np 2 "$@"; }
n=10000000
[ "${CLS_TEST_SCALE:-}" = small ] && n=1000000
"$cls" synth rays parabolic -n $n -o "$tmp/p.tm25ray" --quiet || { echo "FAIL: synth rays"; exit 1; }

# shares NAME JSON KEY TOTAL: the report lists two processes with half each
shares() {
    "$py" - "$@" <<'PY' || fail=1
import json, sys
name, path, key, total = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
d = json.loads(open(path).read().strip().splitlines()[-1])
p = d.get("processes")
if not p or len(p) != 2 or [q["rank"] for q in p] != [0, 1]:
    print(f"FAIL: {name}: processes {p}"); sys.exit(1)
a, b = p[0][key], p[1][key]
print(f"{name}: process 0 read {a} {key}, process 1 {b} (of {total})")
if a + b != total or abs(a - b) > 1:
    print(f"FAIL: {name}: the shares {a} + {b} are not halves of {total}"); sys.exit(1)
PY
}
# same NAME ONE TWO: the two canned sources within the bound
same() {
    local out
    out=$("$lfdiff" "$2" "$3" 1e-6); local rc=$?
    echo "$1: $out"
    [ $rc -eq 0 ] || bad "$1: the two processes' canned source is not the one process's within 1e-6"
}

# --- rays
"$cls" resample "$tmp/p.tm25ray" -o "$tmp/p1.cls.exr" --quiet || bad "resample, one process"
mpi2 "$cls" resample "$tmp/p.tm25ray" -o "$tmp/p2.cls.exr" --json > "$tmp/p2.json" 2> "$tmp/p2.err" ||
    { bad "mpirun -np 2 cls resample"; cat "$tmp/p2.err"; }
grep -q "process 1 of 2 read" "$tmp/p2.err" || bad "process 1 does not report what it read"
shares "rays $n" "$tmp/p2.json" rays $n
same "rays $n" "$tmp/p1.cls.exr" "$tmp/p2.cls.exr"
"$cls" resample "$tmp/p.tm25ray" --half even -o "$tmp/h1.cls.exr" --quiet || bad "resample --half even, one process"
mpi2 "$cls" resample "$tmp/p.tm25ray" --half even -o "$tmp/h2.cls.exr" --quiet || bad "mpirun -np 2 cls resample --half even"
same "rays $n, even half" "$tmp/h1.cls.exr" "$tmp/h2.cls.exr"
green="$corpus/tm25/TM25RaySetTools/rayfile_LERTDUW_S2WP_green_100k_20161013_IES_TM25.TM25RAY"
if [ -f "$green" ]; then
    "$cls" resample "$green" -o "$tmp/g1.cls.exr" --quiet || bad "resample green, one process"
    mpi2 "$cls" resample "$green" -o "$tmp/g2.cls.exr" --quiet || bad "mpirun -np 2 cls resample green"
    same "OSRAM green" "$tmp/g1.cls.exr" "$tmp/g2.cls.exr"
else
    echo "the corpus's OSRAM green file is absent ($green): that case skipped"
fi

# --- a camera measurement set (small: 5 / 10 deg steps)
"$cls" synth camera parabolic -o "$tmp/set" --cap-step 5 --sphere-step 10 --survey-step 10 --target-poses 16 --quiet &&
    "$cls" calibrate "$tmp/set" --quiet || bad "synth camera / calibrate"
frames=$("$py" -c "import json,sys; print(len(json.load(open(sys.argv[1]))['frames']))" "$tmp/set/manifest.json")
"$cls" resample "$tmp/set" -o "$tmp/s1.cls.exr" --quiet 2> /dev/null || bad "resample set, one process"
mpi2 "$cls" resample "$tmp/set" -o "$tmp/s2.cls.exr" --json > "$tmp/s2.json" 2> "$tmp/s2.err" ||
    { bad "mpirun -np 2 cls resample SET"; cat "$tmp/s2.err"; }
shares "set" "$tmp/s2.json" frames "$frames"
same "set ($frames frames)" "$tmp/s1.cls.exr" "$tmp/s2.cls.exr"

# --- a scene
scene="$src/examples/floor-wall.scene"
"$cls" render "$scene" --light "$tmp/p1.cls.exr" --pixels 96x72 -o "$tmp/r1.exr" --quiet || bad "render, one process"
mpi2 "$cls" render "$scene" --light "$tmp/p1.cls.exr" --pixels 96x72 -o "$tmp/r2.exr" --json > "$tmp/r2.json" ||
    bad "mpirun -np 2 cls render"
if cmp -s "$tmp/r1.exr" "$tmp/r2.exr"; then echo "render: the two processes' image is the one process's, byte for byte"
else bad "render: the images differ"; fi
grep -q '"processes":2' "$tmp/r2.json" || bad "render --json does not say 2 processes"

# --- refusals: exit 2, a message, no file
refuse() { # NAME OUT WANT(grep) CMD...
    local name=$1 out=$2 want=$3; shift 3
    mpi2 "$@" > /dev/null 2> "$tmp/refuse.err"; local rc=$?
    if [ $rc -eq 0 ] || [ -e "$out" ] || ! grep -q "$want" "$tmp/refuse.err"; then
        bad "$name: exit $rc, output $( [ -e "$out" ] && echo written || echo absent ), stderr:"; head -3 "$tmp/refuse.err"
    else echo "$name: refused ($(grep -m1 "$want" "$tmp/refuse.err" | cut -c1-110))"; fi
}
refuse "info" /nonexistent "runs as one process" "$cls" info "$tmp/p1.cls.exr"
refuse "receiver plane" "$tmp/plane.exr" "receiver plane renders as one process" "$cls" render "$tmp/p1.cls.exr" --plane z=0.5 -o "$tmp/plane.exr"
ies=$(find "$corpus/ies" -name "*.ies" 2> /dev/null | sort | head -1)
[ -n "$ies" ] || { printf 'IESNA:LM-63-2002\nTILT=NONE\n1 1000 1 3 1 1 2 0.1 0.1 0\n1 1 10\n0 45 90\n0\n100 80 40\n' > "$tmp/f.ies"; ies="$tmp/f.ies"; }
refuse "far-field file" "$tmp/ff.cls.exr" "drawn, not read" "$cls" resample "$ies" -o "$tmp/ff.cls.exr"
refuse "knn" "$tmp/knn.cls.exr" "cannot be spread" "$cls" resample "$tmp/p.tm25ray" --method knn -o "$tmp/knn.cls.exr"

# --- a bad ray in process 1's share (the file's last ray: x is NaN)
cp "$tmp/p.tm25ray" "$tmp/nan.tm25ray"
"$py" - "$tmp/nan.tm25ray" <<'PY'
import os, struct, sys
with open(sys.argv[1], "r+b") as f:
    f.seek(os.path.getsize(sys.argv[1]) - 28)  # the last 28-byte record: x y z kx ky kz flux
    f.write(struct.pack("<I", 0x7fc00000))
PY
t0=$(date +%s)
mpi2 "$cls" resample "$tmp/nan.tm25ray" -o "$tmp/nan.cls.exr" > /dev/null 2> "$tmp/nan.err"; rc=$?
t1=$(date +%s)
if [ $rc -eq 0 ] || [ -e "$tmp/nan.cls.exr" ] || ! grep -q "process 1 of 2 failed" "$tmp/nan.err" || ! grep -q "NaN" "$tmp/nan.err"; then
    bad "a NaN ray in process 1's share: exit $rc after $((t1 - t0)) s; stderr:"; head -5 "$tmp/nan.err"
else echo "a NaN ray in process 1's share: exit $rc after $((t1 - t0)) s, no file; $(grep -m1 'failed' "$tmp/nan.err" | cut -c1-100)"; fi

[ $fail -eq 0 ] && echo "mpi_run: passed" || echo "mpi_run: FAILED"
exit $fail

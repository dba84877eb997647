#!/bin/bash
# cli_blender_cycles.sh CLS CORPUS TMP: an IES file that cls exports lights a scene in Blender's
# Cycles as `cls render` says, with the placement of docs/RENDERERS.md, and clearly does not
# without it. The exported file's light leans toward C0 and less toward C90
# (I = 1000 (1 + 0.6 sin g cos C + 0.3 sin g sin C) cd) and carries LM-63-2019's file-generation
# type 1.10000 (an accredited laboratory) where Cycles reads a factor. Cycles renders its
# illuminance on a white Lambertian plane 1 m below (tests/blender/cycles_plane.py): with the
# Mapping node and the strength 1 W / 1.1 the pixels times pi 177.83 must equal
# `cls render --point` of the same file to 3 % (relative L2) with the light leaning toward +X
# (C0) and less toward +Y (C90); with the node's defaults they must be >= 10 % off (a mirror
# image 10 % too bright). The same file exported with --ies-version 2002 (line 11 "1 1")
# must agree at strength 1 W. Skips when blender is not installed, unless CLS_REQUIRE_BLENDER=1
# (.ci/run sets it and installs Debian's blender).
set -u
cls=$1 tmp=$3
here=$(cd "$(dirname "$0")" && pwd)
py=/usr/bin/python3
if ! command -v blender > /dev/null; then
    if [ "${CLS_REQUIRE_BLENDER:-0}" = 1 ]; then echo "FAIL: CLS_REQUIRE_BLENDER=1 and no blender on PATH"; exit 1; fi
    echo "no blender on PATH (Debian's blender package; .ci/run installs it)"; exit 77
fi
"$py" -c "import numpy" || { echo "FAIL: /usr/bin/python3 has no numpy (python3-numpy)"; exit 1; }
rm -rf "$tmp"; mkdir -p "$tmp"
blender --version | head -1
# the measured file: type C, gamma 0..180 by 5, C 0..360 by 15
"$py" - "$tmp/lab.ies" <<'PY' || exit 1
import math, sys
g = [5.0 * i for i in range(37)]
c = [15.0 * i for i in range(25)]
def I(gd, cd):
    s = math.sin(math.radians(gd))
    return 1000.0 * (1 + 0.6 * s * math.cos(math.radians(cd)) + 0.3 * s * math.sin(math.radians(cd)))
lines = ["IES:LM-63-2019", "[TEST] cls Blender test: leans toward C0, less toward C90", "[TESTLAB] cls tests",
         "[ISSUEDATE] 01-JAN-2026", "[MANUFAC] cls tests", "TILT=NONE",
         "1 -1 1 %d %d 1 2 0 0 0" % (len(g), len(c)), "1 1.10000 0",
         " ".join("%g" % x for x in g), " ".join("%g" % x for x in c)]
lines += [" ".join("%.4f" % I(gg, cc) for gg in g) for cc in c]
open(sys.argv[1], "w").write("\n".join(lines) + "\n")
PY
"$cls" export "$tmp/lab.ies" --to ies -o "$tmp/exported.ies" > /dev/null || { echo "FAIL: cls export"; exit 1; }
"$cls" export "$tmp/lab.ies" --to ies --ies-version 2002 -o "$tmp/exported2002.ies" > /dev/null || { echo "FAIL: cls export 2002"; exit 1; }
gen=$(awk '/^TILT=/ { getline; getline; print $2; exit }' "$tmp/exported.ies")
echo "the exported file's line 11: file-generation type $gen"
[ "$gen" = 1.10000 ] || { echo "FAIL: the export did not keep the file-generation type 1.10000 ($gen)"; exit 1; }
D=1 W=2 N=32
"$cls" render "$tmp/exported.ies" --plane z=$D --size $W --res $N --point -o "$tmp/cls.csv" > /dev/null || { echo "FAIL: cls render"; exit 1; }
strength=$("$py" -c "print(1.0 / $gen)")
for run in cls raw 2002; do
    file=$tmp/exported.ies mode=$run s=$strength
    [ $run = raw ] && s=1
    [ $run = 2002 ] && { file=$tmp/exported2002.ies mode=cls s=1; }
    blender -b --factory-startup --python-exit-code 1 -P "$here/blender/cycles_plane.py" -- \
        "$file" $D $W $N "$tmp/$run.exr" $mode "$s" > "$tmp/$run.log" 2>&1 \
        || { echo "FAIL: blender ($run), see $tmp/$run.log:"; tail -20 "$tmp/$run.log"; exit 1; }
done
"$py" - "$tmp" $W <<'PY'
import sys
import numpy as np
tmp, W = sys.argv[1], float(sys.argv[2])
c = np.loadtxt(tmp + "/cls.csv", delimiter=",", skiprows=1)
N = int(round(len(c) ** 0.5))
xs = (np.arange(N) + 0.5) / N * W - W / 2
E = {(round(x, 6), round(y, 6)): e for x, y, e in c}
# Blender's plane point (X, Y, -D) is cls's (x, y, z) = (X, -Y, D): the lamp frame turned
# 180 degrees about x to shine down -Z (docs/RENDERERS.md)
ref = np.array([[E[(round(xs[i], 6), round(-xs[j], 6))] for i in range(N)] for j in range(N)])
X, Y = np.meshgrid(xs, xs)
fail = 0
for mode in ("cls", "raw", "2002"):
    B = np.loadtxt(tmp + "/%s.exr.txt" % mode) * np.pi * 177.83   # white Lambert: E = pi L; 177.83 lm/W
    l2 = np.linalg.norm(B - ref) / np.linalg.norm(ref)
    ratio = B.sum() / ref.sum()
    lx, ly = (B * X).sum() / B.sum(), (B * Y).sum() / B.sum()
    print("%s: relative L2 to cls render %.4f, flux on the plane x %.4f, centroid X %+.4f m, Y %+.4f m (cls: %+.4f, %+.4f)"
          % (mode, l2, ratio, lx, ly, (ref * X).sum() / ref.sum(), (ref * Y).sum() / ref.sum()))
    if mode != "raw":
        if not (l2 <= 0.03 and abs(ratio - 1) <= 0.01):
            print("FAIL: with the documented placement Cycles must agree with cls render to 3 %"); fail = 1
        if not (lx > 0.02 and ly > 0.01 and lx > ly):
            print("FAIL: the light must lean toward +X (C0) and less toward +Y (C90)"); fail = 1
    else:
        if not l2 >= 0.10:
            print("FAIL: without the placement Cycles should be clearly off (a mirror image); the test has lost its power"); fail = 1
        if not abs(ratio - 1.10) <= 0.01:
            print("FAIL: Cycles no longer multiplies by line 11's second value (ratio %.4f): update docs/RENDERERS.md" % ratio); fail = 1
sys.exit(fail)
PY

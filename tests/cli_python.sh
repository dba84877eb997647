#!/bin/bash
# cli_python.sh CLS CORPUS TMP: the Python module (python/cls, docs/PYTHON.md) under
# /usr/bin/python3 over the build's libcls.so: a canned source's flux and one plane's
# illuminance equal `cls info --json` and `cls render` to 1e-6, an IES file's flux and UGR
# table equal cls info's, the lookups return arrays of the right shape, errors raise cls.Error.
set -u
cls=$1 tmp=$3
build=$(cd "$(dirname "$cls")" && pwd)
src=$(cd "$(dirname "$0")/.." && pwd)
py=/usr/bin/python3
rm -rf "$tmp"; mkdir -p "$tmp"
lib="$build/libcls.so"
[ -e "$lib" ] || { echo "no $lib (a build without the shared library)"; exit 77; }
if ldd "$lib" | grep -q libasan; then
    echo "a sanitizer build: python3 cannot load an ASan library without preloading its runtime; the normal build runs this"
    exit 77
fi
"$py" -c "import numpy" || { echo "FAIL: /usr/bin/python3 has no numpy (Debian's python3-numpy, in .ci/packages)"; exit 1; }
"$cls" synth rays parabolic -n 200000 --seed 3 -o "$tmp/p.tm25ray" > /dev/null || exit 1
"$cls" resample "$tmp/p.tm25ray" -o "$tmp/p.cls.exr" --res 12,12,48,48 --no-validate > /dev/null 2>&1 || exit 1
"$cls" info --json "$tmp/p.cls.exr" > "$tmp/info.json" || exit 1
"$cls" render "$tmp/p.cls.exr" --plane z=0.3 --size 0.8 --res 40 -o "$tmp/e.csv" > /dev/null 2>&1 || exit 1
"$cls" export "$tmp/p.cls.exr" --to ies -o "$tmp/p.ies" > /dev/null 2>&1 || exit 1
"$cls" info --json "$tmp/p.ies" > "$tmp/ies.json" || exit 1
"$cls" info --json "$tmp/p.tm25ray" > "$tmp/rays.json" || exit 1
CLS_LIBRARY="$lib" PYTHONPATH="$src/python" "$py" - "$tmp" <<'PY'
import json, sys
import numpy as np
import cls

tmp = sys.argv[1]
fail = []
def check(ok, what):
    if not ok:
        fail.append(what)
        print("FAIL:", what)

print("libcls", cls.version(), "from", cls.library_path)
info = json.load(open(tmp + "/info.json"))
with cls.Source(tmp + "/p.cls.exr") as s:
    check(s.kind == "canned", "kind %s" % s.kind)
    f = s.flux()
    ref = info["flux_reconstructed_lm"]
    print("flux: python %.12g, cls info %.12g (rel %.2g)" % (f, ref, abs(f - ref) / ref))
    check(abs(f - ref) <= 1e-6 * ref, "flux differs from cls info")
    E = s.plane(z=0.3, size=0.8, n=40)
    rows = np.loadtxt(tmp + "/e.csv", delimiter=",", skiprows=1)
    R = rows[:, 2].reshape(40, 40)
    check(np.allclose(rows[:40, 0], np.linspace(-0.4 + 0.01, 0.4 - 0.01, 40)), "CSV x order")
    rel = np.max(np.abs(E - R)) / np.max(R)
    print("plane z = 0.3 m, 40 x 40: max |python - cls render| / max = %.2g" % rel)
    check(rel <= 1e-6, "plane differs from cls render")
    pts = np.array([[0, 0, 0.3], [0.05, 0, 0.3], [0, 0.05, 0.5]])
    Ei = s.illuminance(pts, [0, 0, -1])
    check(Ei.shape == (3,) and np.all(np.isfinite(Ei)) and Ei[0] > 0, "illuminance %s" % Ei)
    L = s.radiance([0, 0, 0], [0, 0, 1])
    check(np.isfinite(L) and L >= 0, "radiance %s" % L)
    I = s.intensity([[0, 0, 1], [0.3, 0, 1]])
    check(I.shape == (2,) and I[0] > I[1] > 0, "intensity %s" % I)
    try:
        s.summary()
        check(False, "summary() of a canned source must raise")
    except cls.Error:
        pass
ies = json.load(open(tmp + "/ies.json"))
rinfo = json.load(open(tmp + "/rays.json"))
d = cls.info(tmp + "/p.ies")
check(d["kind"] == "farfield", "ies kind")
print("IES flux: python %.12g, cls info %.12g" % (d["flux_lm"], ies["flux_lm"]))
check(abs(d["flux_lm"] - ies["flux_lm"]) <= 1e-6 * ies["flux_lm"], "IES flux")
if ies.get("ugr_table"):
    a = d["ugr_table"]["crosswise"]
    b = np.array(ies["ugr_table"]["crosswise"], dtype=float)
    check(np.nanmax(np.abs(a - b)) <= 0.006, "UGR table differs from cls info")
else:
    check(d["ugr_table"] is None and "ugr_table_note" in d, "the UGR note")
r = cls.info(tmp + "/p.tm25ray")
print("TM-25 info:", r["rays"], "rays,", r["flux_lm"], "lm; cls info", rinfo["rays"], rinfo["flux_lm"])
check(r["kind"] == "tm25" and r["rays"] == rinfo["rays"] == 200000, "TM-25 ray count")
check(abs(r["flux_lm"] - rinfo["flux_lm"]) <= 1e-9 * rinfo["flux_lm"], "TM-25 flux")
lamp = cls.info("lamp:disk")
check(abs(lamp["flux_lm"] - 246.7401100272339) < 1e-6 and lamp["box_m"][1][0] > 0.049, "lamp:disk %s" % lamp)
try:
    cls.Source(tmp + "/missing.ies")
    check(False, "a missing file must raise")
except cls.Error as e:
    check("missing.ies" in str(e), "the error names the file: %s" % e)
try:
    cls.Source(tmp + "/p.cls.exr").illuminance([[0, 0]], [0, 0, -1])
    check(False, "2-vectors must raise")
except ValueError:
    pass
print("python: %d failures" % len(fail))
sys.exit(1 if fail else 0)
PY

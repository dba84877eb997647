#!/bin/bash
# cli_view.sh CLS CORPUS TMP: `cls view` (docs/VIEW.md) in Debian's headless Chromium (WebGL2 on
# SwiftShader). The page's illuminance on a plane, read from its test hook (#test=...), against
# `cls render --point` of the same file on the same cells: the parabolic and the disk canned
# sources (relative L2 <= 3 % with the paper's basis, 0.2 % with the linear one), their point sources, an IES and a EULUMDAT file (point sources),
# a TM-25 file's raw rays (binned as cls render bins them); the screenshot of the default view is
# not blank and shows its scale bar; the page has no network reference; --serve answers on
# 127.0.0.1 with the page, 404 and 405. Without chromium the test skips, unless
# CLS_REQUIRE_CHROMIUM=1 (.ci/run sets it): then it fails.
set -u
cls=$1 corpus=$2 tmp=$3
src=$(cd "$(dirname "$0")/.." && pwd)
py=/usr/bin/python3
rm -rf "$tmp"; mkdir -p "$tmp"
fail=0
bad() { echo "FAIL: $*"; fail=1; }
if ! command -v chromium > /dev/null; then
    if [ "${CLS_REQUIRE_CHROMIUM:-0}" = 1 ]; then echo "FAIL: chromium is not installed (CLS_REQUIRE_CHROMIUM=1)"; exit 1; fi
    echo "chromium is not installed (Debian's chromium package): skipped"; exit 77
fi
"$py" -c "import numpy" || { echo "FAIL: /usr/bin/python3 has no numpy"; exit 1; }
# chrome URL OUT: the DOM after the page's scripts ran; its test JSON into OUT
chrome() {
    timeout 300 chromium --headless --no-sandbox --user-data-dir="$tmp/profile" --use-angle=swiftshader \
        --enable-unsafe-swiftshader --window-size=1280,720 --virtual-time-budget=120000 --dump-dom "$1" \
        2> "$2.err" > "$2.dom"
    local rc=$?
    "$py" - "$2.dom" "$2" <<'PY' || { echo "chromium exit $rc; its stderr:"; grep -v dbus "$2.err" | tail -5; return 1; }
import html, re, sys
d = open(sys.argv[1]).read()
m = re.search(r'<pre id="cls-test"[^>]*>(.*?)</pre>', d, re.S)
if not m or not m.group(1).strip():
    print("the page wrote no test result"); sys.exit(1)
open(sys.argv[2], "w").write(html.unescape(m.group(1)))
PY
}
# compare NAME PAGE.json CLS.csv TOL: relative L2 of the page's cells against cls render's
compare() {
    "$py" - "$@" <<'PY'
import json, sys
import numpy as np
name, page, csv, tol = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
r = json.load(open(page))
if "error" in r: print("FAIL: %s: the page failed: %s" % (name, r["error"])); sys.exit(1)
a = np.array(r["cells"]); c = np.loadtxt(csv, delimiter=",", skiprows=1)
n = r["res"]; size = r["size_m"]
# both on the same cell grid: index cells by their centres (x, y in the plane z = D)
def grid(x, y, v):
    i = np.rint((x / size + 0.5) * n - 0.5).astype(int); j = np.rint((y / size + 0.5) * n - 0.5).astype(int)
    g = np.full((n, n), np.nan); g[j, i] = v; return g
A = grid(a[:, 0], a[:, 1], a[:, 3]); C = grid(c[:, 0], c[:, 1], c[:, 2])
if np.isnan(A).any() or np.isnan(C).any(): print("FAIL: %s: the cells do not match" % name); sys.exit(1)
l2 = np.sqrt(((A - C) ** 2).sum() / (C ** 2).sum())
print("%s: page vs cls render, %dx%d cells of %.4g m: rel L2 %.3f %% (tolerance %.3g %%), max %.5g vs %.5g (%s; %s)"
      % (name, n, n, size / n, 100 * l2, 100 * tol, A.max(), C.max(), r["renderer"], r["accumulation"]))
sys.exit(0 if l2 <= tol and C.max() > 0 else 1)
PY
}

# the canned sources: parabolic and disk, resampled from synthetic rays
for lamp in parabolic disk; do
    "$cls" synth rays $lamp -n 300000 --seed 5 -o "$tmp/$lamp.tm25ray" > /dev/null || bad "synth $lamp"
    "$cls" resample "$tmp/$lamp.tm25ray" -o "$tmp/$lamp.cls.exr" --no-validate > /dev/null 2>&1 || bad "resample $lamp"
done
"$cls" view "$tmp/parabolic.cls.exr" -o "$tmp/parabolic.html" --json > "$tmp/view.json" || bad "cls view --json"
"$py" - "$tmp/view.json" <<'PY' || bad "cls view --json: keys"
import json, sys
o = json.load(open(sys.argv[1]))
need = ["input", "output", "kind", "html_size_bytes", "data_bytes", "packed_bytes", "decimation", "grid", "tiles", "flux_lm", "time_s"]
miss = [k for k in need if k not in o]
print("cls view --json:", json.dumps(o))
sys.exit(1 if miss or o["kind"] != "lightfield" or o["decimation"] != 1 or o["html_size_bytes"] <= 0 else 0)
PY
"$cls" view "$tmp/disk.cls.exr" -o "$tmp/disk.html" > "$tmp/disk.txt" || bad "cls view disk"
grep -q "wrote $tmp/disk.html" "$tmp/disk.txt" || bad "cls view's report does not name the page: $(cat "$tmp/disk.txt")"
# self-contained: no URL that would fetch anything
for f in parabolic disk; do
    if grep -Eo '(src|href)="(https?:)?//[^"]*"|https?://[a-zA-Z0-9.-]+/[^" )]*\.(js|css)|@import' "$tmp/$f.html" | head -3 | grep -q .; then
        bad "$f.html references something outside itself"
    fi
done
# the near field on planes at 2 and 6 box sizes (the box: the rays' extent), and a tilted one
for case in "parabolic 0.12 0.5 48 0" "parabolic 0.3 0.9 48 0" "disk 0.1 0.5 48 0" "disk 0.25 0.8 48 0" "parabolic 0.2 0.8 40 20"; do
    set -- $case
    lamp=$1 z=$2 size=$3 res=$4 tilt=$5
    tag=$lamp-$z-$tilt
    chrome "file://$tmp/$lamp.html#test=z:$z,size:$size,res:$res,tilt:$tilt" "$tmp/$tag.json" || { bad "$tag: no result from chromium"; continue; }
    if [ "$tilt" = 0 ]; then
        "$cls" render "$tmp/$lamp.cls.exr" --plane z=$z --size $size --res $res --point -o "$tmp/$tag.csv" > /dev/null 2>&1 || bad "render $tag"
        compare "$lamp z=$z" "$tmp/$tag.json" "$tmp/$tag.csv" 0.03 || bad "$tag: the page's illuminance is off"
    else
        # tilted: against the library's illuminance at the page's own cell points and normal
        "$py" - "$tmp/$tag.json" "$tilt" <<'PY' > "$tmp/$tag.pts" || bad "$tag: points"
import json, math, sys
r = json.load(open(sys.argv[1])); t = math.radians(float(sys.argv[2]))
# the page's +z plane tilted by t about its "right" axis (+x): normal (facing the lamp) -F
F = (0.0, math.sin(t), math.cos(t))  # forward' = cos t f - sin t up, f = +z, up = -y
for x, y, z, e in r["cells"]: print(x, y, z, -F[0], -F[1], -F[2], e)
PY
        lib=$(dirname "$cls")/libcls.so
        if [ ! -e "$lib" ] || ldd "$lib" | grep -q libasan; then
            echo "tilted plane: no loadable libcls.so for Python (a sanitizer build): checked by the normal build"
        else
            CLS_LIBRARY="$lib" PYTHONPATH="$src/python" "$py" - "$tmp/$tag.pts" "$tmp/$lamp.cls.exr" <<'PY' || bad "$tag: the tilted plane is off"
import sys
import numpy as np
import cls
pts = np.loadtxt(sys.argv[1])
ref = cls.Source(sys.argv[2]).illuminance(pts[:, :3], pts[:, 3:6], sub=4)
l2 = np.sqrt(((pts[:, 6] - ref) ** 2).sum() / (ref ** 2).sum())
print("parabolic, plane tilted 20 deg: page vs cls_lf_illuminance at its cell centres: rel L2 %.3f %%" % (100 * l2))
sys.exit(0 if l2 <= 0.03 and ref.max() > 0 else 1)
PY
        fi
    fi
done
# the linear uv basis (cls render's quadrilinear one, 2 x 2 points per uv cell as cls render
# --point takes them): the same numbers up to half floats, at the nearest planes too
for case in "parabolic 0.12 0.5" "disk 0.1 0.5"; do
    set -- $case
    chrome "file://$tmp/$1.html#test=z:$2,size:$3,res:48,basis:linear" "$tmp/$1-lin.json" || { bad "$1 linear: no result"; continue; }
    compare "$1 z=$2, linear uv basis" "$tmp/$1-lin.json" "$tmp/$1-$2-0.csv" 0.002 || bad "$1: the linear basis is off"
done

# a page over its budget: the uv grid decimated (flux kept, the page says so), still close far out
"$cls" view "$tmp/parabolic.cls.exr" -o "$tmp/dec.html" --max-tile-mib 2 --json > "$tmp/dec-view.json" || bad "cls view --max-tile-mib"
"$py" - "$tmp/dec-view.json" <<'PY' || bad "the decimated page"
import json, sys
o = json.load(open(sys.argv[1]))
print("--max-tile-mib 2: uv decimated by %d to %s, %d tiles, flux %.7g -> %.7g lm" % (o["decimation"], o["grid"], o["tiles"], o["flux_lm"], o["flux_sent_lm"]))
sys.exit(0 if o["decimation"] >= 2 and abs(o["flux_sent_lm"] / o["flux_lm"] - 1) < 1e-5 else 1)
PY
chrome "file://$tmp/dec.html#test=z:0.3,size:0.9,res:48" "$tmp/dec.json" || bad "decimated: no result"
grep -q "Reduced for the browser" "$tmp/dec.json" || bad "the decimated page does not say it was reduced"
compare "parabolic decimated z=0.3" "$tmp/dec.json" "$tmp/parabolic-0.3-0.csv" 0.01 || bad "the decimated page is off"

# the point source the page draws (the canned source's own far field) against cls render of its IES export
"$cls" export "$tmp/parabolic.cls.exr" --to ies -o "$tmp/parabolic.ies" > /dev/null 2>&1 || bad "export ies"
chrome "file://$tmp/parabolic.html#test=z:0.3,size:0.9,res:48,mode:point" "$tmp/pp.json" || bad "point: no result"
"$cls" render "$tmp/parabolic.ies" --plane z=0.3 --size 0.9 --res 48 --point -o "$tmp/pp.csv" > /dev/null 2>&1 || bad "render ies"
compare "parabolic point source" "$tmp/pp.json" "$tmp/pp.csv" 0.03 || bad "the page's point source is off"

# far-field files as point sources: an asymmetric type C IES file (0-360), a type B one with its
# lateral mirror, and a EULUMDAT file
k=0
for f in "$corpus/ies/eulumdat-rs/Floodlight_12W 3000K 54°.ies" "$corpus/ies/appleseed/test_iesparser_2.ies" \
         "$(ls "$corpus"/ldt/*/*.ldt 2>/dev/null | head -1)"; do
    [ -f "$f" ] || { echo "no corpus far-field file '$f' (skipped)"; continue; }
    k=$((k + 1)); b=ff$k
    "$cls" view "$f" -o "$tmp/$b.html" > /dev/null || { bad "cls view $f"; continue; }
    chrome "file://$tmp/$b.html#test=z:3,size:8,res:32" "$tmp/$b.json" || { bad "$f: no result"; continue; }
    "$cls" render "$f" --plane z=3 --size 8 --res 32 --point -o "$tmp/$b.csv" > /dev/null 2>&1 || { bad "render $f"; continue; }
    compare "$(basename "$f")" "$tmp/$b.json" "$tmp/$b.csv" 0.03 || bad "$f: the page's point source is off"
done

# a TM-25 file's raw rays: binned by the page as by cls render (cell means)
green=$corpus/tm25/TM25RaySetTools/rayfile_LERTDUW_S2WP_green_100k_20161013_IES_TM25.TM25RAY
rays=$green
[ -f "$rays" ] || rays=$tmp/disk.tm25ray
"$cls" view "$rays" -o "$tmp/rays.html" --json > "$tmp/rays-view.json" || bad "cls view rays"
chrome "file://$tmp/rays.html#test=z:0.02,size:0.05,res:32" "$tmp/rays.json" || bad "rays: no result"
"$cls" render "$rays" --plane z=0.02 --size 0.05 --res 32 -o "$tmp/rays.csv" > /dev/null 2>&1 || bad "render rays"
compare "$(basename "$rays") rays" "$tmp/rays.json" "$tmp/rays.csv" 0.002 || bad "the page bins the rays differently"

# the default view: a screenshot, not blank, with the scale bar where the page says it is
chrome "file://$tmp/parabolic.html#test=res:64" "$tmp/default.json" || bad "default view: no result"
timeout 300 chromium --headless --no-sandbox --user-data-dir="$tmp/profile" --use-angle=swiftshader --enable-unsafe-swiftshader \
    --window-size=1100,700 --hide-scrollbars --virtual-time-budget=120000 --screenshot="$tmp/view.png" "file://$tmp/parabolic.html" \
    > /dev/null 2>&1
"$py" - "$tmp/view.png" "$tmp/default.json" <<'PY' || bad "the screenshot"
import json, struct, sys, zlib
import numpy as np
def png(path):  # 8-bit RGB(A) PNG, as Chromium writes it
    d = open(path, "rb").read(); assert d[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w = 8, b"", 0
    while pos < len(d):
        n, t = struct.unpack(">I4s", d[pos:pos + 8]); c = d[pos + 8:pos + 8 + n]; pos += 12 + n
        if t == b"IHDR": w, h, bd, ct = struct.unpack(">IIBB", c[:10]); ch = {2: 3, 6: 4}[ct]; assert bd == 8
        elif t == b"IDAT": idat += c
    raw = zlib.decompress(idat); stride = w * ch; img = np.zeros((h, stride), np.int32); prev = np.zeros(stride, np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]; row = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        out = np.zeros(stride, np.int32)
        for x in range(stride):
            a = out[x - ch] if x >= ch else 0; b = prev[x]; c = prev[x - ch] if x >= ch else 0
            if f == 0: p = 0
            elif f == 1: p = a
            elif f == 2: p = b
            elif f == 3: p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                p = a if pa <= pb and pa <= pc else b if pb <= pc else c
            out[x] = (row[x] + p) & 255
        img[y] = out; prev = out
    return img.reshape(h, w, ch)[:, :, :3]
img = png(sys.argv[1]); r = json.load(open(sys.argv[2]))
h, w, _ = img.shape
x, y, bw, bh = [int(round(v)) for v in r["view_rect"]]
view = img[y:y + bh, x:x + bw]
sx, sy, sw, sh = [int(round(v)) for v in r["scalebar_rect"]]
bar = img[sy + 40:sy + sh - 40, sx + 12:sx + 26]  # inside the gradient (view/page.html: x 8..30, y 30..H-30)
lum = bar.mean(axis=(1, 2))
colours = len({tuple(p) for p in view.reshape(-1, 3)[::7]})
print("screenshot %dx%d: the view holds %d colours (sampled), lit fraction %.3f; the scale bar runs %.0f -> %.0f (top to bottom)"
      % (w, h, colours, (view.max(axis=2) > 40).mean(), lum[0], lum[-1]))
ok = colours > 20 and (view.max(axis=2) > 40).mean() > 0.02 and lum[0] - lum[-1] > 100 and np.all(np.diff(lum) <= 8)
sys.exit(0 if ok else 1)
PY

# (load and frame times are bench/bench_view.sh's: figures belong in benchmarks, not tests)

# --serve: the page on 127.0.0.1, 404 for anything else, 405 for other methods
"$cls" view "$tmp/disk.cls.exr" -o "$tmp/served.html" --serve --port 0 --requests 3 --json > "$tmp/serve.out" 2> "$tmp/serve.err" &
pid=$!
for i in $(seq 50); do grep -q '"url"' "$tmp/serve.out" 2> /dev/null && break; sleep 0.2; done
"$py" - "$tmp/serve.out" "$tmp/served.html" <<'PY' || bad "--serve"
import json, sys, urllib.request, urllib.error
lines = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
url = [l for l in lines if "url" in l][0]["url"]
assert url.startswith("http://127.0.0.1:"), url
body = urllib.request.urlopen(url, timeout=20).read()
assert body == open(sys.argv[2], "rb").read(), "the served page differs from the file"
try: urllib.request.urlopen(url + "etc/passwd", timeout=20); sys.exit("served a path it should not")
except urllib.error.HTTPError as e: assert e.code == 404, e.code
try: urllib.request.urlopen(urllib.request.Request(url, data=b"x", method="POST"), timeout=20); sys.exit("answered POST")
except urllib.error.HTTPError as e: assert e.code == 405, e.code
print("--serve: %s served the page (%d bytes), 404 and 405 as expected" % (url, len(body)))
PY
wait $pid || bad "cls view --serve exited $?: $(cat "$tmp/serve.err")"
# bad input: a clear error, no page
printf 'not a light field' > "$tmp/junk.cls.exr"
"$cls" view "$tmp/junk.cls.exr" -o "$tmp/junk.html" > /dev/null 2> "$tmp/junk.err"; rc=$?
[ $rc -eq 1 ] && grep -q "junk.cls.exr" "$tmp/junk.err" || bad "a broken file: exit $rc, $(cat "$tmp/junk.err")"
[ -e "$tmp/junk.html" ] && bad "a broken file left a page"
"$cls" view lamp:disk -o "$tmp/l.html" > /dev/null 2>&1; [ $? -eq 2 ] || bad "lamp:disk was not refused as usage"
[ $fail -eq 0 ] && echo "cls view: the page reconstructs as cls render does"
exit $fail

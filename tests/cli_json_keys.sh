#!/bin/bash
# cli_json_keys.sh CLS CORPUS TMP: every subcommand run with --json keeps docs/CLI.md's output
# convention. For each run: stdout holds only JSON objects, one a line; every key is lowercase
# snake_case (the unit W the one capital); a key naming a dimensioned quantity (flux, distance,
# size, time, angle, illuminance, ...) ends in its unit (_lm, _W, _m, _deg, _s, _lx, _cd_per_m2,
# _px, _bytes, ...) or says it is a ratio (rel, ratio, fraction); no key names a bare unit or a
# percentage; fractions stay fractions (lor, coverage, downward_fraction <= 1.5); numbers carry
# at most 10 significant digits. Then --quiet (nothing but the JSON line on stdout, no progress
# on stderr), progress lines on a non-terminal stderr for a step over 2 s, and --size as a
# length only (--pixels for images). CLS_TEST_SCALE=asan leaves out `cls demo` (its pieces run
# here one by one).
set -u
cls=$1 tmp=$3
py=/usr/bin/python3
rm -rf "$tmp"; mkdir -p "$tmp/json" "$tmp/exp"
fail=0
bad() { echo "FAIL: $*"; fail=1; }
# run NAME ARGS...: the command with --json, stdout kept as json/NAME.json
run() {
    local name=$1; shift
    "$@" --json > "$tmp/json/$name.json" 2> "$tmp/json/$name.err"
    local rc=$?
    [ $rc -eq 0 ] || bad "$name: exit $rc: $(tail -3 "$tmp/json/$name.err")"
}
examples=$(cd "$(dirname "$0")/../examples" && pwd)

run lamps "$cls" lamps
run synth_rays "$cls" synth rays parabolic -n 100000 --seed 5 -o "$tmp/p.tm25ray"
run resample_rays "$cls" resample "$tmp/p.tm25ray" -o "$tmp/p.cls.exr" --res 8,8,32,32
run synth_camera "$cls" synth camera disk -o "$tmp/set" --cap-step 6 --sphere-step 12 --target-poses 10 --exposures 3
run calibrate "$cls" calibrate "$tmp/set"
run resample_set "$cls" resample "$tmp/set" -o "$tmp/set.cls.exr" --res 4,4,16,16
run info_cls "$cls" info "$tmp/p.cls.exr"
run info_tm25 "$cls" info "$tmp/p.tm25ray"
run export "$cls" export "$tmp/p.cls.exr" --to ies,ldt,tm25,pbrt --rays 2000 --pbrt-res 16 --pbrt-near-res 8 -o "$tmp/exp/p"
run info_ies "$cls" info "$tmp/exp/p.ies"
run info_ldt "$cls" info "$tmp/exp/p.ldt"
run validate "$cls" validate "$tmp/exp/p.ies"
run render_plane "$cls" render "$tmp/p.cls.exr" --plane z=0.3 --size 0.6 --res 24 -o "$tmp/a.exr"
run render_lamp "$cls" render lamp:parabolic --plane z=0.3 --size 0.6 --res 24 -o "$tmp/b.exr"
run render_scene "$cls" render "$examples/floor-wall.scene" --light "$tmp/p.cls.exr" --pixels 32x24 -o "$tmp/s.exr"
run compare "$cls" compare "$tmp/a.exr" "$tmp/b.exr"
run verify_lamp "$cls" verify "$tmp/p.cls.exr" --against lamp:parabolic --res 16
run verify_rays "$cls" verify "$tmp/p.cls.exr" --against "$tmp/p.tm25ray" --res 16
run verify_ies "$cls" verify "$tmp/p.cls.exr" --against "$tmp/exp/p.ies" --res 16
run plot_polar "$cls" plot polar "$tmp/exp/p.ies" -o "$tmp/polar.png"
run plot_cartesian "$cls" plot cartesian "$tmp/exp/p.ldt" --units cd/klm -o "$tmp/cart.svg"
run plot_isolux "$cls" plot isolux "$tmp/p.cls.exr" --plane z=0.3 --res 32 -o "$tmp/iso.png"
run view "$cls" view "$tmp/p.cls.exr" -o "$tmp/p.html"
run view_rays "$cls" view "$tmp/p.tm25ray" -o "$tmp/r.html"
if [ "${CLS_TEST_SCALE:-}" = asan ]; then
    echo "demo: left out under the sanitizers (CLS_TEST_SCALE=asan); the normal build runs it"
else
    run demo "$cls" demo --from rays --out "$tmp/demo"
fi
# every subcommand of `cls --help` ran above
for c in $("$cls" --help | awk '/^commands:/ { on = 1; next } on && /^  [a-z]/ { print $1 } on && /^$/ { exit }'); do
    ls "$tmp/json" | grep -q "^$c" || { [ "$c" = demo ] && [ "${CLS_TEST_SCALE:-}" = asan ]; } || bad "no --json run of '$c'"
done

"$py" - "$tmp/json" <<'PY' || fail=1
import json, os, re, sys
d = sys.argv[1]
KEY = re.compile(r"^[a-z][a-z0-9]*(_([a-z0-9]+|W))*$")
# words that name a dimensioned quantity, and the unit endings that may follow (docs/CLI.md)
DIMENSIONED = {"flux", "distance", "size", "width", "height", "length", "thickness", "radius", "extent", "side",
               "time", "angle", "luminance", "illuminance", "irradiance", "intensity", "offset", "depth", "z", "window",
               "gap", "power", "box", "bbox"}
UNITS = ["m", "deg", "rad", "lm", "W", "cd", "lx", "cd_per_m2", "W_per_m2", "W_per_sr", "W_per_sr_m2", "s", "px",
         "bytes", "boxes", "dn_per_cd_m2_s"]
RATIO = {"rel", "ratio", "fraction"}
FORBIDDEN = {"percent", "pct", "seconds", "flux_unit", "unit_flux"}
FRACTIONS = {"lor", "lor_integrated", "coverage", "downward_fraction"}
NUM = re.compile(r'(?<![\w."])-?(\d+(?:\.\d+)?)(?:[eE][-+]?\d+)?(?![\w"])')
problems, keys_seen, lines_seen = [], set(), 0

def numeric(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) or \
        isinstance(v, list) and v and all(numeric(x) or x is None for x in v)

def check_key(where, k, v):
    keys_seen.add(k)
    segs = k.split("_")
    if not KEY.match(k):
        problems.append("%s: key '%s' is not lowercase snake_case" % (where, k))
    if k in FORBIDDEN or any(s in FORBIDDEN for s in segs):
        problems.append("%s: key '%s' names a bare unit or a percentage" % (where, k))
    if numeric(v) and any(s in DIMENSIONED for s in segs) and not any(s in RATIO for s in segs):
        if not any(k.endswith("_" + u) for u in UNITS):
            problems.append("%s: key '%s' names a dimensioned quantity without its unit" % (where, k))
    if k in FRACTIONS and isinstance(v, (int, float)) and not (-1e-9 <= v <= 1.5):
        problems.append("%s: '%s' = %r is not a fraction" % (where, k, v))

def walk(where, o):
    if isinstance(o, dict):
        for k, v in o.items():
            if where.endswith("params") or where.endswith("parameters") or where.endswith(".flags") or where.endswith(".text"):
                keys_seen.add(k)
                if not KEY.match(k): problems.append("%s: key '%s' is not lowercase snake_case" % (where, k))
            else:
                check_key(where, k, v)
            walk(where + "." + k, v)
    elif isinstance(o, list):
        for x in o:
            walk(where + "[]", x)

for name in sorted(os.listdir(d)):
    if not name.endswith(".json"):
        continue
    text = open(os.path.join(d, name)).read()
    if not text.strip():
        problems.append("%s: no JSON on stdout" % name)
    for i, line in enumerate(text.splitlines()):
        try:
            o = json.loads(line)
        except ValueError as e:
            problems.append("%s line %d: not one JSON object (%s): %.80s" % (name, i + 1, e, line))
            continue
        if not isinstance(o, dict):
            problems.append("%s line %d: not an object" % (name, i + 1))
        lines_seen += 1
        walk(name[:-5], o)
        # numbers outside strings: at most 10 significant digits
        bare = re.sub(r'"(\\.|[^"\\])*"', '""', line)
        for m in NUM.finditer(bare):
            mant = m.group(1)
            if "." not in mant:
                continue  # integers (counts, sizes in bytes) are exact
            digits = mant.replace(".", "").lstrip("0").rstrip("0")
            if len(digits) > 10:
                problems.append("%s: the number %s carries more than 10 significant digits" % (name, m.group(0)))
                break
print("%d JSON lines from %d runs, %d distinct keys checked" % (lines_seen, len([n for n in os.listdir(d) if n.endswith(".json")]), len(keys_seen)))
for p in problems:
    print("FAIL:", p)
sys.exit(1 if problems else 0)
PY

# --quiet: the JSON line only, and nothing on stderr (no progress, no report)
"$cls" verify "$tmp/p.cls.exr" --against lamp:parabolic --res 16 --quiet > "$tmp/q.out" 2> "$tmp/q.err" || bad "verify --quiet failed"
[ -s "$tmp/q.out" ] && bad "--quiet without --json printed on stdout: $(head -2 "$tmp/q.out")"
[ -s "$tmp/q.err" ] && bad "--quiet printed on stderr: $(head -2 "$tmp/q.err")"
"$cls" verify "$tmp/p.cls.exr" --against lamp:parabolic --res 16 --quiet --json > "$tmp/q.out" 2> "$tmp/q.err"
[ "$(wc -l < "$tmp/q.out")" -eq 1 ] && grep -q '^{"flux_lm":' "$tmp/q.out" || bad "--quiet --json: not the one JSON line: $(head -c 200 "$tmp/q.out")"
# progress on a non-terminal: plain lines for a step over 2 s (the default verify takes longer)
start=$(date +%s%N)
"$cls" verify "$tmp/p.cls.exr" --against lamp:parabolic > /dev/null 2> "$tmp/p.err" || bad "verify failed"
ms=$((($(date +%s%N) - start) / 1000000))
echo "verify against lamp:parabolic: $ms ms; stderr: $(tr '\n' '|' < "$tmp/p.err")"
if [ $ms -gt 3000 ]; then
    grep -q '^cls: verify [0-9]* %$' "$tmp/p.err" || bad "a $ms ms verify printed no progress line on a non-terminal"
    grep -q '^cls: verify 100 %$' "$tmp/p.err" || bad "the progress lines do not end at 100 %"
fi
"$cls" verify "$tmp/p.cls.exr" --against lamp:parabolic --quiet > /dev/null 2> "$tmp/p.err"
[ -s "$tmp/p.err" ] && bad "--quiet still printed progress: $(head -2 "$tmp/p.err")"
# --size is a length; an image's size is --pixels
"$cls" render "$examples/floor-wall.scene" --light "$tmp/p.cls.exr" --size 32x24 -o "$tmp/t.exr" > /dev/null 2> "$tmp/s.err"; rc=$?
[ $rc -eq 2 ] && grep -q -- '--pixels' "$tmp/s.err" || bad "render SCENE --size WxH: exit $rc, $(cat "$tmp/s.err")"
[ -e "$tmp/t.exr" ] && bad "render SCENE --size WxH wrote an image"
# text mode: the report on stdout, and stderr only for warnings, errors and progress
"$cls" export "$tmp/p.cls.exr" --to ies -o "$tmp/exp/t.ies" > "$tmp/e.out" 2> "$tmp/e.err" || bad "export failed"
grep -q "wrote $tmp/exp/t.ies" "$tmp/e.out" || bad "export's text report does not list what it wrote: $(cat "$tmp/e.out")"
[ -s "$tmp/e.err" ] && bad "export printed on stderr: $(cat "$tmp/e.err")"
"$cls" plot polar "$tmp/exp/t.ies" -o "$tmp/t.png" > "$tmp/pl.out" 2> "$tmp/pl.err" || bad "plot failed"
grep -q "$tmp/t.png" "$tmp/pl.out" && [ ! -s "$tmp/pl.err" ] || bad "plot: report '$(cat "$tmp/pl.out")', stderr '$(cat "$tmp/pl.err")'"
[ $fail -eq 0 ] && echo "the output convention holds"
exit $fail

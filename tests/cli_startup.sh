#!/usr/bin/env bash
# The light cls and cls-all (cli/main.c, issue 11): cls links none of the heavy libraries
# (OpenCV, Ceres, FLANN, cairo, EGL/OpenGL, libpng, libtiff, libcrypto), runs --help, lamps,
# info and validate itself, hands every other command to cls-all with its arguments and exit
# status unchanged, and says clearly what is wrong when cls-all is missing — while its own
# commands still work. Timings are bench/bench_startup's, never a test's.
# usage: cli_startup.sh CLS CORPUS_DIR TMPDIR
set -u
cls="$1"; tmp="$3"
rm -rf "$tmp"; mkdir -p "$tmp"
fail=0
bad() { echo "FAILED: $*"; fail=1; }

needed=$(readelf -d "$cls" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p' | tr '\n' ' ')
echo "cls needs: $needed"
for lib in opencv ceres flann cairo EGL OpenGL png tiff crypto stdc++ glog lapack; do
    case " $needed" in *" lib$lib"*|*"$lib"*) bad "cls links $lib" ;; esac
done
all="$(dirname "$cls")/cls-all"
[ -x "$all" ] || bad "no cls-all beside $cls"
readelf -d "$all" | grep -q "libopencv_calib3d" || bad "cls-all does not link OpenCV (is it the full command?)"

# the light commands run in cls itself, the others in cls-all, same output and status
"$cls" --help | grep -q "^  resample " || bad "--help lacks the resample line"
diff <("$cls" --help) <("$all" --help) || bad "cls --help and cls-all --help differ"
"$cls" lamps | grep -q parabolic || bad "cls lamps"
"$cls" synth rays disk -n 2000 -o "$tmp/d.tm25ray" --seed 3 > /dev/null || bad "synth rays (handed over)"
"$cls" info "$tmp/d.tm25ray" | grep -q "2000" || bad "info of the rays"
"$cls" resample --help | grep -q "^usage: cls resample" || bad "resample --help (handed over)"
"$cls" compare > /dev/null 2> "$tmp/err"; rc=$?
[ $rc -eq 2 ] || bad "compare without arguments: exit status $rc, expected 2 (handed over unchanged)"
grep -q "cls compare: needs two images" "$tmp/err" || bad "compare's usage message: $(cat "$tmp/err")"

# cls alone, without cls-all: its own commands work, the others say why they cannot run
mkdir -p "$tmp/alone"; cp "$cls" "$tmp/alone/cls"
"$tmp/alone/cls" info "$tmp/d.tm25ray" > /dev/null || bad "info without cls-all"
"$tmp/alone/cls" resample "$tmp/d.tm25ray" -o "$tmp/x.cls.exr" > /dev/null 2> "$tmp/err"; rc=$?
echo "without cls-all: exit $rc: $(cat "$tmp/err")"
[ $rc -eq 3 ] || bad "resample without cls-all: exit status $rc, expected 3"
grep -q "cannot run 'resample': the program that runs it, cls-all, is in neither $tmp/alone/cls-all" "$tmp/err" \
    || bad "the message does not say where cls-all was looked for"
[ ! -e "$tmp/x.cls.exr" ] || bad "an output appeared"

if [ $fail -ne 0 ]; then echo "cli_startup: FAILED"; exit 1; fi
echo "cli_startup: cls is light, hands over, and says why when it cannot"

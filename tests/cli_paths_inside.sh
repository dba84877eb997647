#!/usr/bin/env bash
# Files named inside other files stay in that file's folder (issue 13, finding 7): a scene's
# light "../d.cls.exr", an absolute path, or a symbolic link beside the scene that points out
# is refused with the line and a hint; `--allow-outside` (anywhere after the subcommand) lets
# them through; a light given on the command line (--light) is the user's own and is not
# restricted. (Manifest images and TILT= files: tests/test_mset.c and tests/test_ies.c.)
# usage: cli_paths_inside.sh CLS CORPUS_DIR TMPDIR
set -u
cls="$1"; tmp="$3"
rm -rf "$tmp"; mkdir -p "$tmp/scene"
fail=0
bad() { echo "FAILED: $*"; fail=1; }
"$cls" synth rays disk -n 20000 -o "$tmp/d.tm25ray" > /dev/null || bad "synth rays"
"$cls" resample "$tmp/d.tm25ray" -o "$tmp/d.cls.exr" --res 4,4,8,8 > /dev/null 2>&1 || bad "resample"
cp "$tmp/d.cls.exr" "$tmp/scene/inside.cls.exr"
ln -s ../d.cls.exr "$tmp/scene/link.cls.exr"
scene() { # $1 light
    printf 'camera eye 0 -0.5 0.3 look 0 0 0 up 0 0 1 fov 60 res 8 6\nquad origin -1 -1 0 edge1 2 0 0 edge2 0 2 0 reflectance 0.5\nlight %s position 0 0 0.2 aim 0 0 -1\n' "$1" > "$tmp/scene/s.scene"
}
for light in ../d.cls.exr "$tmp/d.cls.exr" link.cls.exr; do
    scene "$light"
    "$cls" render "$tmp/scene/s.scene" -o "$tmp/x.png" > /dev/null 2> "$tmp/err"; rc=$?
    echo "light $light: exit $rc: $(cat "$tmp/err")"
    [ $rc -eq 1 ] || bad "light $light: exit $rc, expected 1"
    grep -q "s.scene:3: light '.*' leads outside the scene's folder" "$tmp/err" || bad "light $light: message"
    "$cls" render "$tmp/scene/s.scene" -o "$tmp/x.png" --allow-outside > /dev/null 2> "$tmp/err" \
        || bad "light $light with --allow-outside: $(cat "$tmp/err")"
done
scene inside.cls.exr
"$cls" render "$tmp/scene/s.scene" -o "$tmp/x.png" > /dev/null 2> "$tmp/err" || bad "a light inside: $(cat "$tmp/err")"
scene @light
"$cls" render "$tmp/scene/s.scene" --light "$tmp/d.cls.exr" -o "$tmp/x.png" > /dev/null 2> "$tmp/err" \
    || bad "--light outside the scene's folder: $(cat "$tmp/err")"
# the flag reaches cls-all through the light cls, and --help names it
"$cls" --help | grep -q -- "--allow-outside" || bad "--help does not describe --allow-outside"
if [ $fail -ne 0 ]; then echo "cli_paths_inside: FAILED"; exit 1; fi
echo "cli_paths_inside: names inside files stay in their folder unless --allow-outside"

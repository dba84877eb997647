#!/usr/bin/env bash
# Every subcommand's options go through getopt_long (cli/args.c; issue 14, item 5): the forms
# a user types must work the same in every command, and the traps of the hand-written loops
# that came before must stay fixed:
#   --opt=value and --opt value; "--" before a positional argument that begins with '-';
#   `cls help CMD`; "did you mean" for a mistyped option or command; "-res" (one dash);
#   -o naming a folder (resample, synth, export: FOLDER/STEM.EXT, not a hidden "dir/.ies");
#   an output name whose extension is another format's is refused (resample -o x.png wrote an
#   EXR named .png; export --to ies -o x.ldt); `--to ies,ldt -o x.ies` writes x.ies and x.ldt
#   (it wrote x.ies.ies and x.ies.ldt).
# usage: cli_args.sh CLS CORPUS_DIR TMPDIR
set -u
cls="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"; tmp="$3"
rm -rf "$tmp"; mkdir -p "$tmp"
fail=0
bad() { echo "FAILED: $*"; fail=1; }
# expect STATUS PATTERN CMD...: exit status and a pattern in stdout+stderr
expect() {
    local want="$1" pat="$2"; shift 2
    "$@" > "$tmp/out" 2>&1; local rc=$?
    if [ "$rc" -ne "$want" ]; then bad "$*: exit $rc, wanted $want: $(head -c 400 "$tmp/out")"; return; fi
    if [ -n "$pat" ] && ! grep -q -- "$pat" "$tmp/out"; then bad "$*: no '$pat' in: $(head -c 400 "$tmp/out")"; return; fi
    echo "ok: $* -> $rc"
}

"$cls" synth rays disk -n 3000 --seed 3 -o "$tmp/d.tm25ray" > /dev/null || bad "synth"
rays="$tmp/d.tm25ray"

# --opt=value, abbreviations, -oVALUE
expect 0 "grid 4,4,8,8" "$cls" resample "$rays" --res=4,4,8,8 --no-validate -o "$tmp/a.cls.exr"
expect 0 "grid 4,4,8,8" "$cls" resample "$rays" --res 4,4,8,8 --no-val "-o$tmp/b.cls.exr"
expect 0 "wrote 10 rays" "$cls" synth rays disk -n10 --seed=2 -o "$tmp/s.tm25ray"
# "--": a positional argument that begins with '-'
cp "$rays" "$tmp/-rays.tm25ray"
(cd "$tmp" && expect 0 "grid 4,4,8,8" "$cls" resample --res 4,4,8,8 --no-validate -o c.cls.exr -- -rays.tm25ray)
[ -f "$tmp/c.cls.exr" ] || bad "-- : c.cls.exr not written"
expect 2 "unknown option '-rays.tm25ray'" "$cls" resample -rays.tm25ray -o x.cls.exr
# help
expect 0 "usage: cls resample" "$cls" help resample
expect 0 "usage: cls info" "$cls" help info
expect 0 "usage: cls export" "$cls" help export
expect 2 "unknown command" "$cls" help nosuch
# did you mean
expect 2 "did you mean '--thickness'" "$cls" resample "$rays" --thicknes5 0 -o x.cls.exr
expect 2 "did you mean '--res' (two dashes)" "$cls" resample "$rays" -res 4,4,8,8 -o x.cls.exr
expect 2 "did you mean '--json'" "$cls" info --jsno "$rays"
expect 2 "did you mean 'resample'" "$cls" resampel "$rays"
expect 2 "did you mean '--plane'" "$cls" render lamp:disk --plnae z=0.3 -o "$tmp/p.csv"
expect 2 "ambiguous" "$cls" export x --p 4 --to ies -o y
expect 2 "needs a value" "$cls" resample "$rays" -o
expect 2 "takes no value" "$cls" info --json=yes "$rays"
expect 2 "is not for a scene" "$cls" render x.scene --plane z=1 -o "$tmp/i.png"
expect 2 "is not for a receiver plane" "$cls" render lamp:disk --gl --plane z=1 -o "$tmp/i.png"
# -o a folder
mkdir -p "$tmp/outdir"
expect 0 "outdir/d.cls.exr" "$cls" resample "$rays" --res 4,4,8,8 --no-validate -o "$tmp/outdir"
expect 0 "newdir/d.cls.exr" "$cls" resample "$rays" --res 4,4,8,8 --no-validate -o "$tmp/newdir/"
[ -f "$tmp/newdir/d.cls.exr" ] || bad "resample -o newdir/: not written"
expect 0 "" "$cls" synth rays parabolic -n 100 -o "$tmp/outdir/"
[ -f "$tmp/outdir/parabolic.tm25ray" ] || bad "synth -o outdir/: not written"
expect 0 "" "$cls" export "$tmp/a.cls.exr" --to ies -o "$tmp/exp/"
[ -f "$tmp/exp/a.ies" ] || bad "export -o exp/: exp/a.ies not written"
[ -e "$tmp/exp/.ies" ] && bad "export -o exp/ wrote a hidden exp/.ies"
# extensions that disagree with the format
expect 2 "ends in .png" "$cls" resample "$rays" --no-validate -o "$tmp/x.png"
[ -e "$tmp/x.png" ] && bad "resample -o x.png wrote x.png"
expect 2 "ends in .exr" "$cls" synth rays disk -n 10 -o "$tmp/x.exr"
expect 2 "none of the formats asked for" "$cls" export "$tmp/a.cls.exr" --to ies -o "$tmp/x.ldt"
[ -e "$tmp/x.ldt" ] && bad "export --to ies -o x.ldt wrote x.ldt"
# several formats, -o ending in one of them
expect 0 "" "$cls" export "$tmp/a.cls.exr" --to ies,ldt -o "$tmp/two.ies"
[ -f "$tmp/two.ies" ] && [ -f "$tmp/two.ldt" ] || bad "--to ies,ldt -o two.ies: two.ies and two.ldt not both written"
[ -e "$tmp/two.ies.ies" ] && bad "--to ies,ldt -o two.ies wrote two.ies.ies"
# one format, the name's case kept
expect 0 "" "$cls" export "$tmp/a.cls.exr" --to ies -o "$tmp/UP.IES"
[ -f "$tmp/UP.IES" ] || bad "--to ies -o UP.IES: not written as UP.IES"
# --allow-outside is the global option before "--" only
expect 2 "one input only" "$cls" resample "$rays" -o "$tmp/y.cls.exr" -- --allow-outside
if [ $fail -ne 0 ]; then echo "cli_args: FAILED"; exit 1; fi
echo "cli_args: every form and trap as documented"

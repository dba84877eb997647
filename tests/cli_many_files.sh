#!/usr/bin/env bash
# Several inputs per call (issue 11): cls info and cls validate take files and folders, report
# every input in order even after one fails, print one JSON line an input (each with its
# "file"), and exit with the worst status; a folder stands for its files of the command's kinds,
# to any depth, in path order, hidden entries skipped; a folder without any is a usage error.
# usage: cli_many_files.sh CLS CORPUS_DIR TMPDIR
set -u
cls="$1"; tmp="$3"
rm -rf "$tmp"; mkdir -p "$tmp/set/sub/deeper" "$tmp/set/.hidden" "$tmp/empty"
fail=0
bad() { echo "FAILED: $*"; fail=1; }

ies() { # a small valid IES file: $1 path, $2 candela at 0 degrees
    printf 'IESNA:LM-63-2002\n[TEST] many\nTILT=NONE\n1 1000 1 3 1 1 2 0.1 0.1 0\n1 1 10\n0 45 90\n0\n%s 100 0\n' "$2" > "$1"
}
ies "$tmp/set/b.ies" 300
ies "$tmp/set/sub/a.ies" 200
ies "$tmp/set/sub/deeper/c.IES" 100
ies "$tmp/set/.hidden/h.ies" 50
printf 'not a photometric file\n' > "$tmp/set/notes.txt"
printf 'IESNA:LM-63-2002\nTILT=NONE\n1 1000 1 3\n' > "$tmp/set/sub/truncated.ies"
"$cls" synth rays disk -n 1000 -o "$tmp/set/sub/r.tm25ray" > /dev/null || bad "synth rays"

# info of a folder: the four photometric files and the ray file, in path order
"$cls" info --json "$tmp/set" > "$tmp/out.json" 2> "$tmp/err"; rc=$?
cat "$tmp/out.json"
n=$(wc -l < "$tmp/out.json")
[ "$n" -eq 5 ] || bad "info of the folder: $n JSON lines, expected 5"
files=$(sed -n 's/^{"file":"\([^"]*\)".*/\1/p' "$tmp/out.json" | sed "s|$tmp/set/||" | tr '\n' ' ')
[ "$files" = "b.ies sub/a.ies sub/deeper/c.IES sub/r.tm25ray sub/truncated.ies " ] || bad "order or choice of files: $files"
[ $rc -eq 1 ] || bad "info with one bad file: exit status $rc, expected 1"
grep -q '"file":"'"$tmp"'/set/sub/truncated.ies","error":"' "$tmp/out.json" || bad "no error line for the bad file"
grep -q "truncated.ies" "$tmp/err" || bad "the bad file is not named on stderr"
[ "$(grep -c '"flux_lm"' "$tmp/out.json")" -eq 4 ] || bad "the good files after the bad one were not all reported"

# files and a missing one, text: every input reported, headed by its name
"$cls" info "$tmp/set/b.ies" "$tmp/nope.ies" "$tmp/set/sub/a.ies" > "$tmp/out.txt" 2> "$tmp/err"; rc=$?
[ $rc -eq 1 ] || bad "info with a missing file: exit status $rc, expected 1"
[ "$(grep -c '^  flux (table)' "$tmp/out.txt")" -eq 2 ] || bad "text: not both good files reported"
grep -q "^$tmp/nope.ies:" "$tmp/out.txt" || bad "text: no heading for the missing file"
grep -q "nope.ies" "$tmp/err" || bad "the missing file is not named on stderr"

# validate: a folder, JSON lines, the summary line in text mode
"$cls" validate --json "$tmp/set" > "$tmp/v.json" 2>/dev/null; rc=$?
[ "$(wc -l < "$tmp/v.json")" -eq 4 ] || bad "validate of the folder: $(wc -l < "$tmp/v.json") lines, expected 4 (.ies only)"
[ $rc -eq 1 ] || bad "validate with one bad file: exit status $rc"
[ "$(grep -c '"ok":true' "$tmp/v.json")" -eq 3 ] || bad "validate: not three good files"
"$cls" validate "$tmp/set/b.ies" "$tmp/set/sub/a.ies" > "$tmp/v.txt"; rc=$?
[ $rc -eq 0 ] || bad "validate of two good files: exit status $rc"
grep -q "^2 files: 0 with errors, 2 without" "$tmp/v.txt" || bad "validate: no summary line: $(tail -1 "$tmp/v.txt")"

# export: a folder to another folder, one JSON line an input; a bad input among them and two
# inputs of the same name (the second refused before it writes over the first's outputs)
"$cls" export "$tmp/set" --to ldt -o "$tmp/ldt" --json > "$tmp/e.json" 2> "$tmp/err"; rc=$?
cat "$tmp/e.json"
[ $rc -eq 1 ] || bad "export with one bad input: exit status $rc, expected 1"
[ "$(wc -l < "$tmp/e.json")" -eq 4 ] || bad "export: $(wc -l < "$tmp/e.json") JSON lines, expected 4"
outs=$(cd "$tmp/ldt" && ls | tr '\n' ' ')
[ "$outs" = "a.ldt b.ldt c.ldt " ] || bad "export wrote: $outs"
grep -q '"input":"'"$tmp"'/set/sub/truncated.ies","error":' "$tmp/e.json" || bad "export: no error line for the bad input"
"$cls" validate "$tmp/ldt" > /dev/null || bad "the exported EULUMDAT files do not validate"
cp "$tmp/set/b.ies" "$tmp/b2.ies"
"$cls" export "$tmp/ldt/b.ldt" "$tmp/set/b.ies" "$tmp/b2.ies" --to ies -o "$tmp/ies" --json > "$tmp/e2.json" 2> "$tmp/err"; rc=$?
[ $rc -eq 2 ] || bad "export of two inputs named b: exit status $rc, expected 2"
grep -q "b.ies: has the same name as $tmp/ldt/b.ldt" "$tmp/err" || bad "same-name message: $(cat "$tmp/err")"
[ "$(cd "$tmp/ies" && ls | tr '\n' ' ')" = "b.ies b2.ies " ] || bad "export of the same names wrote: $(ls "$tmp/ies")"
"$cls" export "$tmp/set/b.ies" "$tmp/set/sub/a.ies" --to ies -o "$tmp/b2.ies" > /dev/null 2> "$tmp/err"; rc=$?
[ $rc -eq 2 ] || bad "export of two inputs to a file: exit status $rc, expected 2"

# a folder with nothing of the kind: a usage error naming it
"$cls" info "$tmp/empty" > /dev/null 2> "$tmp/err"; rc=$?
[ $rc -eq 2 ] || bad "info of an empty folder: exit status $rc, expected 2"
grep -q "a folder without any .ies, .ldt, .tm25ray, .cls.exr file" "$tmp/err" || bad "empty folder message: $(cat "$tmp/err")"

if [ $fail -ne 0 ]; then echo "cli_many_files: FAILED"; exit 1; fi
echo "cli_many_files: every input reported, in order, with the worst exit status"

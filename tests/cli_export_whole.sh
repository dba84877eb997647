#!/usr/bin/env bash
# An export appears whole or not at all (issue 13, finding 4): its files are made in one
# temporary folder beside OUT and moved into place together. Here the TM-25 file of an
# ies+pbrt+tm25 export outgrows the file-size limit (as a full disk would stop it): the command
# exits 1 naming the file, and the folder holds exactly what it held before — the old OUT.ies
# unchanged, no OUT.pbrt, no OUT-goniometric.exr, no OUT-nearfield/, no temporary. Then the
# same export without the limit writes every file, replacing the old ones, and lists them all.
# usage: cli_export_whole.sh CLS CORPUS_DIR TMPDIR
set -u
cls="$1"; tmp="$3"
rm -rf "$tmp"; mkdir -p "$tmp/out"
fail=0
bad() { echo "FAILED: $*"; fail=1; }

"$cls" synth rays disk -n 20000 -o "$tmp/d.tm25ray" > /dev/null || bad "synth rays"
"$cls" resample "$tmp/d.tm25ray" -o "$tmp/d.cls.exr" --res 4,4,8,8 > /dev/null 2>&1 || bad "resample"
echo "an older export" > "$tmp/out/o.ies"
before=$(cd "$tmp/out" && ls -A | tr '\n' ' ')
( ulimit -f 2000; trap '' XFSZ
  "$cls" export "$tmp/d.cls.exr" --to ies,pbrt,tm25 --rays 1000000 --pbrt-res 16 --pbrt-near-res 8 -o "$tmp/out/o" --json \
      > "$tmp/stdout" 2> "$tmp/err" ); rc=$?
echo "export stopped by the file-size limit: exit $rc: $(cat "$tmp/err" | head -2)"
[ $rc -eq 1 ] || bad "exit status $rc, expected 1"
grep -q "o.tm25ray" "$tmp/err" || bad "the message does not name the file that failed"
after=$(cd "$tmp/out" && ls -A | tr '\n' ' ')
[ "$after" = "$before" ] || bad "the folder changed: before '$before', after '$after'"
[ "$(cat "$tmp/out/o.ies")" = "an older export" ] || bad "the old o.ies was replaced by a failed export"
find "$tmp" -name '*.tmp' | grep -q . && bad "temporaries left: $(find "$tmp" -name '*.tmp')"

"$cls" export "$tmp/d.cls.exr" --to ies,pbrt,tm25 --rays 1000 --pbrt-res 16 --pbrt-near-res 8 -o "$tmp/out/o" --json \
    > "$tmp/stdout" 2> "$tmp/err"; rc=$?
[ $rc -eq 0 ] || bad "the export without a limit: exit $rc: $(cat "$tmp/err")"
n=$(find "$tmp/out" -type f | wc -l)
echo "the whole export: $n files; written: $(cat "$tmp/stdout")"
for f in o.ies o.pbrt o-goniometric.exr o-nearfield.pbrt o.tm25ray; do
    [ -s "$tmp/out/$f" ] || bad "$f missing"
    grep -q "\"$tmp/out/$f\"" "$tmp/stdout" || bad "$f not in the written list"
done
grep -q "\"$tmp/out/o-nearfield/\"" "$tmp/stdout" || bad "o-nearfield/ not in the written list"
[ "$(ls "$tmp/out/o-nearfield" | wc -l)" -gt 0 ] || bad "no near-field images"
[ "$(head -c 5 "$tmp/out/o.ies")" = "IES:L" ] || bad "o.ies was not replaced"
find "$tmp" -name '*.tmp' | grep -q . && bad "temporaries left after success"

if [ $fail -ne 0 ]; then echo "cli_export_whole: FAILED"; exit 1; fi
echo "cli_export_whole: a failed export leaves the folder as it was; a complete one replaces all"

#!/bin/bash
# bench_mpi.sh CLS [RAYS] [SETDIR CALIBRATION]: the scaling table of docs/SCALE.md, for a cls
# built with -DCLS_MPI=ON. For `cls resample` of RAYS synthetic parabolic rays (default 10^7),
# of the camera set SETDIR when given (e.g. cls demo's parabolic-set with its calibration), and
# for `cls render` of examples/floor-wall.scene (320 x 240) lit by the rays' canned source:
# the wall time and the largest process's peak RSS (GNU time's %M of mpirun: its largest child)
#   one process, no launcher (OpenMP over every core);
#   mpirun -np 1 (Open MPI binds it to one core: OpenMP has one thread);
#   mpirun -np 2 (a core each, one thread each): against the row above, the scaling of the
#     processes alone, what more nodes of a cluster give;
#   mpirun -np 2 --bind-to none (each process's OpenMP takes every core: oversubscribed).
# Each result is checked against the one process's (tests/lf_diff's bound, cmp for images)
# when lf_diff sits beside CLS's build (build/tests/lf_diff).
set -u
cls=$1 rays=${2:-10000000} set=${3:-} calib=${4:-}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$cls" --version | grep -q "with MPI" || { echo "bench_mpi: $cls was built without MPI (-DCLS_MPI=ON)"; exit 1; }
mpirun=$(command -v mpirun) || { echo "bench_mpi: no mpirun (Debian's openmpi-bin)"; exit 1; }
lfdiff="$(dirname "$cls")/tests/lf_diff"
src=$(cd "$(dirname "$0")/.." && pwd)
echo "machine: $(nproc) cores; $(mpirun --version 2> /dev/null | head -1)"
# row LABEL OUT CHECK CMD...: runs CMD, prints wall and RSS, checks OUT against the first row's
row() {
    local label=$1 out=$2 ref=$3; shift 3
    /usr/bin/time -f "%e %M" -o "$tmp/time" "$@" > /dev/null 2> "$tmp/err" || { echo "  $label: FAILED"; tail -3 "$tmp/err"; return; }
    read -r wall rss < "$tmp/time"
    local same=""
    if [ -n "$ref" ] && [ "$ref" != "$out" ]; then
        case "$out" in
        *.cls.exr) [ -x "$lfdiff" ] && same="; vs one process: $("$lfdiff" "$ref" "$out" | sed 's/^lf_diff: //')" ;;
        *) cmp -s "$ref" "$out" && same="; the same bytes as one process" || same="; DIFFERS from one process" ;;
        esac
    fi
    printf '  %-34s %7.2f s  %6.0f MiB%s\n' "$label" "$wall" "$((rss / 1024))" "$same"
}
table() { # NAME EXT CMD-ARGS... (the output is -o $tmp/NAME.N.EXT)
    local name=$1 ext=$2; shift 2
    echo "$name:"
    row "one process" "$tmp/$name.0.$ext" "" "$cls" "$@" -o "$tmp/$name.0.$ext" --quiet
    row "mpirun -np 1 (a core)" "$tmp/$name.1.$ext" "$tmp/$name.0.$ext" \
        "$mpirun" --allow-run-as-root -np 1 "$cls" "$@" -o "$tmp/$name.1.$ext" --quiet
    row "mpirun -np 2 (a core each)" "$tmp/$name.2.$ext" "$tmp/$name.0.$ext" \
        "$mpirun" --allow-run-as-root --oversubscribe -np 2 "$cls" "$@" -o "$tmp/$name.2.$ext" --quiet
    row "mpirun -np 2 --bind-to none" "$tmp/$name.3.$ext" "$tmp/$name.0.$ext" \
        "$mpirun" --allow-run-as-root --oversubscribe --bind-to none -np 2 "$cls" "$@" -o "$tmp/$name.3.$ext" --quiet
}
"$cls" synth rays parabolic -n "$rays" -o "$tmp/p.tm25ray" --quiet || exit 1
cat "$tmp/p.tm25ray" > /dev/null # into the page cache
table "resample, $rays rays" cls.exr resample "$tmp/p.tm25ray"
if [ -n "$set" ]; then
    table "resample, the set $(basename "$set")" cls.exr resample "$set" ${calib:+--calibration "$calib"}
fi
table "render floor-wall.scene 320x240" exr render "$src/examples/floor-wall.scene" --light "$tmp/resample, $rays rays.0.cls.exr" \
    --pixels 320x240

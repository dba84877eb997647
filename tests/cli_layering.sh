#!/usr/bin/env bash
# docs/ARCHITECTURE.md §2: which module may include which. The stage modules acquire/,
# calibrate/, resample/, photometry/, export/ and render/ include only core's headers and
# their own, never each other; generators/ adds acquire (the files it writes); verify/ adds
# acquire, photometry and generators (the sources it reads); view/ (the browser viewer) includes
# only core, taking what the command opened; cluster/ (the MPI adapter) only core; core includes no module.
# (Run by ctest like the other tests/cli_*.sh; the arguments are not needed here.)
set -u
root="$(cd "$(dirname "$0")/.." && pwd)"
bad=0
allowed() { # module -> the other modules' public headers it may include
    case "$1" in
        generators) echo "cls_acquire.h" ;;
        verify) echo "cls_acquire.h cls_photometry.h cls_generators.h" ;;
        *) echo "" ;;
    esac
}
for mod in acquire calibrate resample photometry export render generators verify view cluster; do
    own="cls_${mod}.h"
    ok=" $(allowed "$mod") "
    for f in "$root/$mod"/*.c "$root/$mod"/*.cpp "$root/$mod"/*.h; do
        [ -e "$f" ] || continue
        while IFS= read -r inc; do
            if [ "$inc" = "$own" ] || [ -e "$root/$mod/$inc" ] || [ -e "$root/core/$inc" ]; then continue; fi
            case "$ok" in *" $inc "*) continue ;; esac
            echo "layering: ${f#$root/} includes \"$inc\" (a header $mod may not include)"; bad=1
        done < <(sed -n 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*"\([^"]*\)".*/\1/p' "$f")
    done
done
# core includes no module header
for f in "$root"/core/*.c "$root"/core/*.h; do
    while IFS= read -r inc; do
        [ -e "$root/core/$inc" ] && continue
        echo "layering: ${f#$root/} (core) includes \"$inc\", which is not core's"; bad=1
    done < <(sed -n 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*"\([^"]*\)".*/\1/p' "$f")
done
if [ $bad -ne 0 ]; then echo "layering: FAILED"; exit 1; fi
echo "layering: every module includes only what docs/ARCHITECTURE.md §2 allows"

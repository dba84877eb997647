#!/usr/bin/env bash
# docs/ARCHITECTURE.md §2: the modules acquire/, calibrate/, resample/, photometry/, export/ and render/ include only
# core's header, their own public header and their own internal headers; never each other.
# (Run by ctest like the other tests/cli_*.sh; the arguments are not needed here.)
set -u
root="$(cd "$(dirname "$0")/.." && pwd)"
bad=0
for mod in acquire calibrate resample photometry export render; do
    own="cls_${mod}.h"
    for f in "$root/$mod"/*.c "$root/$mod"/*.cpp "$root/$mod"/*.h; do
        [ -e "$f" ] || continue
        while IFS= read -r inc; do
            case "$inc" in
                cls_core.h|"$own"|internal_*.h|lamp_internal.h) ;;
                *) if [ -e "$root/$mod/$inc" ]; then :; else
                       echo "layering: ${f#$root/} includes \"$inc\" (another module's header)"; bad=1; fi ;;
            esac
        done < <(sed -n 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*"\([^"]*\)".*/\1/p' "$f")
    done
done
# core includes no module header
for f in "$root"/core/*.c "$root"/core/*.h; do
    if grep -qE '#[[:space:]]*include[[:space:]]*"cls_(acquire|calibrate|resample|photometry|export|render)\.h"' "$f"; then
        echo "layering: ${f#$root/} (core) includes a module header"; bad=1
    fi
done
if [ $bad -ne 0 ]; then echo "layering: FAILED"; exit 1; fi
echo "layering: every module includes only core and itself"

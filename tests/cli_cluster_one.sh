#!/bin/bash
# cli_cluster_one.sh CLS CORPUS TMP: a cls built without MPI (the default; docs/SCALE.md) that
# mpirun starts as one of several processes refuses to run, exit 2, rather than do the whole
# job N times into one file: the heavy commands (cluster_one.c) and the light ones (main.c).
# The environment is the one Open MPI's launcher sets. Skipped in the MPI build (there
# tests/mpi_run.sh runs the real thing under mpirun).
set -u
cls=$1 tmp=$3
rm -rf "$tmp"; mkdir -p "$tmp"
if "$cls" --version | grep -q "with MPI"; then echo "built with MPI: tests/mpi_run.sh covers it; skipped"; exit 77; fi
fail=0
"$cls" synth rays disk -n 20000 -o "$tmp/d.tm25ray" --quiet || { echo "FAIL: synth"; exit 1; }
OMPI_COMM_WORLD_SIZE=2 OMPI_COMM_WORLD_RANK=0 "$cls" resample "$tmp/d.tm25ray" -o "$tmp/d.cls.exr" 2> "$tmp/err"; rc=$?
if [ $rc -ne 2 ] || [ -e "$tmp/d.cls.exr" ] || ! grep -q "built without MPI" "$tmp/err"; then
    echo "FAIL: resample as one of 2 processes: exit $rc"; cat "$tmp/err"; fail=1
else echo "resample as one of 2: exit 2, no file: $(head -c 120 "$tmp/err")"; fi
PMI_SIZE=3 "$cls" render examples.scene --pixels 8x8 -o "$tmp/r.exr" 2> "$tmp/err"; rc=$?
[ $rc -eq 2 ] && [ ! -e "$tmp/r.exr" ] && grep -q "built without MPI" "$tmp/err" || { echo "FAIL: render under PMI_SIZE=3: exit $rc"; cat "$tmp/err"; fail=1; }
OMPI_COMM_WORLD_SIZE=2 OMPI_COMM_WORLD_RANK=0 "$cls" info "$tmp/d.tm25ray" > "$tmp/out" 2> "$tmp/err"; rc=$?
[ $rc -eq 2 ] && [ ! -s "$tmp/out" ] && grep -q "runs as one process" "$tmp/err" || { echo "FAIL: info as one of 2: exit $rc"; cat "$tmp/err"; fail=1; }
OMPI_COMM_WORLD_SIZE=2 OMPI_COMM_WORLD_RANK=1 "$cls" info "$tmp/d.tm25ray" > "$tmp/out" 2> "$tmp/err"; rc=$?
[ $rc -eq 2 ] && [ ! -s "$tmp/out" ] && [ ! -s "$tmp/err" ] || { echo "FAIL: info as process 1 of 2: exit $rc (process 1 should print nothing)"; cat "$tmp/err"; fail=1; }
# one process under the launcher is one process: it runs
OMPI_COMM_WORLD_SIZE=1 "$cls" info "$tmp/d.tm25ray" > /dev/null || { echo "FAIL: info as the one of 1 process"; fail=1; }
OMPI_COMM_WORLD_SIZE=1 "$cls" resample "$tmp/d.tm25ray" -o "$tmp/d1.cls.exr" --quiet || { echo "FAIL: resample as the one of 1"; fail=1; }
[ $fail -eq 0 ] && echo "cli_cluster_one: passed"
exit $fail

#!/bin/sh
# Two builds side by side on one command, in alternated runs (A, B, A, B, ...), so that both
# see the same stretches of a noisy machine.
#
#   scripts/bench_ab.sh PAIRS THREADS BINARY_A BINARY_B [GENERATE ARGS ...]
#
# e.g. the tenth session's simplify figures, a build copied aside against this checkout's:
#   scripts/bench_ab.sh 4 2 /work/bench/porospline.b9f target/release/porospline \
#       --from ../shared/data/balljoint.tdf --resolution 100 --voxel 0 --simplify
#
# Each run writes a new STL and report in a temporary directory (removed at the end), with
# RAYON_NUM_THREADS=THREADS. Prints one line per run (binary, wall seconds, user seconds), then
# each binary's means. Not part of `cargo test`; the figures drift with the machine's load.
set -eu
[ $# -ge 4 ] || { sed -n 2,14p "$0" >&2; exit 2; }
pairs=$1 threads=$2 a=$3 b=$4
shift 4
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
i=0
while [ "$i" -lt "$pairs" ]; do
    for bin in "$a" "$b"; do
        rm -rf "$tmp/run" && mkdir "$tmp/run"
        RAYON_NUM_THREADS=$threads /usr/bin/time -f "$bin %e %U" -o "$tmp/time" \
            "$bin" generate "$@" -o "$tmp/run/m.stl" --report "$tmp/run/r.json" >/dev/null 2>&1
        cat "$tmp/time"
    done
    i=$((i + 1))
done | awk '{ print; s[$1] += $2; u[$1] += $3; n[$1]++ }
    END { for (k in s) printf "%s: mean %.2f s, user %.2f s, %d runs\n", k, s[k] / n[k], u[k] / n[k], n[k] }'

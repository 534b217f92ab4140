#!/bin/sh
# The whole command at growing grids, side by side in one run (issue 11): wall time, peak
# memory (GNU time's maximum resident set), held in memory against streamed, one thread
# against all, `dd` writing as many bytes to the same disk, and the per-stage split from the
# report.
#
#   scripts/bench_scale.sh [N ...]        (default: 100 200; needs ../shared/data/balljoint.tdf)
#
# Environment: MODES (default "held streamed"; held is --memory-budget 64T, streamed 0),
# THREADS (default "1 0"; 0 is all cores), DIR (where the files go; default a temporary folder
# beside the repository, on disk: tmpfs would hold the files in memory).
#
# Prints one line per run: grid, mode, threads, seconds, peak MiB, triangles, bytes, the ratio
# to dd, dd's seconds, and the seconds of sampling+extraction, mapping, the check and writing.
# Before and after, how fast the machine hands out fresh memory (scripts/fresh_memory.py, on
# standard error). Not part of `cargo test`; the figures drift with the machine's load.
#
# Every run and every dd starts after a `sync`, so that none waits for the last one's dirty
# pages or freed blocks (this disk is mounted with `discard`). dd runs DD_RUNS times (default
# 3) after each run and the ratio is to its median, printed as dd_s: on one machine here the
# same dd (663 MB, fsync) took 0.21-0.25 s or 1.1-1.9 s. The median takes out a stray dd, not
# that: the three after one run mostly agree while the next run's may have the other speed
# (0.31 and 0.37 s beside the held rows of one block, 1.01 and 1.11 s beside the streamed),
# so read vs_dd with dd_s beside it.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
bin="$here/target/release/porospline"
tdf="$here/../shared/data/balljoint.tdf"
[ -x "$bin" ] || (cd "$here" && cargo build --release -q)
[ -f "$tdf" ] || { echo "needs $tdf" >&2; exit 1; }
tmp=$(mktemp -d "${DIR:-$here/..}/bench_scale.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
sizes=${*:-100 200}
python3 "$here/scripts/fresh_memory.py" >&2
printf '%-5s %-8s %-7s %8s %9s %10s %12s %6s %6s  %s\n' grid mode threads seconds peak_MiB triangles bytes vs_dd dd_s 'extract map check write'
for n in $sizes; do
    for mode in ${MODES:-held streamed}; do
        budget=64T
        [ "$mode" = streamed ] && budget=0
        for threads in ${THREADS:-1 0}; do
            out="$tmp/b.stl"
            rm -f "$out"
            sync
            env RAYON_NUM_THREADS=$threads /usr/bin/time -f '%e %M' -o "$tmp/time" \
                "$bin" generate --from "$tdf" --resolution "$n" --voxel 0 -q -o "$out" \
                --report "$tmp/r.json" --memory-budget "$budget"
            set -- $(cat "$tmp/time")
            secs=$1
            mib=$(( $2 / 1024 ))
            bytes=$(stat -c %s "$out")
            tris=$(( (bytes - 84) / 50 ))
            split=$(python3 -c "import json; s=json.load(open('$tmp/r.json'))['seconds']; print('%.2f %.2f %.2f %.2f' % (s['sample'] + s['extract'], s['map'], s['check'], s['write']))")
            rm -f "$out"
            dds=""
            k=0
            while [ $k -lt "${DD_RUNS:-3}" ]; do
                k=$((k + 1))
                sync
                start=$(date +%s.%N)
                dd if=/dev/zero of="$tmp/dd" bs=1M count=$(( bytes / 1048576 + 1 )) conv=fsync status=none
                end=$(date +%s.%N)
                rm -f "$tmp/dd"
                dds="$dds $(echo "$end - $start" | bc -l)"
            done
            dd_s=$(python3 -c "import statistics, sys; print('%.3f' % statistics.median(map(float, sys.argv[1:])))" $dds)
            ratio=$(echo "$secs / $dd_s" | bc -l)
            t=$threads
            [ "$t" = 0 ] && t=all
            printf '%-5s %-8s %-7s %8s %9s %10s %12s %6.1f %6s  %s\n' "$n" "$mode" "$t" "$secs" "$mib" "$tris" "$bytes" "$ratio" "$dd_s" "$split"
        done
    done
done
python3 "$here/scripts/fresh_memory.py" >&2

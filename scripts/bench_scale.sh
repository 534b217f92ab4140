#!/bin/sh
# The whole command at growing grids, side by side in one run (issue 11's baseline): wall time
# and peak memory (GNU time's maximum resident set), one thread against all, and `dd` writing
# as many bytes to the same disk.
#
#   scripts/bench_scale.sh [N ...]        (default: 100 200; needs ../shared/data/balljoint.tdf)
#
# Prints one line per run: grid, threads, seconds, peak MiB, triangles, bytes, and the ratio
# to dd. Not part of `cargo test`; the figures drift with the machine's load.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
bin="$here/target/release/porospline"
tdf="$here/../shared/data/balljoint.tdf"
[ -x "$bin" ] || (cd "$here" && cargo build --release -q)
[ -f "$tdf" ] || { echo "needs $tdf" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sizes=${*:-100 200}
printf '%-6s %-7s %8s %9s %10s %12s %8s\n' grid threads seconds peak_MiB triangles bytes vs_dd
for n in $sizes; do
    for threads in 1 0; do
        out="$tmp/b.stl"
        rm -f "$out"
        env RAYON_NUM_THREADS=$threads /usr/bin/time -f '%e %M' -o "$tmp/time" \
            "$bin" generate --from "$tdf" --resolution "$n" --voxel 0 -q -o "$out" \
            --report "$tmp/r.json"
        set -- $(cat "$tmp/time")
        secs=$1
        mib=$(( $2 / 1024 ))
        bytes=$(stat -c %s "$out")
        tris=$(( (bytes - 84) / 50 ))
        rm -f "$out"
        start=$(date +%s.%N)
        dd if=/dev/zero of="$tmp/dd" bs=1M count=$(( bytes / 1048576 + 1 )) conv=fsync status=none
        end=$(date +%s.%N)
        rm -f "$tmp/dd"
        ratio=$(echo "$secs / ($end - $start)" | bc -l)
        [ "$threads" = 0 ] && threads=all
        printf '%-6s %-7s %8s %9s %10s %12s %8.1f\n' "$n" "$threads" "$secs" "$mib" "$tris" "$bytes" "$ratio"
    done
done

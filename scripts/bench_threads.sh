#!/bin/sh
# Two threads against one (issue 11 asks 1.7x at 200^3): the whole default command with the
# measure, in alternated pairs (two threads, then one, then the next build), so that both
# counts and all builds see the same stretches of a noisy machine.
#
#   scripts/bench_threads.sh [PAIRS [N [BINARY ...]]]   (default: 10 pairs, 200^3, this
#                                                        checkout's release build)
#
# Several binaries (say an older build copied aside) are alternated pair by pair. Each run
# writes a new file: the old output is removed first, outside the timing, because replacing a
# file frees the old one's blocks inside the run, which on a disk mounted with `discard` took
# 0.3-0.5 s for a 663 MB STL here (a file system's cost, the same on any thread count). Set
# OVERWRITE=1 to time the runs replacing their output instead.
#
# Prints one line per run (binary, threads, seconds, peak MiB, CPU %), then per binary the
# medians and the sorted ratios of each pair; before and after, how fast the machine hands out
# fresh memory (scripts/fresh_memory.py, on standard error). Needs ../shared/data/balljoint.tdf
# and python3.
# Not part of `cargo test`; the figures drift with the machine's load.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
tdf="$here/../shared/data/balljoint.tdf"
[ -f "$tdf" ] || { echo "needs $tdf" >&2; exit 1; }
pairs=${1:-10}
n=${2:-200}
[ $# -gt 2 ] && shift 2 || set -- "$here/target/release/porospline"
[ -x "$1" ] || (cd "$here" && cargo build --release -q)
tmp=$(mktemp -d "${DIR:-$here/..}/bench_threads.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
log="$tmp/log"
python3 "$here/scripts/fresh_memory.py" >&2
i=0
while [ $i -lt "$pairs" ]; do
    i=$((i + 1))
    k=0
    for bin in "$@"; do
        k=$((k + 1))
        for threads in 2 1; do
            out="$tmp/b$k.stl"
            [ "${OVERWRITE:-0}" = 1 ] || rm -f "$out"
            sync
            env RAYON_NUM_THREADS=$threads /usr/bin/time -f '%e %M %U %S' -o "$tmp/time" \
                "$bin" generate --from "$tdf" --resolution "$n" -q -o "$out" \
                --report "$tmp/r.json" >/dev/null
            line=$(python3 -c "
e, m, u, s = map(float, open('$tmp/time').read().split())
print('%d %d %.2f %d %d' % ($k, $threads, e, m / 1024, round((u + s) / e * 100)))")
            echo "$line" >>"$log"
            echo "$bin $line"
        done
    done
done
python3 "$here/scripts/fresh_memory.py" >&2
python3 - "$log" "$@" <<'EOF'
import sys, statistics as st
log, bins = sys.argv[1], sys.argv[2:]
runs = {}
for l in open(log):
    k, t, e, _, _ = l.split()
    runs.setdefault(int(k), {}).setdefault(int(t), []).append(float(e))
for k, r in sorted(runs.items()):
    ratios = sorted(a / b for a, b in zip(r[1], r[2]))
    print(f"{bins[k - 1]}: {len(ratios)} pairs, two threads {st.median(r[2]):.2f} s, "
          f"one {st.median(r[1]):.2f} s (medians); ratio median {st.median(ratios):.2f}x, "
          f"{sum(x < 1.7 for x in ratios)} under 1.7x")
    print("  ratios: " + " ".join(f"{x:.2f}" for x in ratios))
EOF

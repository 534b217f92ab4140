#!/bin/bash
# The README's simplification table: for each design, `generate --simplify --voxel 0` at the
# default tolerance, the triangles kept and the volume change from the command's output, and
# the seconds spent simplifying.
#
# usage: scripts/simplify_table.sh [BIN] [EDGE_DIR]
#   BIN       the porospline binary (default target/release/porospline)
#   EDGE_DIR  a folder with ball.stl (a 12 mm ball) and hollow.stl (a hollow ball) for the
#             infill rows; rows whose part is missing are skipped
# needs ../shared/data/balljoint.tdf and tooth.tdf (rows skipped without them)
#
# CHECK=1 also makes each design unsimplified and adds the distance both ways, in tolerances,
# measured by scripts/check_simplify.py (trimesh, and pymeshlab's Hausdorff distance over
# 2 M samples when pymeshlab is installed): whole vertices to the simplified surface, and
# the simplified surface back to the whole (sampled, the farthest and how many past 1 tol).
set -u
HERE=$(cd "$(dirname "$0")" && pwd)
B=${1:-target/release/porospline}
EDGE=${2:-/work/edge}
DATA=../shared/data
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
run() {
    name=$1
    shift
    out=$("$B" generate "$@" --simplify --voxel 0 --out "$OUT/t.stl" --report "$OUT/r.json" 2>&1 |
        grep -E "^simplified|^seconds")
    kept=$(echo "$out" | grep simplified | sed -E 's/.*\(([0-9.]+%)\).*volume ([-+0-9.]+%).*/\1, \2/')
    secs=$(echo "$out" | grep seconds | sed -E 's/.*simplify ([0-9.]+).*/\1 s/')
    if [ "${CHECK:-0}" = 1 ]; then
        "$B" generate "$@" --voxel 0 -q --out "$OUT/w.stl" || return
        tol=$(python3 -c "import json; print(json.load(open('$OUT/r.json'))['simplify']['tolerance'])")
        both=$(python3 "$HERE/check_simplify.py" "$OUT/w.stl" "$OUT/t.stl" "$tol" |
            sed -nE 's/^(whole vertices|simplified surface|dense).*\(([0-9.]+) tol.*/\2/p' | paste -sd/)
        echo "| $name | $kept | $secs | $both |"
    else
        echo "| $name | $kept | $secs |"
    fi
}
if [ "${CHECK:-0}" = 1 ]; then
    echo "| design | triangles kept, volume change | simplifying | whole -> simplified / back (trimesh) / back (pymeshlab), tol |"
    echo "|---|---|---|---|"
else
    echo "| design | triangles kept, volume change | simplifying |"
    echo "|---|---|---|"
fi
[ -f $DATA/balljoint.tdf ] && run "balljoint 100^3" --from $DATA/balljoint.tdf --resolution 100
[ -f $DATA/tooth.tdf ] && run "tooth" --from $DATA/tooth.tdf
for t in "g sheet 0.8" "p sheet 0.8" "d pore 0.6" "iwp pore 0.6" "d sheet 0.6" "d sheet 0.8"; do
    set -- $t
    run "$t, 20 mm box, 4 cells" --tbss box:20,20,20 --cells 4 --tpms $1 --structure $2 --porosity $3
done
[ -f "$EDGE/ball.stl" ] && run "g pore 0.7 infill, ball" --mesh "$EDGE/ball.stl" --cell-size 4 --tpms g --structure pore --porosity 0.7
[ -f "$EDGE/ball.stl" ] && run "d sheet 0.8 infill, ball" --mesh "$EDGE/ball.stl" --cell-size 4 --tpms d --structure sheet --porosity 0.8
[ -f "$EDGE/hollow.stl" ] && run "d sheet 0.8 infill, hollow ball" --mesh "$EDGE/hollow.stl" --cell-size 4 --tpms d --structure sheet --porosity 0.8
exit 0

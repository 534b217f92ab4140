#!/usr/bin/env bash
# Runs the same commands through two porospline binaries and compares what they print and
# write (reports without their timings, meshes and TDF files byte for byte): for refactors
# that must not change results.
#
#   scripts/compare_outputs.sh OLD_BINARY NEW_BINARY [SHARED_DATA_DIR]
#
# Prints one line per command, "same" or "DIFFERS" with a diff, and exits 1 if any differs.
set -uo pipefail
# Absolute paths: every command runs in a folder of its own.
old=$(realpath "$1")
new=$(realpath "$2")
data=$(realpath "${3:-$(dirname "$0")/../../shared/data}")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
status=0

# Strips what may change between runs: timings and file names.
normalize() {
  python3 -c '
import json, sys
text = sys.stdin.read()
try:
    d = json.loads(text)
except ValueError:
    import re
    print(re.sub(r"seconds .*|\bin [0-9.]+ s\b", "", text))
    sys.exit()
def strip(x):
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if k not in ("seconds",)}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x
print(json.dumps(strip(d), indent=1, sort_keys=True))
'
}

# run NAME ARGS...: runs both binaries in their own folders, compares stdout and every file.
run() {
  local name=$1
  shift
  for side in old new; do
    mkdir -p "$work/$side/$name"
    local bin=$old
    [ "$side" = new ] && bin=$new
    (cd "$work/$side/$name" && "$bin" "$@" > stdout.txt 2> stderr.txt)
    echo $? > "$work/$side/$name/status.txt"
  done
  local same=1
  for f in "$work/old/$name"/*; do
    local base
    base=$(basename "$f")
    [ "$base" = stderr.txt ] && continue
    local g="$work/new/$name/$base"
    case "$base" in
      *.json|stdout.txt)
        if ! diff <(normalize < "$f") <(normalize < "$g") > "$work/diff.txt"; then
          same=0
          echo "  $base:"; head -20 "$work/diff.txt"
        fi ;;
      *)
        if ! cmp -s "$f" "$g"; then
          same=0
          echo "  $base differs ($(stat -c %s "$f") vs $(stat -c %s "$g") bytes)"
        fi ;;
    esac
  done
  if [ $same = 1 ]; then echo "same     $name"; else echo "DIFFERS  $name"; status=1; fi
}

run tpms-list tpms list
run tpms-curves tpms curves --json
run tpms-curves-sheet tpms curves --structure sheet --tpms g,neovius --steps 9
run tpms-derive tpms derive --samples 24 --steps 120
run default generate --report r.json
run default-ply generate --out s.ply --param-out p.ply --report r.json
run fig17 generate --tbss tube --tpms p --cells 2,6,2 --tdf-function "abs(u-v)+abs(v-w)+abs(u-w)" --save-tdf f.tdf --report r.json --resolution 30,90,30
run fig17-plain generate --tbss tube --tpms p --cells 2,6,2 --tdf-function "abs(u-v)+abs(v-w)+abs(u-w)" --tdf-fit lspia --report r.json --resolution 24
run fill generate --tbss tube --tdf-fill mean --tpms d --cells 2,6,2 --save-tdf t.tdf --report r.json --resolution 24,72,24
run layers generate --tdf-layers "w=-0.4,0,0.4" --report r.json --resolution 20,80,20
run porosity generate --tbss box:20,20,20 --tpms p --structure pore --porosity "0.3 + 0.4*w" --report r.json --resolution 32
run porosity-constant generate --tbss box:20,20,20 --tpms g --cells 4 --porosity 0.7 --report r.json --resolution 32
run expr-save generate --tbss ball --tpms iwp --structure rod --cells 3 --threshold "1.5*u-0.5" --resolution 32 --save-tdf e.tdf --out e.3mf
run tdf-build tdf build --tbss tube --tpms g --structure sheet --tdf-fill mean --out t.tdf
run tbss-info tbss info tube --json
if [ -f "$data/balljoint.tdf" ]; then
  run ball-info tbss info "$data/balljoint.tdf" --json
  run ball-tdf-info tdf info "$data/balljoint.tdf"
  run ball-generate generate --from "$data/balljoint.tdf" --resolution 48 --report r.json --out b.stl
  run tooth-fragments generate --from "$data/tooth.tdf" --resolution 40 --drop-fragments --report r.json --out t.ply
  run ball-modify tdf modify "$data/balljoint.tdf" --box 0,0.3,0,1,0,1 --value 0.6 --out m.tdf
fi
exit $status

#!/usr/bin/env bash
# Multi-hop under the radio, zenoh peers against zenoh routers (docs/benchmarks.md "Multi-hop under the
# radio"): 6 drones in network namespaces at each radio range, map, seed and --zenoh-mode, then the table
# (scripts/multihop-table.py). Needs root and the release binaries.
#
#   sudo scripts/multihop.sh [OUT] [SEEDS] [RANGES] [MAPS] [MODES]
#     defaults: out/multihop, "1 2 3 4 5", "3 5", "seed-default-30x30 seed-early-30x30", "peer router"
#
# Each mission is `swarm-lab launch --netns --agents 6 --radio-range R --heatmap benchmarks/heldout/MAP.csv
# --seed S --zenoh-mode M --tick-ms 100 --timeout-s 150 --json`, its summary in OUT/M-R-MAP-S.json and its
# launch directory (the radio's per-change latencies) in OUT/M-R-MAP-S/. LOCK=FILE runs each mission under
# `flock FILE` (the shared measurement lock), and records the 1-minute load average at its start in
# OUT/M-R-MAP-S.load. A mission already written is skipped (delete it to run it again).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out=${1:-out/multihop}
seeds=${2:-"1 2 3 4 5"}
ranges=${3:-"3 5"}
maps=${4:-"seed-default-30x30 seed-early-30x30"}
modes=${5:-"peer router"}
lab="${CARGO_TARGET_DIR:-$root/target}/release/swarm-lab"
[ -x "$lab" ] || { echo "multihop: no $lab (cargo build --release)" >&2; exit 2; }
mkdir -p "$out"
for r in $ranges; do
  for map in $maps; do
    for s in $seeds; do
      # The two modes of one seed back to back, so both see about the same machine.
      for m in $modes; do
        name="$m-$r-$map-$s"
        [ -s "$out/$name.json" ] && continue
        rm -rf "${out:?}/$name"
        mkdir -p "$out/$name"
        lock=()
        [ -n "${LOCK:-}" ] && lock=(flock "$LOCK")
        rc=0
        "${lock[@]}" bash -c 'cut -d" " -f1 /proc/loadavg >"$1"; shift; exec "$@"' _ "$out/$name.load" \
          "$lab" launch --netns --agents 6 --radio-range "$r" --heatmap "$root/benchmarks/heldout/$map.csv" \
          --seed "$s" --zenoh-mode "$m" --tick-ms 100 --timeout-s 150 --json --dir "$out/$name" \
          --report "$out/$name.json" >"$out/$name/stdout" 2>"$out/$name/stderr" || rc=$?
        echo "$name: exit $rc, load $(cat "$out/$name.load")"
      done
    done
  done
done
python3 "$root/scripts/multihop-table.py" "$out"

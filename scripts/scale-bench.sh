#!/usr/bin/env bash
# Flat peer mesh against zenoh routers (docs/benchmarks.md "Routers", docs/scale.md): one mission per
# swarm size and topology on benchmarks/heldout/ring-128.csv, ticks slowed to TICK_MS. Writes
# OUT/N.flat.json and OUT/N.routers-K.json (OUT default out/scale) and prints a Markdown table. Runs one mission at
# a time. Usage: [TICK_MS=500] [ROUTERS=2] scripts/scale-bench.sh [SIZES]   (default "16 32 64");
# FLAT=0 skips the flat-mesh runs; TIMEOUT_S (default 900) bounds each launch.
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-16 32 64}
tick=${TICK_MS:-500}
routers=${ROUTERS:-2}
lab=${SWARM_LAB:-target/release/swarm-lab}
out=${OUT:-out/scale}
mkdir -p "$out"
for n in $sizes; do
  topologies="routers-$routers"
  [ "${FLAT:-1}" = 1 ] && topologies="flat $topologies"
  for t in $topologies; do
    extra=()
    [ "$t" = flat ] || extra=(--routers "$routers")
    echo "$(date -u +%H:%M:%S) N=$n $t, load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
    "$lab" launch --agents "$n" --heatmap benchmarks/heldout/ring-128.csv --tick-ms "$tick" \
      --timeout-s "${TIMEOUT_S:-900}" --json "${extra[@]}" >"$out/$n.$t.json" 2>/dev/null || true
  done
done
echo "| drones | topology | success | rounds to target | bytes/drone/tick | CPU/drone (% core) | routers' CPU per drone | propagation p50 / p99 ms | slowest drone ready s | wall s |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for n in $sizes; do
  for f in "$out/$n.flat.json" "$out/$n.routers-$routers.json"; do
    [ -s "$f" ] || continue
    jq -r '
      def r(k): if . == null then "-" else (. * k | round / k | tostring) end;
      [(.agents|tostring), (if .routers then "\(.routers) routers" else "flat mesh" end),
       (.success|tostring), (.rounds_to_target // "-" | tostring),
       (.bytes_per_drone_per_tick | r(1)), ((.cpu_per_drone // null) | if . then . * 100 else . end | r(100)),
       (if .router_cpu then (.router_cpu / .agents * 100 | r(100) | tostring) + "%" else "-" end),
       "\(.latency_p50_ms | r(10)) / \(.latency_p99_ms | r(10))",
       ((.ready_ms_max // null) | if . then . / 1000 else . end | r(10)), (.wall_s | r(1))]
      | "| " + join(" | ") + " |"' "$f"
  done
done

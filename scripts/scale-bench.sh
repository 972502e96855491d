#!/usr/bin/env bash
# Flat peer mesh against zenoh routers (docs/benchmarks.md "Routers", docs/scale.md): one mission per
# swarm size and topology on benchmarks/heldout/ring-128.csv (MAP overrides), ticks slowed to TICK_MS.
# Writes OUT/N.flat.json and OUT/N.routers-K.json (OUT default out/scale) and prints a Markdown table.
# Runs one mission at a time; LOCK=FILE runs each under `flock FILE` (a machine shared with other
# measurements); the load average once the lock is held is printed and kept in OUT/N.TOPOLOGY.log.
# Usage: [TICK_MS=500] [ROUTERS=2] [TILE_CELLS=T] scripts/scale-bench.sh [SIZES] (default "16 32 64");
# FLAT=0 skips the flat-mesh runs, ROUTED=0 the routed ones; TIMEOUT_S (default 900) bounds each
# launch; CHAOS='kill:13@20' adds a fault spec to the routed runs; LINK_LEASE_MS sets zenoh's link lease
# on drones and routers (`launch --link-lease-ms`). A second table splits the bytes
# by message kind (`traffic_per_drone_per_tick`).
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-16 32 64}
tick=${TICK_MS:-500}
routers=${ROUTERS:-2}
lab=${SWARM_LAB:-target/release/swarm-lab}
out=${OUT:-out/scale}
map=${MAP:-benchmarks/heldout/ring-128.csv}
lock=${LOCK:-}
mkdir -p "$out"
for n in $sizes; do
  topologies=""
  [ "${ROUTED:-1}" = 1 ] && topologies="routers-$routers"
  [ "${FLAT:-1}" = 1 ] && topologies="flat $topologies"
  for t in $topologies; do
    extra=()
    [ "$t" = flat ] || extra=(--routers "$routers")
    [ -n "${TILE_CELLS:-}" ] && extra+=(--tile-cells "$TILE_CELLS")
    [ "$t" != flat ] && [ -n "${CHAOS:-}" ] && extra+=(--chaos "$CHAOS")
    [ -n "${LINK_LEASE_MS:-}" ] && extra+=(--link-lease-ms "$LINK_LEASE_MS")
    # The load is read once the lock is held, just before the drones start.
    run=(sh -c 'echo "$(date -u +%H:%M:%S) load $(cut -d" " -f1-3 /proc/loadavg)" >&2; exec "$@"' _
      "$lab" launch --agents "$n" --heatmap "$map" --tick-ms "$tick" --timeout-s "${TIMEOUT_S:-900}" \
      --json "${extra[@]}")
    [ -n "$lock" ] && run=(flock "$lock" "${run[@]}")
    echo "$(date -u +%H:%M:%S) N=$n $t ${extra[*]}: waiting for the lock" >&2
    "${run[@]}" >"$out/$n.$t.json" 2>"$out/$n.$t.log" || true
    head -1 "$out/$n.$t.log" >&2
  done
done
# The results written above, one JSON file per line, in table order.
results() {
  for n in $sizes; do
    for t in flat "routers-$routers"; do
      [ -s "$out/$n.$t.json" ] && echo "$out/$n.$t.json"
    done
  done
  return 0
}
echo "| drones | topology | load at start | success | rounds to target | bytes sent / drone / tick | bytes received / drone / tick | CPU/drone (% core) | routers' CPU per drone | propagation p50 / p99 ms | slowest drone ready s | wall s |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for f in $(results); do
  load=$(sed -n 's/^[0-9:]* load \([0-9.]*\).*/\1/p' "${f%.json}.log" 2>/dev/null | head -1)
  jq -r --arg load "${load:--}" '
    def r(k): if . == null then "-" else (. * k | round / k | tostring) end;
    ([.drones[].rounds | if . < 1 then 1 else . end] | add) as $rounds
    | [(.agents|tostring), (if .routers then "\(.routers) routers" else "flat mesh" end), $load,
     (if .success and .maps_identical then "yes, maps identical" elif .success then "yes, maps differ"
      else "no (found \(.found * 1000 | round / 10)%)" end),
     (.rounds_to_target // "-" | tostring),
     (.bytes_per_drone_per_tick | r(1)), (([.drones[].bytes_received] | add) / $rounds | r(1)),
     ((.cpu_per_drone // null) | if . then . * 100 else . end | r(100)),
     (if .router_cpu then (.router_cpu / .agents * 100 | r(100) | tostring) + "%" else "-" end),
     "\(.latency_p50_ms | r(10)) / \(.latency_p99_ms | r(10))",
     ((.ready_ms_max // null) | if . then . / 1000 else . end | r(10)), (.wall_s | r(1))]
    | "| " + join(" | ") + " |"' "$f"
done
# Where the bytes go: per message kind, payload bytes per drone per tick, sent / received ("tick": the tick
# frames, which carry a tick's state, searched delta and claim changes together; the other columns count
# what went alone).
echo
echo "| drones | topology | tick | state | searched | claim | release | reached | digest | summary | snapshot | snapshot_reply | undecoded |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for f in $(results); do
  jq -r '
    def r: . * 10 | round / 10 | tostring;
    .traffic_per_drone_per_tick as $k
    | [(.agents|tostring), (if .routers then "\(.routers) routers" else "flat mesh" end)]
      + (["tick", "state", "searched", "claim", "release", "reached", "digest", "summary", "snapshot",
          "snapshot_reply", "undecoded"] | map(. as $n | $k[$n] | if . then "\(.sent_bytes | r) / \(.received_bytes | r)"
          else "-" end))
    | "| " + join(" | ") + " |"' "$f"
done

#!/usr/bin/env bash
# What spatial interest costs (docs/benchmarks.md "Spatial interest"): rounds to the target when a drone
# hears the states and claims of the drones near it only (searched cells still reach every drone), against
# full knowledge, on the held-out maps, for each swarm size and each interest rule. Writes
# out/interest/MAP.N.RULE.json and prints a Markdown table.
# Usage: [REUSE=1] scripts/interest.sh [EPISODES] [MAP_GLOB] [SIZES] [RULES]
#   defaults: 10 episodes, *-128, sizes "16 32 64", rules "tiles:8 tiles:16 radius:8"
#   (a rule is tiles:T for --tile-cells T or radius:R for --interest-radius R; full knowledge always runs).
set -euo pipefail
cd "$(dirname "$0")/.."
episodes=${1:-10}
glob=${2:-*-128}
sizes=${3:-16 32 64}
rules=${4:-tiles:8 tiles:16 radius:8}
bin=${SWARM_TRAIN:-target/release/swarm-train}
out=out/interest
mkdir -p "$out"
flag() {
  case "$1" in
    full) echo "" ;;
    tiles:*) echo "--tile-cells ${1#tiles:}" ;;
    radius:*) echo "--interest-radius ${1#radius:}" ;;
    *) echo "unknown rule $1 (tiles:T or radius:R)" >&2; exit 2 ;;
  esac
}
for map in benchmarks/heldout/$glob.csv; do
  stem=$(basename "$map" .csv)
  for n in $sizes; do
    for rule in full $rules; do
      json="$out/$stem.$n.${rule/:/-}.json"
      # REUSE=1 keeps the runs already written (a long sweep can be done in parts).
      [ "${REUSE:-0}" = 1 ] && [ -s "$json" ] && continue
      # shellcheck disable=SC2046
      nice -n 10 "$bin" eval --heatmap "$map" --agents "$n" --episodes "$episodes" --seed 7 --rules claims \
        $(flag "$rule") --quiet --json "$json" >/dev/null
    done
  done
done
echo "| map | drones | episodes | interest | success | median rounds | x full | overlap | duplicate chases |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for map in benchmarks/heldout/$glob.csv; do
  stem=$(basename "$map" .csv)
  for n in $sizes; do
    base=$(jq '.rounds_to_target.median // 0' "$out/$stem.$n.full.json")
    for rule in full $rules; do
      jq -r --arg rule "$rule" --argjson base "$base" '
        [(.heatmap | sub(".*/"; "") | sub("[.]csv$"; "")), (.agents|tostring), (.episodes|tostring), (if $rule == "full" then "full knowledge" else ($rule | sub(":"; " ")) end),
         ((.success_rate * 100 | round | tostring) + "%"),
         (.rounds_to_target.median // "-" | tostring),
         (if .rounds_to_target and $base > 0 then (.rounds_to_target.median / $base * 100 | round / 100 | tostring) else "-" end),
         (.overlap_mean * 10 | round / 10 | tostring),
         ((.duplicate_chases_mean // 0) * 10 | round / 10 | tostring)]
        | "| " + join(" | ") + " |"' "$out/$stem.$n.${rule/:/-}.json"
    done
  done
done

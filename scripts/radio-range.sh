#!/usr/bin/env bash
# What a limited radio range costs (docs/benchmarks.md "Radio range"): every held-out map at R = 3, 5, 8
# and unlimited, plus R = 10000 (past every map's diagonal), which flies the cores over a perfect network
# and must print exactly the unlimited row. Writes out/radio/MAP.R.json and prints a Markdown table.
# Usage: [CHECK_UNLIMITED=0] scripts/radio-range.sh [EPISODES] [EPISODES_128] [MAP_GLOB]   (defaults 100,
# 20, *); CHECK_UNLIMITED=0 skips the R = 10000 runs.
set -euo pipefail
cd "$(dirname "$0")/.."
episodes=${1:-100}
episodes_128=${2:-20}
glob=${3:-*}
bin=${SWARM_TRAIN:-target/release/swarm-train}
out=out/radio
mkdir -p "$out"
for map in benchmarks/heldout/$glob.csv; do
  stem=$(basename "$map" .csv)
  case "$stem" in
    *-128) agents=16; n=$episodes_128 ;;
    *-64) agents=8; n=$episodes ;;
    *) agents=4; n=$episodes ;;
  esac
  ranges="0 3 5 8"
  [ "${CHECK_UNLIMITED:-1}" = 1 ] && ranges="$ranges 10000"
  for r in $ranges; do
    nice -n 10 "$bin" eval --heatmap "$map" --agents "$agents" --episodes "$n" --seed 7 --rules claims \
      --radio-range "$r" --quiet --json "$out/$stem.$r.json" >/dev/null
  done
  # R = 10000 is the unlimited evaluation flown by cores: identical but for the radio fields and the
  # share of unseen observations, which counts the planner's lookups (the cores look up on their own).
  [ "${CHECK_UNLIMITED:-1}" = 1 ] || continue
  if ! diff <(jq -S 'del(.radio_range, .duplicate_chases_mean, .unseen_observations)' "$out/$stem.0.json") \
            <(jq -S 'del(.radio_range, .duplicate_chases_mean, .unseen_observations)' "$out/$stem.10000.json") >/dev/null; then
    echo "$stem: R = 10000 differs from the unlimited evaluation" >&2
    exit 1
  fi
done
echo "| map | drones | episodes | R | success | median rounds | x unlimited | overlap | revisits | duplicate chases |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for map in benchmarks/heldout/$glob.csv; do
  stem=$(basename "$map" .csv)
  base=$(jq '.rounds_to_target.median // 0' "$out/$stem.0.json")
  for r in 3 5 8 0; do
    jq -r --arg r "$r" --argjson base "$base" '
      [.heatmap, (.agents|tostring), (.episodes|tostring), (if $r == "0" then "unlimited" else $r end),
       ((.success_rate * 100 | round | tostring) + "%"),
       (.rounds_to_target.median // "-" | tostring),
       (if .rounds_to_target then (.rounds_to_target.median / $base * 100 | round / 100 | tostring) else "-" end),
       (.overlap_mean * 10 | round / 10 | tostring), (.revisits_mean * 10 | round / 10 | tostring),
       ((.duplicate_chases_mean // 0) * 10 | round / 10 | tostring)]
      | "| " + join(" | ") + " |"' "$out/$stem.$r.json"
  done
done

#!/usr/bin/env bash
# Runs one chaos mix over a range of chaos seeds and prints a table of what each run ended with, then
# the totals (docs/reliability.md, "Heavy loss and a loaded machine", records the tables this printed).
#
#   scripts/chaos-batch.sh [--seeds A-B] [--agents N] [--netns] [--keep DIR] -- CHAOS [launch flags...]
#   sudo scripts/chaos-batch.sh --seeds 1-10 --agents 6 --netns -- 'loss:20%,delay:50~20' --tick-ms 50
#
# Each run is `swarm-lab launch --agents N [--netns] --chaos CHAOS --chaos-seed S --json`
# (plus any further launch flags), with its summary and per-drone reports in DIR/seed-S when --keep is
# given. Needs the release binaries (cargo build --release) and jq. Exit code: 0 when every run
# succeeded with zero cells lost and identical maps, 1 otherwise, 2 on a bad argument.
set -euo pipefail

seeds="1-10"
agents=6
netns=()
keep=""
while [ $# -gt 0 ]; do
    case "$1" in
        --seeds) seeds="$2"; shift 2 ;;
        --agents) agents="$2"; shift 2 ;;
        --netns) netns=(--netns); shift ;;
        --keep) keep="$2"; shift 2 ;;
        --) shift; break ;;
        *) echo "chaos-batch: unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
    esac
done
if [ $# -lt 1 ]; then
    echo "chaos-batch: no chaos spec after --" >&2
    exit 2
fi
chaos="$1"
shift
if ! [[ "$seeds" =~ ^([0-9]+)-([0-9]+)$ ]] || [ "${BASH_REMATCH[1]}" -gt "${BASH_REMATCH[2]}" ]; then
    echo "chaos-batch: --seeds must be A-B with A <= B, got $seeds" >&2
    exit 2
fi
first="${BASH_REMATCH[1]}"
last="${BASH_REMATCH[2]}"
if ! [[ "$agents" =~ ^[0-9]+$ ]] || [ "$agents" -lt 1 ]; then
    echo "chaos-batch: --agents must be a positive number, got $agents" >&2
    exit 2
fi
command -v jq >/dev/null || { echo "chaos-batch: needs jq" >&2; exit 2; }
root="$(cd "$(dirname "$0")/.." && pwd)"
lab="${CARGO_TARGET_DIR:-$root/target}/release/swarm-lab"
[ -x "$lab" ] || { echo "chaos-batch: no $lab (cargo build --release)" >&2; exit 2; }
work="${keep:-$(mktemp -d)}"
mkdir -p "$work"

echo "# swarm-lab launch --agents $agents ${netns[*]} --chaos '$chaos' --chaos-seed S --json $*"
echo "| seed | success | cells lost | maps identical | rounds first / last | stopped by | slowest drone s | wall s |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
ok=0
n=0
for s in $(seq "$first" "$last"); do
    n=$((n + 1))
    dir="$work/seed-$s"
    mkdir -p "$dir"
    # A failed mission exits 1 with its summary written; no summary means the launch itself failed.
    rc=0
    "$lab" launch --agents "$agents" "${netns[@]}" --chaos "$chaos" --chaos-seed "$s" \
        --json --dir "$dir" --report "$dir/summary.json" "$@" >"$dir/stdout" 2>"$dir/stderr" || rc=$?
    if [ ! -s "$dir/summary.json" ]; then
        echo "| $s | no summary (exit code $rc, see $dir/stderr) | - | - | - | - | - | - |"
        continue
    fi
    row=$(jq -r '[.success, .cells_lost, .maps_identical,
        "\(.rounds_to_target) / \(.rounds_to_target_max)",
        ([.drones[].stopped_by] | group_by(.) | map("\(.[0]) \(length)") | join(", ")),
        (([.drones[].mission_ms] | max) / 1000 | . * 10 | round / 10),
        (.wall_s | . * 10 | round / 10)] | map(tostring) | join(" | ")' "$dir/summary.json")
    echo "| $s | $row |"
    if jq -e '.success == true and .cells_lost == 0 and .maps_identical == true' "$dir/summary.json" >/dev/null; then
        ok=$((ok + 1))
    fi
done
echo
echo "$ok of $n runs succeeded with zero cells lost and identical maps (counters included)"
[ -z "$keep" ] && rm -rf "$work"
[ "$ok" -eq "$n" ]

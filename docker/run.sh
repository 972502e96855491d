#!/usr/bin/env bash
# Runs a mission with N drones, one container each, and prints the swarm summary.
#   docker/run.sh [N]        (default 4); exit code 0 when the mission succeeded
# Builds the image (docker/build-image.sh), writes docker/compose.generated.yaml (docker/compose.sh N),
# starts the drones with compose, waits for every drone to exit, summarizes their reports (bind-mounted
# into docker/out/reports) with `swarm-lab summary` on the host (the image ships only the drone, swarm-node) and removes the containers and the network. Every docker/compose.sh setting
# (SWARM_TICK_MS, SWARM_TARGET, SWARM_MISSION, SWARM_HEATMAP, SWARM_POLICY, SWARM_OBSERVER_PORT, ...) applies.
# The mission is secure: fresh credentials (`swarm-node keys`) in docker/out/keys unless SWARM_KEYS names a
# directory of your own; SWARM_KEYS=none runs the drones open (--insecure).
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-4}
export SWARM_IMAGE=${SWARM_IMAGE:-swarm-node:local}
export SWARM_PROJECT=${SWARM_PROJECT:-swarm}
export SWARM_REPORTS=${SWARM_REPORTS:-$PWD/docker/out/reports}
if docker compose version >/dev/null 2>&1; then compose=(docker compose); else compose=(docker-compose); fi
docker/build-image.sh "$SWARM_IMAGE"
node="${CARGO_TARGET_DIR:-target}/release/swarm-node"
lab="${CARGO_TARGET_DIR:-target}/release/swarm-lab"
cargo build --release --bin swarm-lab
scheme=tls
if [[ ${SWARM_KEYS:-} == none ]]; then
  unset SWARM_KEYS
  scheme=tcp
elif [[ -z ${SWARM_KEYS:-} ]]; then
  export SWARM_KEYS=${SWARM_KEYS_DIR:-$PWD/docker/out/keys}
  rm -rf "$SWARM_KEYS"
  "$node" keys --out "$SWARM_KEYS" --agents "$n" >/dev/null
  # Each drone runs as uid 10001 and reads only its own key (mounted alone into its container).
  chown -R 10001:10001 "$SWARM_KEYS"/drone-* 2>/dev/null || chmod -R a+rX "$SWARM_KEYS"/drone-*
fi
file=${SWARM_COMPOSE_FILE:-docker/compose.generated.yaml}
docker/compose.sh "$n" > "$file"
rm -rf "$SWARM_REPORTS"
mkdir -p "$SWARM_REPORTS"
# The drones run as uid 10001 (the image's user) and write their reports here.
chown 10001:10001 "$SWARM_REPORTS" 2>/dev/null || chmod 0777 "$SWARM_REPORTS"
dc() { "${compose[@]}" -p "$SWARM_PROJECT" -f "$file" "$@"; }
cleanup() { dc down --volumes --remove-orphans >/dev/null 2>&1 || true; }
trap cleanup EXIT
cleanup
dc up -d --quiet-pull 2>/dev/null || dc up -d
port=$(docker port "$SWARM_PROJECT-drone0" 7447/tcp | head -n1)
if [[ $scheme == tls ]]; then
  echo "observer endpoint: tls/$port (drone 0; e.g. ./scripts/observer.sh --connect tls/$port --secure $SWARM_KEYS)"
else
  echo "observer endpoint: tcp/$port (drone 0; e.g. ./scripts/observer.sh --connect tcp/$port)"
fi
mapfile -t ids < <(dc ps -q)
# A line per drone as it finishes, and one every ~10 s while they fly, instead of a silent `docker wait`.
declare -A exit_of=()
start=$SECONDS
last_note=$SECONDS
while [[ ${#exit_of[@]} -lt ${#ids[@]} ]]; do
  for id in "${ids[@]}"; do
    [[ -n ${exit_of[$id]:-} ]] && continue
    read -r status code name < <(docker inspect -f '{{.State.Status}} {{.State.ExitCode}} {{.Name}}' "$id" 2>/dev/null || echo "gone 1 /$id")
    if [[ $status == exited || $status == dead || $status == gone ]]; then
      exit_of[$id]=$code
      echo "${name#/} finished (exit $code): ${#exit_of[@]} of ${#ids[@]} drones done after $((SECONDS - start)) s"
    fi
  done
  if [[ ${#exit_of[@]} -lt ${#ids[@]} ]]; then
    if [[ $((SECONDS - last_note)) -ge 10 ]]; then
      echo "mission running: $((${#ids[@]} - ${#exit_of[@]})) of ${#ids[@]} drones still flying after $((SECONDS - start)) s"
      last_note=$SECONDS
    fi
    sleep 1
  fi
done
codes="${exit_of[*]}"
if [[ $(tr -d ' 0\n' <<<"$codes") != "" ]]; then
  echo "a drone exited with an error; last log lines:" >&2
  for id in "${ids[@]}"; do docker logs --tail 5 "$id" 2>&1 | sed "s/^/$(docker inspect -f '{{.Name}}' "$id" | tr -d /): /" >&2; done
fi
"$lab" summary "$SWARM_REPORTS" --agents "$n" --target "${SWARM_TARGET:-0.8}"

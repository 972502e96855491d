#!/usr/bin/env bash
# Container test (run by scripts/test.sh): builds the image, starts 4 drones with compose, and mid-mission
# kills one (`docker kill`), cuts another off its network for a few seconds (`docker network disconnect`,
# then `connect`), then freezes a third past its lease (`docker pause`, `unpause`). The survivors must
# complete the mission with identical maps in which no cell any drone published as searched is missing
# (each drone's journal, the killed one's included). Removes every container, network, image tag and file it
# created, even on failure.
# Without a reachable Docker engine it prints "SKIPPED: ..." and exits 0 without running anything.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! why=$(docker info 2>&1 >/dev/null); then
  echo "SKIPPED: no Docker engine (docker info: $(head -n1 <<<"${why:-docker not found}"))"
  exit 0
fi
if docker compose version >/dev/null 2>&1; then compose=(docker compose)
elif docker-compose version >/dev/null 2>&1; then compose=(docker-compose)
else echo "SKIPPED: no Docker Compose (neither 'docker compose' nor docker-compose)"; exit 0; fi

t0=$SECONDS
id=$$
export SWARM_IMAGE=swarm-node:test-$id SWARM_PROJECT=swarmtest$id
# Two private /24s no route on this host uses yet (docker adds a route for each of its networks).
free_subnet() {
  local x
  for ((x = $1; x < $1 + 50; x++)); do
    ip -4 route 2>/dev/null | grep -q "^172\.30\.$x\." || { echo "172.30.$x"; return; }
  done
  echo "172.30.$1"
}
run_subnet=$(free_subnet $((200 + id % 50)))
export SWARM_SUBNET=$(free_subnet $((100 + id % 50))) SWARM_OBSERVER_PORT='' SWARM_TICK_MS=100 SWARM_TARGET=0.95
export SWARM_MISSION=container-test SWARM_MAX_SECONDS=90 SWARM_JOURNAL=1
work=$(mktemp -d "${TMPDIR:-/tmp}/swarm-docker-test.XXXXXX")
export SWARM_REPORTS=$work/reports
file=$work/compose.yaml
net=$SWARM_PROJECT-net
dc() { "${compose[@]}" -p "$SWARM_PROJECT" -f "$file" "$@"; }
c() { echo "$SWARM_PROJECT-drone$1"; }
fail() {
  echo "FAILED: $*" >&2
  for i in 0 1 2 3; do
    docker inspect "$(c "$i")" >/dev/null 2>&1 && docker logs --tail 15 "$(c "$i")" 2>&1 | sed "s/^/drone$i: /" >&2
  done
  exit 1
}
cleanup() {
  set +e
  [[ -f $file ]] && dc down --volumes --remove-orphans >/dev/null 2>&1
  for i in 0 1 2 3; do docker rm -f "$(c "$i")" >/dev/null 2>&1; done
  for i in 0 1 2; do docker rm -f "$SWARM_PROJECT-run-drone$i" >/dev/null 2>&1; done
  docker network rm "$net" "$SWARM_PROJECT-run-net" >/dev/null 2>&1
  docker rmi -f "$SWARM_IMAGE" >/dev/null 2>&1
  rm -rf "$work"
  true
}
trap cleanup EXIT

# The committed 4-drone compose file is what the generator prints.
diff <(SWARM_REPORTS=./out/reports SWARM_IMAGE= SWARM_PROJECT= SWARM_SUBNET= SWARM_OBSERVER_PORT=7447 \
  SWARM_TICK_MS= SWARM_TARGET= SWARM_MISSION= SWARM_MAX_SECONDS= SWARM_JOURNAL= SWARM_KEYS= docker/compose.sh 4 | tail -n +3) \
  <(tail -n +5 docker/compose.yaml) >/dev/null || fail "docker/compose.yaml differs from docker/compose.sh 4"

log=$(docker/build-image.sh "$SWARM_IMAGE" 2>&1) || { echo "$log" >&2; fail "image not built"; }
tail -n1 <<<"$log"
[[ $(docker image inspect -f '{{.Config.User}}' "$SWARM_IMAGE") == 10001:10001 ]] || fail "image runs as root"
# The README's command: docker/run.sh N runs a mission and prints the summary (its own names, a free port).
out=$(SWARM_PROJECT=$SWARM_PROJECT-run SWARM_SUBNET=$run_subnet SWARM_REPORTS=$work/run-reports \
  SWARM_COMPOSE_FILE=$work/run-compose.yaml SWARM_TICK_MS=50 SWARM_TARGET=0.8 SWARM_JOURNAL= \
  SWARM_KEYS= SWARM_KEYS_DIR=$work/run-keys docker/run.sh 3 2>&1) || { echo "$out" >&2; fail "docker/run.sh 3 exited non-zero"; }
grep -q "mission succeeded: 3 drones (3 reported)" <<<"$out" || { echo "$out" >&2; fail "docker/run.sh 3: no success"; }
grep -q "final maps identical: true" <<<"$out" || { echo "$out" >&2; fail "docker/run.sh 3: maps differ"; }
grep -q "observer endpoint: tls/" <<<"$out" || { echo "$out" >&2; fail "docker/run.sh 3: not in secure mode"; }
grep -q "finished (exit 0): 3 of 3 drones done" <<<"$out" || { echo "$out" >&2; fail "docker/run.sh 3: no progress lines"; }
echo "docker/run.sh 3: $(grep -o 'mission succeeded.*' <<<"$out")"
mkdir -p "$SWARM_REPORTS"
chown 10001:10001 "$SWARM_REPORTS" 2>/dev/null || chmod 0777 "$SWARM_REPORTS"
docker/compose.sh 4 > "$file"
dc up -d >/dev/null 2>&1 || fail "compose up"
port=$(docker port "$(c 0)" 7447/tcp | head -n1)
[[ $port == 127.0.0.1:* ]] || fail "the observer port is published on $port, not on 127.0.0.1 only"

# Wait until every drone started the mission, then let it fly a little.
for ((s = 0; s < 300; s++)); do
  n=0
  for i in 0 1 2 3; do docker logs "$(c "$i")" 2>&1 | grep -q "starting mission" && n=$((n + 1)); done
  ((n == 4)) && break
  sleep 0.1
done
((n == 4)) || fail "only $n of 4 drones started the mission"
sleep 2
docker kill "$(c 3)" >/dev/null
echo "killed drone 3 mid-mission"
docker network disconnect "$net" "$(c 2)"
echo "cut drone 2 off the network"
sleep 3
docker network connect --ip "$SWARM_SUBNET.12" "$net" "$(c 2)"
echo "reconnected drone 2"
docker pause "$(c 1)" >/dev/null
echo "paused drone 1 (longer than the 1 s lease)"
sleep 2
docker unpause "$(c 1)" >/dev/null
echo "unpaused drone 1"
codes=$(timeout 100 docker wait "$(c 0)" "$(c 1)" "$(c 2)") || fail "survivors still running"
[[ $(tr -d '0\n ' <<<"$codes") == "" ]] || fail "a survivor exited with an error: $(echo $codes)"
[[ ! -e $SWARM_REPORTS/drone-3.json ]] || fail "drone 3 wrote a report: it was not killed mid-mission"

python3 - "$SWARM_REPORTS" <<'PY' || fail "survivors' reports"
import json, sys
d = sys.argv[1]
r = [json.load(open(f"{d}/drone-{i}.json")) for i in (0, 1, 2)]
for x in r:
    assert x["success"] and x["found"] >= 0.95, f"drone {x['id']}: found {x['found']}"
    assert x["peers_seen"] == 3, f"drone {x['id']} saw {x['peers_seen']} peers"
    assert x["dropped"]["undecodable"] == 0, x["dropped"]
assert len({x["map_hash"] for x in r}) == 1, "final maps differ: " + str([x["searched_cells"] for x in r])
# Zero cells lost: every cell any drone published as searched (its journal), the killed one's included, is
# searched in every survivor's final map.
journal = {i: {int(l) for l in open(f"{d}/journal-{i}.txt") if l.strip()} for i in range(4)}
assert journal[3], "the killed drone searched nothing"
every = set().union(*journal.values())
for x in r:
    bits = bytes.fromhex(x["searched_bits"])
    lost = [c for c in every if not bits[c // 8] >> (c % 8) & 1]
    assert not lost, f"drone {x['id']} lost {len(lost)} cells: {sorted(lost)[:10]}"
land = [dict((k, v) for k, v in x["landings"]) for x in r]
killed = [l.get(3, 0) for l in land]
assert killed[0] > 0 and len(set(killed)) == 1, f"the killed drone's landings differ or are lost: {killed}"
print(f"survivors agree: {r[0]['searched_cells']} cells searched, none of the {len(every)} published lost "
      f"({len(journal[3])} by the killed drone), found {r[0]['found']:.3f}, "
      f"killed drone's {killed[0]} landings kept, rounds {[x['rounds'] for x in r]}, "
      f"stale inputs dropped {[x['dropped']['stale'] for x in r]}")
PY
echo "container test passed in $((SECONDS - t0)) s"

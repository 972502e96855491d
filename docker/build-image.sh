#!/usr/bin/env bash
# Builds the swarm-node container image (FROM scratch) from the release binary.
#   docker/build-image.sh [TAG]        default TAG: swarm-node:local
# Runs `cargo build --release --bin swarm-node` (a no-op when it is up to date), stages the binary, the
# shared libraries it links (from ldd) and a minimal /etc/passwd, and runs `docker build` on that.
set -euo pipefail
cd "$(dirname "$0")/.."
tag=${1:-swarm-node:local}
uid=10001
cargo build --release --bin swarm-node
bin=${CARGO_TARGET_DIR:-target}/release/swarm-node
ctx=$(mktemp -d "${TMPDIR:-/tmp}/swarm-image.XXXXXX")
trap 'rm -rf "$ctx"' EXIT
root=$ctx/rootfs
mkdir -p "$root/usr/local/bin" "$root/etc"
# Debug info (line tables) is most of the binary's size and useless in the image.
strip --strip-debug -o "$root/usr/local/bin/swarm-node" "$bin" 2>/dev/null || cp "$bin" "$root/usr/local/bin/swarm-node"
# Every shared library the binary needs, at the path the loader looks for it (none if it is static).
for lib in $(ldd "$bin" 2>/dev/null | awk '$2 == "=>" && $3 ~ /^\// { print $3 } $1 ~ /^\// { print $1 }'); do
  mkdir -p "$root$(dirname "$lib")"
  cp -L "$lib" "$root$lib"
done
printf 'root:x:0:0:root:/:/nonexistent\nswarm:x:%s:%s:swarm drone:/:/nonexistent\n' "$uid" "$uid" > "$root/etc/passwd"
printf 'root:x:0:\nswarm:x:%s:\n' "$uid" > "$root/etc/group"
cp docker/Dockerfile "$ctx/Dockerfile"
# The classic builder: BuildKit is an optional plugin, and a COPY-only scratch image gains nothing from it.
old=$(docker image inspect -f '{{.Id}}' "$tag" 2>/dev/null || true)
if ! log=$(DOCKER_BUILDKIT=0 docker build -q -t "$tag" "$ctx" 2>&1); then
  echo "$log" >&2
  exit 1
fi
# A rebuild under the same tag leaves the previous image untagged: remove it (unless a container uses it).
if [[ -n $old && $old != "$(docker image inspect -f '{{.Id}}' "$tag")" ]]; then docker rmi "$old" >/dev/null 2>&1 || true; fi
echo "built image $tag ($(docker image inspect -f '{{.Size}}' "$tag" | awk '{ printf "%.1f MB", $1 / 1e6 }'))" >&2

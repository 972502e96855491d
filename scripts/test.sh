#!/usr/bin/env bash
# The whole test suite: formatting, lints, and every Rust test (one release build, one target dir).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --release --workspace --all-targets -- -D warnings
# The multi-process tests (tests/) start the real swarm-node binary: build it first, same profile.
# tests/tests/netns.rs needs root (network namespaces); without it, it prints "SKIPPED: ..." and passes.
cargo build --release --workspace --bins
if cargo nextest --version >/dev/null 2>&1; then
  cargo nextest run --release --workspace --no-fail-fast
else
  cargo test --release --workspace --no-fail-fast
fi
# The Python observer (observer/): its own venv (.venv), tested against the swarm-node binary built above.
[ -x .venv/bin/python ] || python3 -m venv .venv || { python3 -m pip install -q virtualenv && python3 -m virtualenv -q .venv; }
.venv/bin/python -m pip install -q -e 'observer[test]'
.venv/bin/python -m pytest -q -p no:cacheprovider observer/tests
# Containers (docker/): builds the FROM-scratch image from the binary above, runs 4 drones with compose, kills,
# disconnects and pauses some mid-mission. Prints "SKIPPED: no Docker engine ..." (and runs nothing) without one.
docker/test.sh

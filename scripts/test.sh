#!/usr/bin/env bash
# The whole test suite: formatting, lints, and every Rust test (one release build, one target dir).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --release --workspace --all-targets -- -D warnings
# The multi-process tests (tests/) start the real swarm-node and swarm-lab binaries: build them first,
# same profile. --all-targets, not --bins: a build without the test targets resolves the dependencies'
# features without the dev-dependencies, so nextest below would compile zenoh and its tree a second time.
cargo build --release --workspace --all-targets
if cargo nextest --version >/dev/null 2>&1; then
  cargo nextest run --release --workspace --no-fail-fast
else
  cargo test --release --workspace --no-fail-fast
fi
# Root-only tests (network namespaces: tests/tests/netns.rs) are #[ignore]d; as root they run here, in a
# step of their own, and must pass. Without root this says so and runs none.
if [[ $(id -u) == 0 ]]; then
  echo "root-only tests (ignored by default):"
  # --workspace with a filter, not -p swarm-tests: a one-package build resolves other features and would
  # compile zenoh once more.
  if cargo nextest --version >/dev/null 2>&1; then
    out=$(mktemp) status=0
    cargo nextest run --release --workspace -E 'binary(netns)' --run-ignored ignored-only --no-fail-fast 2>&1 | tee "$out" || status=$?
    ran=$(grep -cE '^ +(PASS|FAIL|SIGSEGV|SIGABRT|TIMEOUT) ' "$out" || true)
    rm -f "$out"
  else
    out=$(mktemp) status=0
    cargo test --release --workspace --test netns -- --ignored 2>&1 | tee "$out" || status=$?
    ran=$(grep -cE '^test .* \.\.\. (ok|FAILED)$' "$out" || true)
    rm -f "$out"
  fi
  echo "root-only tests run: $ran"
  [[ $status == 0 && $ran -gt 0 ]] || { echo "root-only tests failed (or none ran)" >&2; exit 1; }
else
  echo "root-only tests run: 0 (not root: tests/tests/netns.rs needs network namespaces)"
fi
# The Python observer (observer/): its own venv (.venv), tested against the binaries built above.
[ -x .venv/bin/python ] || python3 -m venv .venv || { python3 -m pip install -q virtualenv && python3 -m virtualenv -q .venv; }
.venv/bin/python -m pip install -q -e 'observer[test]'
.venv/bin/python -m pytest -q -p no:cacheprovider observer/tests
# Containers (docker/): builds the FROM-scratch image from the swarm-node binary above, runs 4 drones with
# compose, kills, disconnects and pauses some mid-mission; the summary comes from swarm-lab on the host.
# Prints "SKIPPED: no Docker engine ..." (and runs nothing) without one.
docker/test.sh

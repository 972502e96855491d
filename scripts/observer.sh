#!/usr/bin/env bash
# The swarm observer (observer/): creates the Python venv .venv on first use, then runs
# `python -m swarm_observer "$@"`, e.g.  ./scripts/observer.sh --connect tcp/127.0.0.1:7500 --text
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
py="$root/.venv/bin/python"
if [ ! -x "$py" ]; then
  python3 -m venv "$root/.venv" || { python3 -m pip install -q virtualenv && python3 -m virtualenv -q "$root/.venv"; }
fi
if ! "$py" -c 'import swarm_observer, zenoh, matplotlib' >/dev/null 2>&1; then
  "$py" -m pip install -q -e "$root/observer[test]" >&2
fi
exec "$py" -m swarm_observer "$@"

#!/usr/bin/env bash
# The swarm observer (observer/): creates the Python venv .venv on first use, then runs
# `python -m swarm_observer "$@"`, e.g.  ./scripts/observer.sh --connect tcp/127.0.0.1:7500 --text
# `./scripts/observer.sh --help` only prepares the venv (about 15 s the first time) and prints the options.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
py="$root/.venv/bin/python"
say() { printf '%s\n' "$*" >&2; }
if [ ! -x "$py" ]; then
  say "creating the observer's Python environment in $root/.venv (first run only)..."
  python3 -m venv "$root/.venv" || { python3 -m pip install -q virtualenv && python3 -m virtualenv -q "$root/.venv"; }
fi
if ! "$py" -c 'import swarm_observer, zenoh, matplotlib' >/dev/null 2>&1; then
  say "installing the observer and its packages (eclipse-zenoh 1.10.2, matplotlib) into .venv with pip..."
  log="$root/.venv/pip-install.log"
  started=$SECONDS
  # pip's own output goes to the log; one line per package it fetches is shown as it comes (unbuffered).
  if ! PYTHONUNBUFFERED=1 "$py" -m pip install --progress-bar off -e "$root/observer[test]" 2>&1 | tee "$log" |
    while IFS= read -r line; do
      case $line in
        Collecting\ *) name=${line#Collecting }; say "  fetching ${name%% *}" ;;
        Installing\ collected\ packages:*) say "  installing them (the longest step, about 10 s)..." ;;
      esac
    done; then
    say "error: pip could not install the observer; its output is in $log (last lines below)"
    tail -n 15 "$log" >&2
    exit 2
  fi
  say "the observer is ready ($((SECONDS - started)) s; pip's output: $log)"
fi
exec "$py" -m swarm_observer "$@"

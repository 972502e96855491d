"""The observer against real drone processes (built by scripts/test.sh: target/release/swarm-node, swarm-lab).

One mission serves every test here: `swarm-lab launch` with 3 drones; an observer that joins before the
drones start (text mode, recording, snapshot); `swarm-lab inject` publishing bad input into the mission; and
a second observer that joins mid-mission and must get the drones' snapshots. Every process is started in
its own process group and killed on teardown, whatever the outcome.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import pytest

from swarm_observer.cli import replay_state

REPO = Path(__file__).resolve().parents[2]
# Where cargo put the binary: CARGO_TARGET_DIR when set (as cargo itself honours it), else target/.
SWARM_NODE = Path(os.environ.get("CARGO_TARGET_DIR") or REPO / "target") / "release" / "swarm-node"
ENV = {
    **os.environ,
    "MPLBACKEND": "Agg",
    "RUST_LOG": "warn,zenoh=off",
    "ZENOH_RUNTIME": "(rx:(handover:app),tx:(handover:app),acc:(handover:app),net:(handover:app),"
    "app:(worker_threads:1,max_blocking_threads:2))",
}
# The launcher and the injector (`launch`, `inject`) are the lab binary's (`swarm-lab`), next to swarm-node.
LAB = SWARM_NODE.with_name("swarm-lab")
DRONES = 3
LATE_AFTER_S = 3.0


class Procs:
    """Child processes, each in its own process group, all killed by `kill_all`."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[str]] = []

    def start(self, args: list[str], **kw: object) -> subprocess.Popen[str]:
        p = subprocess.Popen(args, env=ENV, text=True, start_new_session=True, **kw)  # type: ignore[call-overload]
        self.procs.append(p)
        return p

    def kill_all(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            p.wait()


def lab(*args: str) -> list[str]:
    """A command line of the lab tool (`lab("launch", "--agents", "3")`)."""
    if not LAB.exists():
        pytest.fail(f"{LAB} is missing: run `cargo build --release --workspace --bins` (scripts/test.sh does)")
    return [str(LAB), *args]


def observer(*args: str) -> list[str]:
    return [sys.executable, "-m", "swarm_observer", *args]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Mission:
    endpoint: str
    fingerprint: str
    launch_out: str
    early: subprocess.CompletedProcess[str]
    late: subprocess.CompletedProcess[str]
    early_record: Path
    late_record: Path
    snapshot: Path
    late_started: float


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Mission]:
    d = tmp_path_factory.mktemp("mission")
    procs = Procs()
    try:
        launch = procs.start(
            lab("launch", "--agents", str(DRONES), "--tick-ms", "100", "--timeout-s", "60"),
            stdout=subprocess.PIPE,
        )
        assert launch.stdout is not None
        first = launch.stdout.readline()
        m = re.match(r"observer endpoint: (tcp/127\.0\.0\.1:\d+) \(mission ([0-9a-f]{16})\)", first)
        assert m, f"launch did not print the observer endpoint first: {first!r}"
        endpoint, fingerprint = m.group(1), m.group(2)
        # The snapshot's folder does not exist yet: the observer creates it.
        early_record, late_record, snap = d / "early.jsonl", d / "late.jsonl", d / "pictures" / "early.png"
        common = ["--connect", endpoint, "--text", "--timeout", "60"]
        early = procs.start(
            observer(*common, "--record", str(early_record), "--snapshot", str(snap)),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        inject = procs.start(
            lab("inject", "--listen", f"tcp/127.0.0.1:{free_port()}", "--connect", endpoint, "--rounds", "15"),
            stdout=subprocess.DEVNULL,
        )
        time.sleep(LATE_AFTER_S)
        late_started = time.time()
        late = procs.start(
            observer(*common, "--mission", fingerprint, "--record", str(late_record)),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        outs = {}
        for name, p in [("early", early), ("late", late)]:
            out, err = p.communicate(timeout=90)
            outs[name] = subprocess.CompletedProcess(p.args, p.returncode, out, err)
        rest, _ = launch.communicate(timeout=30)
        inject.wait(timeout=30)
        yield Mission(endpoint, fingerprint, first + rest, outs["early"], outs["late"], early_record,
                      late_record, snap, late_started)
    finally:
        procs.kill_all()


def records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()[1:]]


def test_the_mission_itself_succeeded(mission: Mission) -> None:
    assert "mission succeeded" in mission.launch_out, mission.launch_out


def test_the_observer_sees_every_drone_and_the_mission_end(mission: Mission) -> None:
    r = mission.early
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) >= 3, r.stdout
    assert any(f"alive {DRONES} {list(range(DRONES))}" in line for line in lines), r.stdout
    final = lines[-2] if lines[-1].startswith("wrote") else lines[-1]
    found = float(re.search(r"found\s+([\d.]+)%", final).group(1))  # type: ignore[union-attr]
    assert found >= 80.0, final
    assert all(f"{i}:Done" in final for i in range(DRONES)), final
    assert mission.fingerprint in final
    rec = records(mission.early_record)
    senders = {e["msg"]["header"]["sender"] for e in rec if e["type"] == "msg"}
    kinds = {next(iter(e["msg"]["body"])) for e in rec if e["type"] == "msg"}
    assert set(range(DRONES)) <= senders
    assert {"State", "Searched", "Claim", "Reached", "Digest", "Snapshot"} <= kinds
    assert {e["key"].split("/")[4] for e in rec if e["type"] == "alive"} >= {str(i) for i in range(DRONES)}


def test_bad_input_on_the_network_is_counted_and_skipped(mission: Mission) -> None:
    final = mission.early.stdout
    dropped = int(re.findall(r"dropped (\d+)", final)[-1])
    assert dropped > 0, final
    bad = [e for e in records(mission.early_record) if e["type"] == "bad"]
    assert bad and all(e["reason"] for e in bad)


def test_the_snapshot_and_the_replay_draw_the_mission(mission: Mission, tmp_path: Path) -> None:
    assert mission.snapshot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out, gif = tmp_path / "replay.png", tmp_path / "replay.gif"
    r = subprocess.run(
        observer("replay", str(mission.early_record), "--out", str(out), "--gif", str(gif), "--frames", "8"),
        env=ENV, capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert gif.read_bytes()[:6] == b"GIF89a"
    st, _ = replay_state(mission.early_record)
    assert st.found >= 0.8 and set(st.drones) >= set(range(DRONES))


def test_a_late_observer_gets_the_drones_snapshots_at_once(mission: Mission) -> None:
    r = mission.late
    assert r.returncode == 0, r.stderr
    rec = records(mission.late_record)
    replies = [e for e in rec if e["type"] == "msg" and e["via"] == "reply"]
    repliers = {e["msg"]["header"]["sender"] for e in replies}
    assert repliers == set(range(DRONES)), f"snapshot replies from {repliers}"
    assert all("Snapshot" in e["msg"]["body"] for e in replies)
    assert max(e["t"] for e in replies) - mission.late_started < 5.0
    # The map the replies alone give is the mission so far, not just what arrived afterwards.
    from swarm_observer import heatmap
    from swarm_observer.state import MissionState

    st = MissionState(heatmap.load())
    for e in replies:
        st.apply(e["msg"], e["t"])
    assert st.found > 0.05, f"snapshots gave only {st.found:.1%}"


def test_live_mode_without_a_display_says_what_to_use_instead() -> None:
    r = subprocess.run(observer("--connect", "tcp/127.0.0.1:1"), env=ENV, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "--text" in r.stderr and "--snapshot" in r.stderr, r.stderr


def test_bad_arguments_and_no_swarm_fail_with_a_clear_message() -> None:
    r = subprocess.run(observer("--connect", "tcp/127.0.0.1:1", "--text", "--mission", "default"), env=ENV,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "16 hex digits" in r.stderr, r.stderr
    r = subprocess.run(
        observer("--connect", f"tcp/127.0.0.1:{free_port()}", "--text", "--connect-timeout", "1"),
        env=ENV, capture_output=True, text=True, timeout=60,
    )
    assert r.returncode == 2 and "could not connect" in r.stderr, r.stderr


def test_the_observer_never_publishes() -> None:
    src = "".join(p.read_text() for p in (REPO / "observer" / "swarm_observer").glob("*.py"))
    for call in ("declare_publisher", ".put(", "declare_token", "declare_queryable", ".delete("):
        assert call not in src, f"the observer must only subscribe and query, found {call}"

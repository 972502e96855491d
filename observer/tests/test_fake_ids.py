"""Made-up drone ids (issue 14): the observer keeps per-drone state only for the mission's ids, refuses a
snapshot naming more drones than the mission has before building any of its entries, and counts each drop."""

from __future__ import annotations

import tracemalloc
from pathlib import Path
from typing import Any

from swarm_observer import heatmap
from swarm_observer.cli import mission_size, watch_parser
from swarm_observer.decode import PROTOCOL_VERSION, OversizedError, decode, encode
from swarm_observer.state import MissionState

MISSION = 7
AGENTS = 4
CELLS = 900


def header(sender: int) -> dict[str, int]:
    return {"version": PROTOCOL_VERSION, "mission": MISSION, "sender": sender, "incarnation": 2**64 - 1}


def snapshot(sender: int, ids: list[int]) -> bytes:
    """A snapshot with one counter for each of `ids` (what `swarm-lab inject --attack fake-ids` sends)."""
    counts = [{"drone": i, "visits": [{"cell": i % CELLS, "count": 1}]} for i in ids]
    body: dict[str, Any] = {"round": 1, "bits": [0] * ((CELLS + 7) // 8), "counts": counts, "claims": []}
    return encode({"header": header(sender), "body": {"Snapshot": body}})


def delta(sender: int) -> bytes:
    visits = [{"cell": c, "count": 1} for c in range(CELLS)]
    return encode({"header": header(sender), "body": {"Searched": {"seq": 1, "round": 1, "visits": visits}}})


def test_a_snapshot_naming_65535_ids_is_refused_before_its_entries_are_built() -> None:
    huge = snapshot(1, list(range(1, 65536)))
    assert len(huge) > 400_000
    st = MissionState(heatmap.load(), mission=MISSION, agents=AGENTS)
    tracemalloc.start()
    try:
        assert st.on_payload(huge, 1.0) is None
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # The payload is copied once (~0.45 MB); decoding its 65,535 counters would take tens of MB.
    assert peak < 2 * len(huge), f"{peak} bytes allocated for a refused snapshot"
    assert st.dropped == {"oversized": 1} and not st.drones
    try:
        decode(huge, AGENTS)
    except OversizedError as e:
        assert "65535 entries" in str(e)
    else:
        raise AssertionError("an oversized snapshot decoded")


def test_made_up_senders_tokens_and_named_ids_leave_no_trace() -> None:
    st = MissionState(heatmap.load(), mission=MISSION, agents=AGENTS)
    for fake in range(1000, 1064):
        assert st.on_payload(delta(fake), 1.0) is None
        key = f"swarm/v6/{MISSION:016x}/alive/{fake}/{2**64 - 1:016x}"
        assert not st.on_liveliness(key, True, 1.0)
    # Within the mission's size, but naming ids outside it.
    assert st.on_payload(snapshot(1, [65534, 65535]), 1.0) is None
    assert st.dropped == {"unknown_drone": 64 + 64 + 1}
    assert not st.drones and not st.claims
    assert sum(st.searched) == 0, "a made-up sender's cells were marked"
    # The mission's own ids still count.
    assert st.on_payload(delta(3), 2.0) is not None
    assert sorted(st.drones) == [3] and sum(st.searched) == CELLS


def test_the_mission_size_comes_from_agents_or_the_roster(tmp_path: Path) -> None:
    (tmp_path / "roster.json").write_text('{"format": 1, "agents": 6, "not_after": 0}')
    p = watch_parser()
    assert mission_size(p.parse_args(["--connect", "tls/127.0.0.1:1", "--secure", str(tmp_path)])) == 6
    assert mission_size(p.parse_args(["--connect", "tcp/127.0.0.1:1", "--agents", "3"])) == 3
    assert mission_size(p.parse_args(["--connect", "tcp/127.0.0.1:1"])) is None

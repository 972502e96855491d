"""Tiled missions (`--tile-cells`): states and claims come under the sender's tile
(`swarm/v6/<mission>/<kind>/<tx>/<ty>/<sender>`); the observer, which subscribes to `swarm/v6/<mission>/**`,
takes them as the drones do, and still counts a key naming another sender as an impersonation."""

from __future__ import annotations

from typing import Any

from swarm_observer import heatmap
from swarm_observer.decode import PROTOCOL_VERSION, encode
from swarm_observer.state import MissionState, is_relabelled_key, is_senders_key

MISSION = 7
ROOT = f"swarm/v6/{MISSION:016x}"


def state(sender: int, x: int, y: int) -> dict[str, Any]:
    body = {"round": 1, "x": x, "y": y, "battery": None, "mode": "Searching", "target": None, "update": 0}
    return {"header": {"version": PROTOCOL_VERSION, "mission": MISSION, "sender": sender, "incarnation": 1}, "body": {"State": body}}


def test_a_tiled_state_is_the_senders_and_a_forged_one_is_not() -> None:
    msg = state(3, 9, 17)
    assert is_senders_key(f"{ROOT}/state/3", msg)
    assert is_senders_key(f"{ROOT}/state/1/2/3", msg)
    for bad in ["state/1/2/4", "state/1/3", "state/01/2/3", "state/1/2/3/4", "claim/1/2/3", "searched/1/2/3"]:
        assert not is_senders_key(f"{ROOT}/{bad}", msg), bad
    st = MissionState(heatmap.load(), mission=MISSION, agents=4)
    assert st.on_payload(encode(msg), 1.0, f"{ROOT}/state/1/2/3") is not None
    assert st.drones[3].x == 9 and st.drones[3].y == 17
    assert st.on_payload(encode(msg), 1.0, f"{ROOT}/state/1/2/2") is None
    assert st.dropped["impersonation"] == 1


def test_a_key_relabelled_on_the_way_is_read_by_its_tail() -> None:
    msg = state(41, 9, 17)
    for key in ["searched/34/state/41", "alive/state/41", "digest/3/state/4/7/41"]:
        assert not is_senders_key(f"{ROOT}/{key}", msg), key
        assert is_relabelled_key(f"{ROOT}/{key}", msg), key
    for key in ["state/41", "state/4/7/41", "x/state/40", "x/claim/41", "x/state/4/07/41", "searched/34/41", "x/4/7/41"]:
        assert not is_relabelled_key(f"{ROOT}/{key}", msg), key
    assert not is_relabelled_key(f"swarm/v6/{MISSION + 1:016x}/x/state/41", msg)
    st = MissionState(heatmap.load(), mission=MISSION, agents=64)
    assert st.on_payload(encode(msg), 1.0, f"{ROOT}/searched/34/state/41") is not None
    assert (st.relabelled_keys, st.dropped["impersonation"]) == (1, 0)
    assert st.on_payload(encode(msg), 1.0, f"{ROOT}/searched/34/state/40") is None
    assert (st.relabelled_keys, st.dropped["impersonation"]) == (1, 1)

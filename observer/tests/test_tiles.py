"""Tiled missions (`--tile-cells`): states and claims come under the sender's tile
(`swarm/v3/<mission>/<kind>/<tx>/<ty>/<sender>`); the observer, which subscribes to `swarm/v3/<mission>/**`,
takes them as the drones do, and still counts a key naming another sender as an impersonation."""

from __future__ import annotations

from typing import Any

from swarm_observer import heatmap
from swarm_observer.decode import PROTOCOL_VERSION, encode
from swarm_observer.state import MissionState, is_senders_key

MISSION = 7
ROOT = f"swarm/v3/{MISSION:016x}"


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

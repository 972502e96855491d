"""A small mission made up in the tests (no drones needed): two drones on the bundled map, one flying a trip to
a claimed target, one stepping cell by cell and then killed, plus a skipped payload, as a recording."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from swarm_observer import heatmap
from swarm_observer.decode import PROTOCOL_VERSION

MISSION = 0x84D517AF7D478EAC
INCARNATION = 0x0000018F00000001


def msg(sender: int, kind: str, **body: Any) -> dict[str, Any]:
    """A decoded message as recordings hold it."""
    header = {"version": PROTOCOL_VERSION, "mission": MISSION, "sender": sender, "incarnation": INCARNATION}
    return {"header": header, "body": {kind: body}}


def alive_key(sender: int) -> str:
    return f"swarm/v6/{MISSION:016x}/alive/{sender}/{INCARNATION:016x}"


def made_up_events() -> list[dict[str, Any]]:
    """Drone 0 claims (19,9) at round 1 and reaches it at round 3 (a trip); drone 1 claims and reaches the
    cell it steps on in the same round (a plain step), then its token goes without it being done."""
    w = heatmap.load().width
    evs: list[dict[str, Any]] = [{"type": "alive", "t": 0.0, "key": alive_key(i)} for i in (0, 1)]
    t = 0.0

    def add(m: dict[str, Any]) -> None:
        nonlocal t
        t += 0.1
        evs.append({"type": "msg", "t": t, "key": "", "via": "data", "msg": m})

    trip = 9 * w + 19
    add(msg(0, "Claim", round=1, cell=trip))
    for r, x in enumerate((10, 11, 12), start=1):
        add(msg(0, "State", round=r, x=x + 7, y=9, battery=None, mode="Searching", target=trip))
        add(msg(1, "Claim", round=r, cell=20 * w + x))
        add(msg(1, "State", round=r, x=x, y=20, battery=None, mode="Searching", target=20 * w + x))
        add(msg(1, "Reached", round=r, cell=20 * w + x))
    add(msg(0, "Reached", round=3, cell=trip))
    evs.append({"type": "bad", "t": t + 0.1, "key": "", "reason": "undecodable: truncated", "hex": "00"})
    evs.append({"type": "gone", "t": t + 0.2, "key": alive_key(1)})
    add(msg(0, "State", round=4, x=19, y=9, battery=None, mode="Done", target=None))
    evs.append({"type": "gone", "t": t + 0.1, "key": alive_key(0)})
    return evs


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    """The made-up mission as a recording file (the format `--record` writes)."""
    hm = heatmap.load()
    meta = {"type": "meta", "heatmap": hm.name, "width": hm.width, "height": hm.height, "weights": hm.weights,
            "target": 0.8}
    path = tmp_path / "made-up.jsonl"
    path.write_text("\n".join(json.dumps(e) for e in [meta, *made_up_events()]) + "\n")
    return path

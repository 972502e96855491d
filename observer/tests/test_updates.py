"""Operator map updates in the observer: only the operator's id may send one, the view plans on the
layered prior (found share included), a line is logged per update, and the picture shows the layer."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

from swarm_observer import heatmap
from swarm_observer.decode import OPERATOR_ID, PROTOCOL_VERSION, decode, encode
from swarm_observer.render import draw, new_figure, save_png
from swarm_observer.state import MissionState, expected_key
from swarm_observer.updates import layered

MISSION = 7


def update_msg(sender: int, version: int, layer: dict[str, Any]) -> dict[str, Any]:
    return {
        "header": {"version": PROTOCOL_VERSION, "mission": MISSION, "sender": sender, "incarnation": 1},
        "body": {"MapUpdate": {"version": version, "layer": layer}},
    }


CLUE = {"Clues": [{"x": 25, "y": 4, "radius": 2, "weight": 30.0}]}


def test_clue_disks_multiply_the_prior_as_the_drones_do() -> None:
    w = layered([1.0] * 25, 5, 5, {"version": 1, "layer": {"Clues": [{"x": 2, "y": 2, "radius": 1, "weight": 4.0}]}})
    assert w.count(4.0) == 5 and w[12] == 4.0 and w[6] == 1.0
    assert layered([1.0] * 4, 2, 2, {"version": 1, "layer": {"Heatmap": [0.0, 1.0, 2.0, 3.0]}}) == [0, 1, 2, 3]


def test_only_the_operator_updates_and_the_view_follows_the_new_prior() -> None:
    st = MissionState(heatmap.load(), mission=MISSION)
    forged = update_msg(1, 9, CLUE)
    assert expected_key(forged).endswith("/update/1")
    assert st.on_payload(encode(forged), 1.0) is None
    assert st.dropped["unauthorised"] == 1 and st.update is None
    # A heatmap of the wrong size is no layer of this map.
    assert st.on_payload(encode(update_msg(OPERATOR_ID, 3, {"Heatmap": [1.0, 2.0]})), 1.0) is None
    assert st.dropped["bad_update"] == 1
    msg = update_msg(OPERATOR_ID, 5, CLUE)
    assert expected_key(msg) == f"swarm/v6/{MISSION:016x}/update/{OPERATOR_ID}"
    assert st.on_payload(encode(msg), 2.0, expected_key(msg)) is not None
    assert st.update is not None and st.update["version"] == 5
    assert st.update_log == [(2.0, 0, "v5: clues 25,4 r2 x30")]
    prior = st.prior()
    i = 4 * 30 + 25
    assert prior[i] == st.heatmap.weights[i] * 30.0
    # An older version changes nothing; the found share is a share of the updated map.
    assert st.on_payload(encode(update_msg(OPERATOR_ID, 4, {"Heatmap": [1.0] * 900})), 3.0) is not None
    assert st.update["version"] == 5 and len(st.update_log) == 1
    st._mark(i)
    assert abs(st.found - prior[i] / sum(prior)) < 1e-12


def test_the_picture_shows_the_update(tmp_path: Path) -> None:
    st = MissionState(heatmap.load(), mission=MISSION)
    st.on_payload(encode(update_msg(OPERATOR_ID, 5, CLUE)), 1.0)
    fig = new_figure()
    draw(fig, st)
    texts = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
    assert "operator update v5" in texts
    assert any(type(p).__name__ == "Circle" for p in fig.axes[0].patches), "the clue disk is outlined"
    assert save_png(st, tmp_path / "update.png").stat().st_size > 0


def test_a_snapshot_brings_the_update_to_a_late_observer() -> None:
    snap = decode((Path(__file__).resolve().parents[2] / "swarm-proto/tests/golden/snapshot.bin").read_bytes())
    assert snap["body"]["Snapshot"]["update"] == {
        "version": 2,
        "layer": {"Heatmap": [0.0, 1.5]},
        "signature": [0x30, 0x06, 0x02, 0x01, 0x01, 0x02, 0x01, 0x02],
    }

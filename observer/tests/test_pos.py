"""Imperfect detection in the observer: passes merged from the drones' counters, remaining probability and POS
against a hand-computed case, POS by round in a replayed picture, claims on reached cells below P = 1, and the
`--pod` flag."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import pytest

from swarm_observer.cli import main, replay_state
from swarm_observer.heatmap import Heatmap
from swarm_observer.pos_view import POS_TITLE, REMAINING_LABEL
from swarm_observer.record import RecordingError, read
from swarm_observer.render import draw, new_figure
from swarm_observer.state import MissionState

from conftest import msg

# A 3 x 1 map: weight 4 west, nothing in the middle (the spawn), 2 east; total 6.
TINY = Heatmap(3, 1, [4.0, 0.0, 2.0], "tiny.csv")


def state(sender: int, round_: int, x: int, target: int | None = None) -> dict[str, Any]:
    return msg(sender, "State", round=round_, x=x, y=0, battery=None, mode="Searching", target=target)


def searched(sender: int, round_: int, cell: int, count: int) -> dict[str, Any]:
    return msg(sender, "Searched", seq=round_ + 1, round=round_, visits=[{"cell": cell, "count": count}])


def flight() -> list[tuple[dict[str, Any], float]]:
    """Two drones from the middle cell, POD 0.5, with the POS after each message worked out by hand:
    POS = (4 * (1 - 0.5^k_west) + 2 * (1 - 0.5^k_east)) / 6."""
    snapshot = msg(1, "Snapshot", round=3, bits=[0b111], claims=[],
                   counts=[{"drone": 0, "visits": [{"cell": 0, "count": 2}, {"cell": 2, "count": 1}]},
                           {"drone": 1, "visits": [{"cell": 0, "count": 1}]}])
    return [
        (state(0, 0, 1), 0.0),  # the spawn: one pass over a cell of no weight
        (searched(0, 0, 0, 1), 2 / 6),  # west, 1 pass: 4 * 0.5
        (searched(1, 0, 0, 1), 3 / 6),  # west, 2 passes (one per drone): 4 * 0.75
        (searched(1, 0, 0, 1), 3 / 6),  # the same delta again: a counter, not a new pass
        (searched(0, 1, 2, 1), 4 / 6),  # east, 1 pass: + 2 * 0.5
        (snapshot, 4.5 / 6),  # drone 0's second landing west, only in the snapshot: 4 * 0.875 + 1
    ]


def test_pos_and_remaining_probability_follow_the_landing_counters() -> None:
    st = MissionState(TINY, pod=0.5)
    for m, pos in flight():
        assert st.apply(m, 0.0)
        assert st.pos == pytest.approx(pos), m["body"]
    assert [st.passes.passes(c) for c in range(3)] == [3, 1, 1]
    assert st.passes.remaining() == pytest.approx([4 * 0.125, 0.0, 2 * 0.5])
    assert st.found == 1.0, "every cell searched once, while POS is 75%"
    assert [p for _, p in st.pos_rounds] == pytest.approx([0.0, 2 / 6, 3 / 6, 4 / 6, 4.5 / 6])
    # At P = 1 the same flight's POS is the found share.
    certain = MissionState(TINY)
    for m, _ in flight():
        certain.apply(m, 0.0)
        assert certain.pos == pytest.approx(certain.found)


def test_below_certain_detection_a_reached_cell_can_be_claimed_again() -> None:
    for pod, kept in ((1.0, False), (0.5, True)):
        st = MissionState(TINY, pod=pod)
        st.apply(msg(0, "Claim", round=1, cell=0), 0.0)
        st.apply(msg(0, "Reached", round=1, cell=0), 0.0)
        assert 0 not in st.claims
        st.apply(msg(1, "Claim", round=4, cell=0), 0.0)  # a second pass over the reached cell
        assert (st.claims.get(1) == 0) is kept, pod


def recording(tmp_path: Path, pod: float | None) -> Path:
    meta: dict[str, Any] = {"type": "meta", "heatmap": TINY.name, "width": 3, "height": 1, "weights": TINY.weights,
                            "target": 0.7}
    if pod is not None:
        meta["pod"] = pod
    evs = [{"type": "msg", "t": 0.1 * i, "key": "", "via": "data", "msg": m} for i, (m, _) in enumerate(flight())]
    # Rounds: the states say which round each change belongs to.
    path = tmp_path / "tiny.jsonl"
    path.write_text("\n".join(json.dumps(e) for e in [meta, *evs]) + "\n")
    return path


def test_a_replay_draws_pos_by_round_and_the_remaining_map(tmp_path: Path) -> None:
    st, _ = replay_state(recording(tmp_path, 0.5))
    assert st.pod == 0.5 and st.pos == pytest.approx(4.5 / 6)
    fig = new_figure()
    draw(fig, st)
    ax = next(a for a in fig.axes if a.get_title() == POS_TITLE)
    line = next(ln for ln in ax.get_lines() if ln.get_label() == "POS (POD 0.5)")
    hand = [0.0, 2 / 6, 3 / 6, 4 / 6, 4.5 / 6]
    assert list(line.get_ydata()) == pytest.approx([p * 100 for p in [*hand, hand[-1]]])
    words = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
    assert REMAINING_LABEL in words, "the colour bar names the remaining probability"
    assert any("POS 75.0% (POD 0.5)" in t for t in words), "the title gives the POS"
    image = next(im for a in fig.axes for im in a.get_images())
    assert list(image.get_array().ravel()) == pytest.approx([0.5, 0.0, 1.0])
    matplotlib.pyplot.close(fig)
    # An older recording has no `pod`: certain detection, the found-share plot.
    old, _ = replay_state(recording(tmp_path, None))
    assert old.pod == 1.0 and old.pos == old.found == 1.0


def test_a_bad_pod_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for bad in ("0", "1.5", "nan", "x"):
        with pytest.raises(SystemExit) as e:
            main(["--connect", "tcp/127.0.0.1:1", "--pod", bad])
        assert e.value.code == 2
        assert "--pod" in capsys.readouterr().err
    with pytest.raises(RecordingError, match="line 1"):
        read(recording(tmp_path, 2.0))

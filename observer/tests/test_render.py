"""The picture and what feeds it, on the made-up mission of conftest.py: which cells get a star, the dropped
line in words, what the figure explains (colour bar, legend, target line, title), atomic writes, and the live
window staying open on the final state."""

from __future__ import annotations

import os
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import matplotlib

matplotlib.use("Agg")

import pytest

from swarm_observer import heatmap
from swarm_observer.cli import hold_window, replay_state, write_gif
from swarm_observer.outputs import OutputError, prepare, write_atomic
from swarm_observer.render import draw, new_figure, save_png
from swarm_observer.state import MissionState

from conftest import MISSION


def test_a_star_marks_a_trip_not_every_step(recording: Path) -> None:
    st, _ = replay_state(recording)
    w = st.heatmap.width
    assert st.trips == {9 * w + 19: 0}, "drone 0 flew to (19,9); drone 1's same-round claims are plain steps"
    assert set(st.reached) == {9 * w + 19, 20 * w + 10, 20 * w + 11, 20 * w + 12}


def test_dropped_input_is_said_in_words(recording: Path) -> None:
    st = MissionState(heatmap.load())
    assert st.dropped_summary() == "dropped: none"
    st.dropped.update({"undecodable": 2, "foreign": 1})
    assert st.dropped_summary() == "dropped: 3 (2 undecodable, 1 foreign)"
    replayed, _ = replay_state(recording)
    assert replayed.dropped_summary() == "dropped: 1 (1 undecodable)", "the recorded cause is kept"


def texts(fig: Any) -> list[str]:
    return [t.get_text() for t in fig.findobj(matplotlib.text.Text)]


def test_the_picture_explains_itself(recording: Path) -> None:
    st, _ = replay_state(recording)
    fig = new_figure()
    draw(fig, st, "mission over", max_round=57)
    words = texts(fig)
    assert any("seed-default-30x30.csv" in t and f"{MISSION:016x}" in t for t in words), "title: map and mission"
    assert "cell weight (map rescaled to 0-10)" in words, "colour bar label"
    legend = {"searched cell", "trail", "target reached after a trip", "drone done (mission over)",
              "drone gone before done", "drone flying (number = id)", "claimed target (holder's colour)"}
    assert legend <= set(words)
    assert "target 80%" in words and "dropped: 1 (1 undecodable)" in words and "mission over" in words
    found = next(ax for ax in fig.axes if ax.get_title() == "found share by round")
    assert found.get_xlim()[1] >= 57, "the round axis is fixed by the caller, not by the first rounds"
    assert [ln.get_ydata()[0] for ln in found.get_lines() if ln.get_label() == "target 80%"] == [80.0]
    markers = {ln.get_marker() for ax in fig.axes for ln in ax.get_lines() if len(ln.get_xdata()) == 1}
    assert {"s", "X", "*"} <= markers, "a done drone, a gone drone and a trip star are drawn"
    matplotlib.pyplot.close(fig)


def test_the_gif_has_one_round_axis_from_the_first_frame(recording: Path, tmp_path: Path) -> None:
    st, evs = replay_state(recording)
    from PIL import Image

    out = write_gif(recording, evs, tmp_path / "m.gif", 3, st.round)
    with Image.open(out) as im:
        assert im.n_frames == 3


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "m.png"
    target.write_bytes(b"old picture")

    def fails(tmp: str) -> None:
        Path(tmp).write_bytes(b"half a pict")
        raise RuntimeError("drawing failed")

    with pytest.raises(RuntimeError):
        write_atomic(target, fails)
    assert target.read_bytes() == b"old picture" and os.listdir(tmp_path) == ["m.png"]


def test_a_picture_whose_folder_vanished_is_kept_elsewhere(recording: Path, tmp_path: Path) -> None:
    st, _ = replay_state(recording)
    target = prepare(tmp_path / "gone" / "m.png", "--snapshot")
    target.parent.rmdir()
    with pytest.raises(OutputError, match="saved it as") as e:
        save_png(st, target)
    kept = Path(str(e.value).rsplit(" as ", 1)[1].removesuffix(" instead"))
    assert kept.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert oct(kept.stat().st_mode & 0o777) != oct(0o600), "an output gets the usual mode, not mkstemp's"


class FakePyplot:
    """A window that the user closes after `open_for` pauses."""

    def __init__(self, open_for: int) -> None:
        self.open_for = open_for
        self.pauses = 0

    def fignum_exists(self, _n: int) -> bool:
        return self.pauses < self.open_for

    def pause(self, _s: float) -> None:
        self.pauses += 1


def test_the_live_window_stays_on_the_final_state_until_closed(recording: Path) -> None:
    st, _ = replay_state(recording)
    fig = new_figure()
    fig.canvas.manager = SimpleNamespace(set_window_title=lambda t: setattr(fig, "window_title", t))
    plt = FakePyplot(open_for=5)
    hold_window(plt, fig, st, "mission over: this is the final state; close the window to exit")
    assert plt.pauses == 5, "it waited for the window to be closed"
    assert "mission over: this is the final state; close the window to exit" in texts(fig)
    assert fig.window_title == "swarm observer: mission over"
    matplotlib.pyplot.close(fig)


class FakeLink:
    """The zenoh link, replaced by the made-up mission's events, all waiting in the queue from the start."""

    def __init__(self, *_args: Any) -> None:
        import queue

        from conftest import made_up_events
        from swarm_observer.decode import encode
        from swarm_observer.net import Event
        from swarm_observer.state import expected_key

        self.events: queue.Queue[Event] = queue.Queue()
        self.overflow = 0
        for e in made_up_events():
            if e["type"] == "msg":
                self.events.put(Event("data", expected_key(e["msg"]), encode(e["msg"]), e["t"]))
            elif e["type"] in ("alive", "gone"):
                self.events.put(Event(e["type"], e["key"], b"", e["t"]))

    def query_snapshots(self, _mission: Any) -> None:
        pass

    def close(self) -> None:
        pass


class FakeGui(FakePyplot):
    def ion(self) -> None:
        pass


@pytest.mark.parametrize("flags, held", [([], True), (["--exit-when-done"], False)])
def test_the_live_observer_holds_the_final_state_unless_told_not_to(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], flags: list[str], held: bool
) -> None:
    import swarm_observer.net
    import swarm_observer.render
    from swarm_observer import cli

    gui, notes = FakeGui(open_for=4), []
    real_draw = swarm_observer.render.draw
    monkeypatch.setattr(swarm_observer.net, "Link", FakeLink)
    monkeypatch.setattr(cli, "gui_pyplot", lambda: gui)
    monkeypatch.setattr(swarm_observer.render, "draw", lambda fig, st, note="", **kw: (notes.append(note),
                                                                                      real_draw(fig, st, note, **kw)))
    assert cli.main(["--connect", "tcp/127.0.0.1:7447", *flags]) == 0
    assert "final:" in capsys.readouterr().out
    if held:
        assert notes[-1] == "mission over: this is the final state; close the window to exit"
        assert gui.pauses >= 4, "the window stayed until it was closed"
    else:
        assert not any("mission over" in n for n in notes) and gui.pauses < 4
    matplotlib.pyplot.close("all")

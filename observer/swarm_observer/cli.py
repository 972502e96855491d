"""Command line: `python -m swarm_observer --connect ENDPOINT [...]` and `python -m swarm_observer replay ...`."""

from __future__ import annotations

import argparse
import queue
import re
import sys
import time
from pathlib import Path
from typing import Any

from . import heatmap as heatmaps
from .decode import DecodeError, decode
from .record import Recorder, RecordingError, read
from .state import MissionState

NON_GUI_BACKENDS = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


class UsageError(Exception):
    """A problem with the command line or the environment, reported as one line and exit code 2."""


def parse_mission(text: str | None) -> int | None:
    """The mission fingerprint given to `--mission`: 16 hex digits (what `swarm-lab launch` prints)."""
    if text is None:
        return None
    if not re.fullmatch(r"[0-9a-fA-F]{16}", text):
        raise UsageError(
            f"--mission {text!r}: give the mission fingerprint, 16 hex digits as `swarm-lab launch` prints "
            "it (`observer endpoint: ... (mission 84d517af7d478eac)`); mission names are not on the wire, "
            "only the fingerprint over map, policy and parameters"
        )
    return int(text, 16)


def watch_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m swarm_observer",
        description="Watch a live swarm mission (subscribe only; never publishes). "
        "`python -m swarm_observer replay FILE --out PNG` draws a recording.",
    )
    p.add_argument("--connect", required=True, metavar="ENDPOINT", help="a drone's zenoh endpoint, e.g. tcp/127.0.0.1:7500")
    p.add_argument("--secure", type=Path, metavar="DIR", help="a secure mission: connect over mutual TLS with DIR/observer/ (from `swarm-node keys`)")
    p.add_argument("--mission", metavar="FINGERPRINT", help="only this mission (16 hex digits); default: the first one heard")
    p.add_argument("--heatmap", type=Path, help="the mission's heatmap file (.csv/.npy); default: the bundled map")
    p.add_argument("--text", action="store_true", help="no window: print one status line a second")
    p.add_argument("--record", type=Path, metavar="FILE.jsonl", help="record every decoded message with a timestamp")
    p.add_argument("--snapshot", type=Path, metavar="OUT.png", help="write the final picture when the mission ends")
    p.add_argument("--timeout", type=float, default=0.0, metavar="SECONDS", help="stop after this long (0: at the mission's end)")
    p.add_argument("--connect-timeout", type=float, default=15.0, metavar="SECONDS", help="give up joining after this long")
    return p


def replay_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m swarm_observer replay", description="Draw a recorded mission.")
    p.add_argument("recording", type=Path, help="a file written by --record")
    p.add_argument("--out", type=Path, required=True, metavar="PNG", help="the final picture")
    p.add_argument("--gif", type=Path, metavar="GIF", help="also an animated GIF of the mission")
    p.add_argument("--frames", type=int, default=40, help="GIF frames (default 40)")
    return p


def gui_pyplot() -> Any:
    """pyplot with an interactive backend, or a UsageError saying what to use instead."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # a configured GUI backend whose toolkit is missing
        raise UsageError(f"matplotlib cannot start its GUI backend ({e}); use --text or --snapshot OUT.png") from None
    backend = plt.get_backend().lower()
    if backend in NON_GUI_BACKENDS or backend.startswith("module://"):
        raise UsageError(
            f"no GUI backend for a live window (matplotlib chose {backend!r}: no display, or no Tk/Qt); "
            "use --text for a status line a second, or --text --snapshot OUT.png for a picture at the end"
        )
    return plt


def _feed(st: MissionState, ev: Any, rec: Recorder | None) -> None:
    """Applies one network event to the state and the recording."""
    if ev.kind in ("alive", "gone"):
        st.on_liveliness(ev.key, ev.kind == "alive", ev.t)
        if rec:
            rec.write({"type": ev.kind, "t": ev.t, "key": ev.key})
        return
    before = dict(st.dropped)
    msg = st.on_payload(ev.payload, ev.t, ev.key)
    if rec is None:
        return
    if msg is not None:
        rec.write({"type": "msg", "t": ev.t, "key": ev.key, "via": ev.kind, "msg": msg})
        return
    causes = [k for k, n in st.dropped.items() if n > before.get(k, 0)]
    reason = ",".join(causes) or "unusable"
    if "undecodable" in causes or "version" in causes:
        try:
            decode(ev.payload)
        except DecodeError as e:
            reason += f": {e}"
    rec.write({"type": "bad", "t": ev.t, "key": ev.key, "reason": reason, "hex": ev.payload[:256].hex()})


def watch(argv: list[str]) -> int:
    """The live observer (window or `--text`)."""
    a = watch_parser().parse_args(argv)
    mission = parse_mission(a.mission)
    hm = heatmaps.load(a.heatmap)
    plt = None if a.text else gui_pyplot()
    from .net import Link

    link = Link(a.connect, mission, a.connect_timeout, a.secure)
    st = MissionState(hm, mission)
    rec = Recorder(a.record, hm) if a.record else None
    started = time.monotonic()
    link.query_snapshots(mission)
    requeried = False
    fig = None
    if plt is not None:
        from .render import draw, new_figure

        plt.ion()
        fig = new_figure()
    next_line = started + 1.0
    ended_at: float | None = None
    try:
        while True:
            try:
                ev = link.events.get(timeout=0.05)
                _feed(st, ev, rec)
                while True:
                    _feed(st, link.events.get_nowait(), rec)
            except queue.Empty:
                pass
            now = time.monotonic()
            if not requeried and st.snapshots == 0 and st.alive_ids() and now - started > 2.5:
                # Drones we joined late: the first query may have run before the routes to them existed.
                link.query_snapshots(st.mission)
                requeried = True
            if now >= next_line:
                next_line += 1.0
                if a.text:
                    print(st.status_line(time.time()), flush=True)
                elif fig is not None:
                    if not plt.fignum_exists(fig.number):
                        break
                    draw(fig, st)
                    plt.pause(0.01)
            if st.ended() and ended_at is None:
                ended_at = now
            if ended_at is not None and now - ended_at > 0.5:
                break
            if a.timeout and now - started > a.timeout:
                break
    except KeyboardInterrupt:
        pass
    finally:
        link.close()
        if rec:
            rec.close()
    if link.overflow:
        st.dropped["overflow"] += link.overflow
    print(f"final: {st.status_line(time.time())}", flush=True)
    if a.snapshot:
        from .render import save_png

        save_png(st, str(a.snapshot))
        print(f"wrote {a.snapshot}", flush=True)
    return 0 if st.drones else 1


def replay_state(path: Path) -> tuple[MissionState, list[dict[str, Any]]]:
    """Rebuilds the mission from a recording; also returns its events (for animation)."""
    hm, events = read(path)
    evs = list(events)
    st = MissionState(hm)
    for e in evs:
        _apply_recorded(st, e)
    return st, evs


def _apply_recorded(st: MissionState, e: dict[str, Any]) -> None:
    kind = e.get("type")
    t = float(e.get("t", 0.0))
    if kind == "msg":
        st.messages += 1
        try:
            st.apply(e["msg"], t)
        except (KeyError, TypeError, ValueError, AttributeError):
            st.dropped["undecodable"] += 1
    elif kind == "bad":
        st.messages += 1
        st.dropped["recorded_bad"] += 1
    elif kind in ("alive", "gone"):
        st.on_liveliness(str(e.get("key", "")), kind == "alive", t)


def replay(argv: list[str]) -> int:
    """Draws a recording: the final picture, and optionally an animated GIF."""
    a = replay_parser().parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    from .render import save_png

    st, evs = replay_state(a.recording)
    save_png(st, str(a.out))
    print(f"wrote {a.out}: {st.status_line(st.found_history[-1][0] if st.found_history else 0.0)}")
    if a.gif:
        write_gif(a.recording, evs, a.gif, max(2, a.frames))
        print(f"wrote {a.gif}")
    return 0


def write_gif(path: Path, evs: list[dict[str, Any]], out: Path, frames: int) -> None:
    """An animated GIF: the mission redrawn at `frames` evenly spaced moments (Pillow, matplotlib's dependency)."""
    import matplotlib.pyplot as plt
    from PIL import Image

    from .render import draw, new_figure

    hm, _ = read(path)
    times = [float(e["t"]) for e in evs if "t" in e]
    if not times:
        raise RecordingError(f"{path}: no events to animate")
    t0, t1 = min(times), max(times)
    st = MissionState(hm)
    fig = new_figure()
    images = []
    i = 0
    for k in range(1, frames + 1):
        until = t0 + (t1 - t0) * k / frames
        while i < len(evs) and float(evs[i].get("t", t0)) <= until:
            _apply_recorded(st, evs[i])
            i += 1
        draw(fig, st, f"t = {until - t0:.1f} s, round {st.round}, found {st.found * 100:.1f}%")
        fig.canvas.draw()
        images.append(Image.frombuffer("RGBA", fig.canvas.get_width_height(), fig.canvas.buffer_rgba()).convert("P"))
    plt.close(fig)
    images[0].save(out, save_all=True, append_images=images[1:], duration=150, loop=0)


def main(argv: list[str] | None = None) -> int:
    """Entry point; errors are one line on stderr and exit code 2."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "replay":
            return replay(argv[1:])
        return watch(argv)
    except (UsageError, heatmaps.HeatmapError, RecordingError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - one line naming the cause beats a traceback for a user
        from .net import ObserverError

        if isinstance(e, (ObserverError, OSError)):
            print(f"error: {e}", file=sys.stderr)
            return 2
        raise

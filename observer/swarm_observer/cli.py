"""Command line: `python -m swarm_observer --connect ENDPOINT [...]` and `python -m swarm_observer replay ...`."""

from __future__ import annotations

import argparse
import difflib
import json
import queue
import re
import sys
import time
from pathlib import Path
from typing import Any, NoReturn

from . import heatmap as heatmaps
from .decode import DecodeError, decode, frame_messages
from .geo import GeoRef, GeoRefError
from .outputs import OutputError, prepare, write_atomic
from .record import Recorder, RecordingError, read
from .signature import OperatorKey, SignatureError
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


class SuggestingParser(argparse.ArgumentParser):
    """argparse that names the nearest option for a mistyped one, as the Rust CLIs do (argparse's own
    `suggest_on_error` exists only from Python 3.14, and not for options)."""

    commands: tuple[str, ...] = ()

    def parse_args(self, args: Any = None, namespace: Any = None) -> Any:  # type: ignore[override]
        self._argv = [str(a) for a in (sys.argv[1:] if args is None else args)]
        return super().parse_args(self._argv, namespace)

    def error(self, message: str) -> NoReturn:  # type: ignore[override]
        hints = suggestions(getattr(self, "_argv", []), self._option_names(), self.commands)
        super().error(f"{'; '.join(hints)} ({message})" if hints else message)

    def _option_names(self) -> list[str]:
        return [s for action in self._actions for s in action.option_strings]


def suggestions(argv: list[str], options: list[str], commands: tuple[str, ...] = ()) -> list[str]:
    """"unknown option --conect: did you mean --connect?" for every option in `argv` that is neither an
    option nor an abbreviation of one; the same for a first word close to a subcommand."""
    hints = []
    if argv and commands and not argv[0].startswith("-") and argv[0] not in commands:
        near = difflib.get_close_matches(argv[0], commands, n=1)
        if near:
            hints.append(f"unknown command {argv[0]!r}: did you mean {near[0]!r}?")
    for arg in argv:
        if arg == "--":
            break  # the rest are values
        if not arg.startswith("--"):
            continue
        name = arg.split("=", 1)[0]
        if any(o.startswith(name) for o in options):
            continue  # an option or an abbreviation of one (argparse itself reports an ambiguous one)
        near = difflib.get_close_matches(name, options, n=1, cutoff=0.6)
        hints.append(f"unknown option {name}: did you mean {near[0]}?" if near else f"unknown option {name}")
    return hints


def _number(kind: type, test: Any, what: str) -> Any:
    """An argparse type: `kind(text)` that passes `test`, else an error saying what is wanted."""

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if not test(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
        return value

    return parse


def watch_parser() -> argparse.ArgumentParser:
    p = SuggestingParser(
        prog="python -m swarm_observer",
        description="Watch a live swarm mission (subscribe only; never publishes). "
        "`python -m swarm_observer replay FILE --out PNG` draws a recording. "
        "Output files' missing folders are created; a path that cannot be written is refused before joining.",
    )
    p.commands = ("replay",)
    seconds = _number(float, lambda v: v >= 0 and v == v and v != float("inf"), "a number of seconds >= 0")
    p.add_argument("--connect", required=True, metavar="ENDPOINT", help="a drone's zenoh endpoint, e.g. tcp/127.0.0.1:7500")
    p.add_argument("--secure", type=Path, metavar="DIR", help="a secure mission: connect over mutual TLS with DIR/observer/ (from `swarm-node keys`) "
                   "and show only map updates signed by DIR/operator/cert.pem")
    p.add_argument("--mission", metavar="FINGERPRINT", help="only this mission (16 hex digits); default: the first one heard")
    p.add_argument("--heatmap", type=Path, help="the mission's heatmap file (.csv/.npy); default: the bundled map")
    p.add_argument("--target", type=_number(float, lambda v: 0 < v <= 1, "a share in (0, 1]"), default=0.8,
                   help="the mission's target found share, drawn on the found plot (default 0.8, as launch's)")
    p.add_argument("--pod", type=_number(float, lambda v: 0 < v <= 1, "a probability of detection in (0, 1]"),
                   default=1.0, help="the mission's probability of detection (its --pod, which `swarm-lab launch` "
                   "prints below 1; not on the wire): below 1 the map shows remaining probability and the plot POS "
                   "(default 1)")
    p.add_argument("--georef", type=Path, metavar="GEOREF.json",
                   help="a geo-referenced mission: its grid's place on the Earth (the georef.json that `swarm-lab "
                   "launch --export` and `swarm-train eval --export` write), so the map's axes read longitude and "
                   "latitude; it must be the --heatmap's size, and recordings keep it for replays")
    p.add_argument("--text", action="store_true", help="no window: print one status line a second")
    p.add_argument("--record", type=Path, metavar="FILE.jsonl", help="record every decoded message with a timestamp")
    p.add_argument("--snapshot", type=Path, metavar="OUT.png", help="write the final picture when the mission ends")
    p.add_argument("--exit-when-done", action="store_true",
                   help="close the live window when the mission ends (default: it stays open on the final state)")
    p.add_argument("--timeout", type=seconds, default=0.0, metavar="SECONDS", help="stop after this long (0: at the mission's end)")
    p.add_argument("--connect-timeout", type=seconds, default=15.0, metavar="SECONDS", help="give up joining after this long")
    p.add_argument("--agents", type=_number(int, lambda v: 1 <= v <= 65536, "a whole number of drones, 1..65536"),
                   metavar="N", help="the mission's drone count: other ids are dropped as unknown_drone "
                   "(default: the roster's with --secure, else 512)")
    return p


def load_georef(path: Path | None, hm: heatmaps.Heatmap) -> GeoRef | None:
    """`--georef`, checked against the map: a geo-reference of another size belongs to another map."""
    if path is None:
        return None
    geo = GeoRef.load(path)
    if (geo.width, geo.height) != (hm.width, hm.height):
        raise UsageError(f"--georef {path}: a {geo.width}x{geo.height} grid, but the heatmap {hm.name} is "
                         f"{hm.width}x{hm.height}: give the georef.json of this mission's map")
    return geo


def mission_size(a: argparse.Namespace) -> int | None:
    """The mission's drone count: --agents, else the roster's in a secure mission, else unknown (None)."""
    if a.agents is not None:
        return int(a.agents)
    if a.secure is None:
        return None
    try:
        agents = json.loads((a.secure / "roster.json").read_text())["agents"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return agents if isinstance(agents, int) and agents >= 1 else None


def replay_parser() -> argparse.ArgumentParser:
    p = SuggestingParser(prog="python -m swarm_observer replay", description="Draw a recorded mission. "
                         "Output files' missing folders are created.")
    p.add_argument("recording", type=Path, help="a file written by --record")
    p.add_argument("--out", type=Path, required=True, metavar="PNG", help="the final picture")
    p.add_argument("--gif", type=Path, metavar="GIF", help="also an animated GIF of the mission")
    p.add_argument("--frames", type=_number(int, lambda v: v >= 2, "a whole number >= 2"), default=40,
                   help="GIF frames (default 40)")
    return p


def picture_output(path: Path, flag: str) -> Path:
    """`prepare` for a picture, which must also have a file type matplotlib writes."""
    from matplotlib.backend_bases import FigureCanvasBase

    kinds = FigureCanvasBase.get_supported_filetypes()
    if not path.is_dir() and path.suffix.lower().lstrip(".") not in kinds:
        raise OutputError(f"{flag} {path}: give a picture file ending in .png (or .svg, .pdf, .jpg, ...)")
    return prepare(path, flag)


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
    updates_before = len(st.update_log)
    msg = st.on_payload(ev.payload, ev.t, ev.key)
    for _t, round_, what in st.update_log[updates_before:]:
        print(f"operator update {what} (round {round_})", flush=True)
    if rec is None:
        return
    if msg is not None:
        # A tick frame is recorded as its messages, one record each, under the frame's key.
        for one in frame_messages(msg) if "bodies" in msg else [msg]:
            rec.write({"type": "msg", "t": ev.t, "key": ev.key, "via": ev.kind, "msg": one})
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
    georef = load_georef(a.georef, hm)
    # Outputs before joining: a bad path is one line now, not a lost mission later.
    record = prepare(a.record, "--record") if a.record else None
    snapshot = picture_output(a.snapshot, "--snapshot") if a.snapshot else None
    plt = None if a.text else gui_pyplot()
    from .net import Link

    key = OperatorKey.from_credentials(a.secure) if a.secure is not None else None
    st = MissionState(hm, mission, a.target, mission_size(a), a.pod, georef, key)
    link = Link(a.connect, mission, a.connect_timeout, a.secure)
    rec = None
    try:
        rec = Recorder(record, hm, a.target, a.pod, georef) if record else None
        fig, how = _follow(a, link, st, rec, plt)
    finally:
        link.close()
        if rec:
            rec.close()
    if link.overflow:
        st.dropped["overflow"] += link.overflow
    print(f"final: {st.status_line(time.time())}", flush=True)
    if snapshot:
        from .render import save_png

        print(f"wrote {save_png(st, snapshot)}", flush=True)
    if fig is not None and how in ("ended", "timeout") and not (a.exit_when_done or snapshot):
        note = "mission over" if how == "ended" else f"observer stopped after --timeout {a.timeout:g} s"
        hold_window(plt, fig, st, f"{note}: this is the final state; close the window to exit")
    return 0 if st.drones else 1


def _follow(a: argparse.Namespace, link: Any, st: MissionState, rec: Recorder | None, plt: Any) -> tuple[Any, str]:
    """Feeds the network into the state until the mission ends ("ended"), `--timeout` ("timeout"), the
    window is closed ("closed") or Ctrl-C ("interrupted"); returns the live figure (None in text mode) and how."""
    started = time.monotonic()
    link.query_snapshots(st.mission)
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
                if fig is None:
                    print(st.status_line(time.time()), flush=True)
                else:
                    if not plt.fignum_exists(fig.number):
                        return fig, "closed"
                    draw(fig, st)
                    plt.pause(0.01)
            if st.ended() and ended_at is None:
                ended_at = now
            # The last messages (final digests, snapshot puts) trail the tokens by a moment.
            if ended_at is not None and now - ended_at > 0.5:
                return fig, "ended"
            if a.timeout and now - started > a.timeout:
                return fig, "timeout"
    except KeyboardInterrupt:
        return fig, "interrupted"


def hold_window(plt: Any, fig: Any, st: MissionState, note: str) -> None:
    """Shows the final state with `note` until the user closes the window (or presses Ctrl-C)."""
    from .render import draw

    if not plt.fignum_exists(fig.number):
        return
    draw(fig, st, note)
    try:
        fig.canvas.manager.set_window_title(f"swarm observer: {note.split(':')[0]}")
    except AttributeError:  # a canvas without a window manager
        pass
    try:
        while plt.fignum_exists(fig.number):
            plt.pause(0.2)
    except KeyboardInterrupt:
        pass


def replay_state(path: Path) -> tuple[MissionState, list[dict[str, Any]]]:
    """Rebuilds the mission from a recording; also returns its events (for animation)."""
    r = read(path)
    evs = list(r.events)
    st = MissionState(r.heatmap, target=r.target, pod=r.pod, georef=r.georef)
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
        # The live observer's cause comes first in `reason` ("off_grid" or "undecodable: <why>").
        cause = str(e.get("reason", "")).split(":", 1)[0].split(",")[0].strip()
        st.dropped[cause or "unusable"] += 1
    elif kind in ("alive", "gone"):
        st.on_liveliness(str(e.get("key", "")), kind == "alive", t)


def replay(argv: list[str]) -> int:
    """Draws a recording: the final picture, and optionally an animated GIF."""
    a = replay_parser().parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    from .render import save_png

    out = picture_output(a.out, "--out")
    gif = prepare(a.gif, "--gif") if a.gif else None
    st, evs = replay_state(a.recording)
    note = "mission over" if st.ended() else "recording ends here"
    wrote = save_png(st, out, note)
    print(f"wrote {wrote}: {st.status_line(st.found_history[-1][0] if st.found_history else 0.0)}")
    if gif:
        print(f"wrote {write_gif(a.recording, evs, gif, a.frames, st.round)}")
    return 0


def write_gif(path: Path, evs: list[dict[str, Any]], out: Path, frames: int, last_round: int) -> Path:
    """An animated GIF: the mission redrawn at `frames` evenly spaced moments (Pillow, matplotlib's
    dependency), every frame on the same round axis (0 to `last_round`)."""
    import matplotlib.pyplot as plt
    from PIL import Image

    from .render import draw, new_figure

    r = read(path)
    times = [float(e["t"]) for e in evs if "t" in e]
    if not times:
        raise RecordingError(f"{path}: no events to animate")
    t0, t1 = min(times), max(times)
    st = MissionState(r.heatmap, target=r.target, pod=r.pod, georef=r.georef)
    fig = new_figure()
    images = []
    i = 0
    for k in range(1, frames + 1):
        until = t0 + (t1 - t0) * k / frames
        while i < len(evs) and float(evs[i].get("t", t0)) <= until:
            _apply_recorded(st, evs[i])
            i += 1
        over = ": mission over" if k == frames and st.ended() else ""
        draw(fig, st, f"replay: {until - t0:.1f} s of {t1 - t0:.1f} s{over}", max_round=last_round)
        fig.canvas.draw()
        frame = Image.frombuffer("RGBA", fig.canvas.get_width_height(), fig.canvas.buffer_rgba())
        # An adaptive palette per frame: the fixed web palette bands the heatmap and its colour bar.
        images.append(frame.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT))
    plt.close(fig)
    # The last frame lingers so the final state can be read before the loop starts again.
    durations = [150] * (len(images) - 1) + [2000]
    return write_atomic(
        out,
        lambda tmp: images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=durations,
                                   loop=0),
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point; errors are one line on stderr and exit code 2."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "replay":
            return replay(argv[1:])
        return watch(argv)
    except (UsageError, OutputError, heatmaps.HeatmapError, RecordingError, GeoRefError, SignatureError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - one line naming the cause beats a traceback for a user
        from .net import ObserverError

        if isinstance(e, OSError) and e.strerror:
            print(f"error: {e.filename or 'I/O'}: {e.strerror}", file=sys.stderr)  # not the raw "[Errno 2]"
            return 2
        if isinstance(e, (ObserverError, OSError)):
            print(f"error: {e}", file=sys.stderr)
            return 2
        raise
    except KeyboardInterrupt:  # Ctrl-C while joining: no traceback
        print("interrupted", file=sys.stderr)
        return 130

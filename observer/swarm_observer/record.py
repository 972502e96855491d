"""Recordings: one JSON object per line.

The first line describes the map (`{"type": "meta", "heatmap": ..., "width": ..., "height": ...,
"weights": [...], "target": 0.8}`) so a replay needs no other file (`target`, the found share that ends the
mission as given to the observer, is absent in older recordings: 0.8; `pod`, the mission's probability of
detection as given to the observer's `--pod`, is absent in older recordings: 1; `georef`, the grid's place on the
Earth as given to `--georef`, as in `georef.json`, is there only for a geo-referenced mission, whose replay then
draws lon/lat axes). Then, stamped with wall-clock seconds `t`:
- `{"type": "msg", "t", "key", "via": "data"|"reply", "msg": <decoded message, as the golden .json files>}`
  (a tick frame's messages are recorded one by one, each under the frame's key),
- `{"type": "bad", "t", "key", "reason", "hex"}` for payloads that were counted and skipped,
- `{"type": "alive" | "gone", "t", "key"}` for liveliness tokens.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, TextIO

from .geo import GeoRef
from .heatmap import Heatmap
from .pos import check_pod


class Recorder:
    """Appends events to a `.jsonl` file, line-buffered so a killed observer leaves a usable file."""

    def __init__(self, path: str | Path, heatmap: Heatmap, target: float = 0.8, pod: float = 1.0,
                 georef: GeoRef | None = None) -> None:
        self.path = Path(path)
        self.f: TextIO = self.path.open("w", buffering=1)
        meta: dict[str, Any] = {
            "type": "meta",
            "heatmap": heatmap.name,
            "width": heatmap.width,
            "height": heatmap.height,
            "weights": heatmap.weights,
            "target": target,
            "pod": pod,
        }
        if georef is not None:
            meta["georef"] = georef.to_dict()
        self.write(meta)

    def write(self, obj: dict[str, Any]) -> None:
        self.f.write(json.dumps(obj, separators=(",", ":")) + "\n")

    def close(self) -> None:
        self.f.close()


class RecordingError(ValueError):
    """A recording that cannot be replayed; the message names the file and line."""


@dataclass
class Recording:
    """A recording opened for reading: its map, the mission's target share, and its events."""

    heatmap: Heatmap
    target: float
    events: Iterator[dict[str, Any]]
    pod: float = 1.0
    georef: GeoRef | None = None


def read(path: str | Path) -> Recording:
    """The map of a recording, its target and an iterator over its events (the lines after the first)."""
    p = Path(path)
    try:
        f = p.open()
    except OSError as e:
        raise RecordingError(f"{p}: {e.strerror}") from None
    first = f.readline()
    try:
        meta = json.loads(first)
        hm = Heatmap(int(meta["width"]), int(meta["height"]), [float(v) for v in meta["weights"]], meta["heatmap"])
        target = float(meta.get("target", 0.8))
        pod = check_pod(float(meta.get("pod", 1.0)))
        georef = None if meta.get("georef") is None else GeoRef.from_dict(meta["georef"], f"{p}: line 1: georef")
    except (ValueError, KeyError, TypeError) as e:
        f.close()
        raise RecordingError(f"{p}: line 1 is not a recording header ({e})") from None
    if len(hm.weights) != hm.width * hm.height:
        f.close()
        raise RecordingError(f"{p}: line 1 has {len(hm.weights)} weights for a {hm.width}x{hm.height} grid")

    def events() -> Iterator[dict[str, Any]]:
        with f:
            for n, line in enumerate(f, start=2):
                if not line.strip():
                    continue
                try:
                    yield json.loads(line)
                except ValueError:
                    # A line cut short by a killed observer: the rest of the file is still useful.
                    continue

    if georef is not None and (georef.width, georef.height) != (hm.width, hm.height):
        f.close()
        raise RecordingError(f"{p}: line 1: georef is {georef.width}x{georef.height}, the map {hm.width}x{hm.height}")
    return Recording(hm, target, events(), pod, georef)

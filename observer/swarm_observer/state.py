"""What the observer knows about a mission: the merged searched set, drones, claims, found share.

It follows the receivers' merge rules of `docs/protocol.md` in a simplified, read-only way: the searched set
only grows (deltas, `Reached`, digests, snapshots, and every cell a drone reports standing on, which covers
the spawn), claims are one register per holder, `Reached` is final at P = 1 (below it a reached cell may be
claimed again). The landing counters give each cell's passes and the POS (`pos.py`). Input that cannot be
used is counted by cause in `dropped` and skipped; nothing here raises on network input.
"""

from __future__ import annotations

import re
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any

from . import updates
from .decode import (
    FRAME_KIND,
    OPERATOR_ID,
    SUMMARY_BUCKETS,
    DecodeError,
    Message,
    OversizedError,
    VersionError,
    decode,
    decode_frame,
    frame_messages,
)
from .geo import GeoRef
from .heatmap import Heatmap
from .pos import Passes
from .signature import OperatorKey

TRAIL = 400
# The most drones a mission is assumed to have when nobody said (`swarm-lab launch`'s own bound): the view
# keeps per-drone state only for ids below the mission's size, so made-up ids cost nothing.
MAX_DRONES = 512
_ALIVE = re.compile(r"^swarm/v6/([0-9a-f]{16})/alive/(\d+)/([0-9a-f]{16})$")


@dataclass
class Drone:
    """One drone as last heard."""

    id: int
    incarnation: int = 0
    x: int | None = None
    y: int | None = None
    round: int = 0
    mode: str = "?"
    battery: int | None = None
    target: int | None = None
    alive: bool = False
    last_heard: float = 0.0
    trail: deque[tuple[int, int]] = field(default_factory=lambda: deque(maxlen=TRAIL))

    @property
    def done(self) -> bool:
        """It stopped because the mission reached its target (or its round cap), not because it was lost."""
        return self.mode == "Done"


class MissionState:
    """The observer's view of one mission, fed with decoded messages and liveliness events."""

    def __init__(
        self,
        heatmap: Heatmap,
        mission: int | None = None,
        target: float = 0.8,
        agents: int | None = None,
        pod: float = 1.0,
        georef: GeoRef | None = None,
        operator_key: OperatorKey | None = None,
    ) -> None:
        self.heatmap = heatmap
        # A secure mission's operator key: updates without its signature are dropped, as the drones drop
        # them (None: an open mission, where updates carry no signature).
        self.operator_key = operator_key
        # Where the grid lies on the Earth (`--georef`, a recording's header): the map's axes read lon/lat.
        self.georef = georef
        # The mission's probability of detection (its `--pod`): passes, remaining probability and POS.
        self.passes = Passes(heatmap, pod)
        self.pos_rounds: list[tuple[int, float]] = []
        # Drone ids are 0..agents: the roster's count in secure mode, `--agents` in open mode.
        self.agents = agents if agents is not None else MAX_DRONES
        self.target = target
        self.mission = mission
        self.pinned = mission is not None
        self.searched = bytearray(heatmap.width * heatmap.height)
        self.drones: dict[int, Drone] = {}
        self.claims: dict[int, int] = {}
        self.reached: dict[int, int] = {}
        # Drones claim the neighbour they step on every round, so most `Reached` are plain steps; a trip is
        # a target claimed in an earlier round than it was reached (the drone flew to it).
        self.claimed_at: dict[int, tuple[int, int]] = {}
        self.trips: dict[int, int] = {}
        self.found_history: list[tuple[float, float]] = []
        self.found_rounds: list[tuple[int, float]] = []
        self.start: float | None = None
        self.messages = 0
        self.by_kind: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        # Messages taken under a key zenoh relabelled on the way (read by its tail, not dropped).
        self.relabelled_keys = 0
        self.snapshots = 0
        # Summaries merged (done drones confirm maps with them instead of snapshots since session 9).
        self.summaries = 0
        self.ever_alive = False
        self._recent: deque[float] = deque()
        self._found_weight = 0.0
        # The operator's winning map update (None: the mission's own map), and every one adopted:
        # (time, round, description).
        self.update: dict[str, Any] | None = None
        self.update_log: list[tuple[float, int, str]] = []

    # --- derived values ---------------------------------------------------------------------------------

    @property
    def found(self) -> float:
        """Share of the total weight searched, 0..1 (eq. 1 of docs/model.md); after an operator update, of
        the updated map's weight, as the drones count it."""
        if self.update is not None:
            prior = self.prior()
            total = sum(prior)
            return sum(w for w, s in zip(prior, self.searched) if s) / total if total > 0 else 0.0
        total = self.heatmap.total
        return self._found_weight / total if total > 0 else 0.0

    @property
    def pod(self) -> float:
        """The mission's probability of detection, as given to the observer."""
        return self.passes.pod

    @property
    def pos(self) -> float:
        """The probability of success of the passes heard, 0..1 (the found share at P = 1)."""
        return self.passes.pos

    def _reached_is_final(self, cell: int) -> bool:
        """Whether `cell` can no longer be claimed: reached, at P = 1 (below it a reached cell keeps
        remaining probability and may be claimed again, as in `coordinator-free/src/claims.rs`)."""
        return self.pod >= 1.0 and cell in self.reached

    @property
    def round(self) -> int:
        """The highest round any drone reported."""
        return max((d.round for d in self.drones.values()), default=0)

    def alive_ids(self) -> list[int]:
        """Drones whose liveliness token is present."""
        return sorted(i for i, d in self.drones.items() if d.alive)

    def rate(self, now: float) -> float:
        """Messages received in the last second."""
        while self._recent and self._recent[0] < now - 1.0:
            self._recent.popleft()
        return float(len(self._recent))

    def ended(self) -> bool:
        """Drones were seen and none is alive any more."""
        return self.ever_alive and not self.alive_ids()

    def dropped_summary(self) -> str:
        """The skipped input in words: "dropped: none" or "dropped: 3 (2 undecodable, 1 foreign)"."""
        total = sum(self.dropped.values())
        if total == 0:
            return "dropped: none"
        causes = ", ".join(f"{n} {cause}" for cause, n in self.dropped.most_common() if n)
        return f"dropped: {total} ({causes})"

    def status_line(self, now: float) -> str:
        """One line for `--text`: round, found % (and POS below P = 1), alive drones, messages per second."""
        t = now - self.start if self.start is not None else 0.0
        alive = self.alive_ids()
        modes = ",".join(f"{i}:{self.drones[i].mode}" for i in sorted(self.drones))
        mission = f"{self.mission:016x}" if self.mission is not None else "-"
        pos = f"POS {self.pos * 100:5.1f}% (POD {self.pod:g}) " if self.pod < 1.0 else ""
        return (
            f"t={t:6.1f}s mission {mission} round {self.round:4d} found {self.found * 100:5.1f}% {pos}"
            f"alive {len(alive)} {alive} msgs/s {self.rate(now):5.0f} dropped {sum(self.dropped.values())} "
            f"modes {modes or '-'}"
        )

    # --- input --------------------------------------------------------------------------------------------

    def _mark(self, cell: int) -> None:
        if not self.searched[cell]:
            self.searched[cell] = 1
            self._found_weight += self.heatmap.weights[cell]
            self.passes.on_searched(cell)

    def _cell_ok(self, cell: int) -> bool:
        return 0 <= cell < len(self.searched)

    def _accept_mission(self, mission: int) -> bool:
        if self.mission is None:
            self.mission = mission
        if mission != self.mission:
            self.dropped["foreign"] += 1
            return False
        return True

    def _known(self, i: int) -> bool:
        """Whether `i` is a drone id of the mission (0..agents)."""
        return 0 <= i < self.agents

    def _drone(self, i: int) -> Drone:
        return self.drones.setdefault(i, Drone(i))

    def _bits(self, bits: list[int]) -> bool:
        n = len(self.searched)
        if len(bits) != (n + 7) // 8:
            return False
        for i in range(n):
            if bits[i >> 3] >> (i & 7) & 1:
                self._mark(i)
        return True

    def on_payload(self, data: bytes, now: float, key: str | None = None) -> Message | None:
        """Decodes and applies one payload that arrived under `key`; returns the message, or None when it
        was counted and skipped. As in the drones, a message must come under its own sender's key
        (`swarm/v6/<mission>/<kind>/<sender>`, or for a state or claim of a tiled mission
        `.../<kind>/<tx>/<ty>/<sender>`, docs/protocol.md), else it is an impersonation."""
        self.messages += 1
        self._recent.append(now)
        # A tick frame (under a `tick` key) is checked as a whole, like one message (its key binds its
        # header), then each message in it is applied as if it had come alone; the frame is returned.
        framed = key is not None and is_frame_key(key)
        try:
            got = decode_frame(data, self.agents) if framed else decode(data, self.agents)
        except OversizedError:
            self.dropped["oversized"] += 1
            return None
        except VersionError:
            self.dropped["version"] += 1
            return None
        except DecodeError:
            self.dropped["undecodable"] += 1
            return None
        shape = {"header": got["header"], "body": {"Tick": None}} if framed else got
        fit = "own" if key is None else key_match(key, shape)
        if fit == "other":
            self.dropped["impersonation"] += 1
            return None
        if fit == "relabelled":
            self.relabelled_keys += 1
        applied = [self.apply(m, now) for m in (frame_messages(got) if framed else [got])]
        return got if any(applied) else None

    def _poi(self, cell: int) -> str | None:
        """Why a claim/release/reached cell is unusable (off the grid, or of zero weight), or None."""
        if not self._cell_ok(cell):
            return "off_grid"
        return None if self.heatmap.weights[cell] > 0 else "unknown_poi"

    def apply(self, msg: Message, now: float) -> bool:
        """Merges one decoded message; False (and counted) when it was not usable."""
        if self.start is None:
            self.start = now
        h = msg["header"]
        if not self._accept_mission(h["mission"]):
            return False
        if "MapUpdate" in msg["body"]:
            return self._on_operator(h["sender"], msg["body"]["MapUpdate"], now)
        if not self._known(h["sender"]):
            self.dropped["unknown_drone"] += 1
            return False
        ((kind, v),) = msg["body"].items()
        # A drone enters the view with its first usable message, so forged senders leave no trace.
        d = self.drones.get(h["sender"]) or Drone(h["sender"])
        cause = getattr(self, f"_on_{kind.lower()}")(d, v)
        if cause is None:
            self.by_kind[kind] += 1
            self.drones.setdefault(d.id, d)
            d.last_heard = now
            d.incarnation = max(d.incarnation, h["incarnation"])
        else:
            self.dropped[cause] += 1
        if not self.found_history or self.found_history[-1][1] != self.found:
            self.found_history.append((now, self.found))
            self.found_rounds.append((self.round, self.found))
        if not self.pos_rounds or self.pos_rounds[-1][1] != self.pos:
            self.pos_rounds.append((self.round, self.pos))
        return cause is None

    def _on_state(self, d: Drone, v: dict[str, Any]) -> str | None:
        x, y = v["x"], v["y"]
        if not (x < self.heatmap.width and y < self.heatmap.height):
            return "off_grid"
        if v["target"] is not None and not self._cell_ok(v["target"]):
            return "off_grid"
        if v["round"] < d.round and d.x is not None:
            return None  # an older state overtaken by a newer one
        if (x, y) != (d.x, d.y):
            d.trail.append((x, y))
        d.x, d.y, d.round, d.mode, d.battery, d.target = x, y, v["round"], v["mode"], v["battery"], v["target"]
        self._mark(y * self.heatmap.width + x)
        if v["round"] == 0:
            self.passes.on_spawn(y * self.heatmap.width + x)  # a drone before its first move stands on it
        if v["target"] is not None and not self._reached_is_final(v["target"]):
            self.claims[d.id] = v["target"]
        elif v["target"] is None:
            self.claims.pop(d.id, None)
        return None

    def _on_searched(self, d: Drone, v: dict[str, Any]) -> str | None:
        cells = [vis["cell"] for vis in v["visits"]]
        if not all(self._cell_ok(c) for c in cells):
            return "off_grid"
        for c in cells:
            self._mark(c)
        for vis in v["visits"]:
            self.passes.on_visit(d.id, vis["cell"], vis["count"])
        return None

    def _on_claim(self, d: Drone, v: dict[str, Any]) -> str | None:
        if (cause := self._poi(v["cell"])) is not None:
            return cause
        if not self._reached_is_final(v["cell"]):
            self.claims[d.id] = v["cell"]
            if self.claimed_at.get(d.id, (None, 0))[0] != v["cell"]:
                self.claimed_at[d.id] = (v["cell"], v["round"])
        return None

    def _on_release(self, d: Drone, v: dict[str, Any]) -> str | None:
        if (cause := self._poi(v["cell"])) is not None:
            return cause
        if self.claims.get(d.id) == v["cell"]:
            del self.claims[d.id]
        return None

    def _on_reached(self, d: Drone, v: dict[str, Any]) -> str | None:
        cell = v["cell"]
        if (cause := self._poi(cell)) is not None:
            return cause
        self.reached.setdefault(cell, d.id)
        claimed = self.claimed_at.get(d.id)
        if claimed is not None and claimed[0] == cell and v["round"] > claimed[1]:
            self.trips.setdefault(cell, d.id)
        self._mark(cell)
        for holder, c in list(self.claims.items()):
            if c == cell and (holder == d.id or self.pod >= 1.0):
                del self.claims[holder]
        return None

    def _on_digest(self, d: Drone, v: dict[str, Any]) -> str | None:
        return None if self._bits(v["bits"]) else "off_grid"

    def _on_summary(self, d: Drone, v: dict[str, Any]) -> str | None:
        """A done drone's summary: its hashes and totals only confirm maps between drones; what it
        carries (whole counters of some drones, searched cells no counter names) merges into the view."""
        if len(v["buckets"]) != SUMMARY_BUCKETS:
            return "oversized"
        named = [c["drone"] for c in v["counts"]] + [entry["drone"] for entry in v["landings"]]
        if not all(self._known(i) for i in named):
            return "unknown_drone"
        cells = [vis["cell"] for c in v["counts"] for vis in c["visits"]] + list(v["unlanded"])
        if not all(self._cell_ok(c) for c in cells):
            return "off_grid"
        self.summaries += 1
        for c in v["counts"]:
            for vis in c["visits"]:
                self._mark(vis["cell"])
                self.passes.on_visit(c["drone"], vis["cell"], vis["count"])
        for c in v["unlanded"]:
            self._mark(c)
        return None

    def _on_snapshot(self, d: Drone, v: dict[str, Any]) -> str | None:
        named = [c["drone"] for c in v["counts"]] + [c[0] for c in v["claims"]]
        if not all(self._known(i) for i in named):
            return "unknown_drone"
        if not all(self._cell_ok(vis["cell"]) for c in v["counts"] for vis in c["visits"]):
            return "off_grid"
        # The drones drop a snapshot that relays a forged update, and so does the view.
        if v.get("update") is not None and not self._authentic(v["update"]):
            return "bad_signature"
        if not self._bits(v["bits"]):
            return "off_grid"
        self.snapshots += 1
        for c in v["counts"]:
            for vis in c["visits"]:
                self.passes.on_visit(c["drone"], vis["cell"], vis["count"])
        if v.get("update") is not None:
            self.take_update(v["update"], self.start or 0.0)
        for holder, _inc, round_, cell in v["claims"]:
            if self._cell_ok(cell) and not self._reached_is_final(cell) and holder not in self.claims:
                self.claims[holder] = cell
                self.claimed_at.setdefault(holder, (cell, round_))
        return None

    def _on_operator(self, sender: int, v: dict[str, Any], now: float) -> bool:
        """An operator's map update: only the operator's id may send one (the drones' rule too)."""
        if sender != OPERATOR_ID:
            self.dropped["unauthorised"] += 1
            return False
        if not updates.fits(v, self.heatmap.width, self.heatmap.height):
            self.dropped["bad_update"] += 1
            return False
        if not self._authentic(v):
            self.dropped["bad_signature"] += 1
            return False
        self.by_kind["MapUpdate"] += 1
        self.take_update(v, now)
        return True

    def _authentic(self, v: dict[str, Any]) -> bool:
        """Whether update `v` may be shown: always in an open mission; signed by the operator in a secure one."""
        return self.operator_key is None or (
            self.mission is not None and self.operator_key.signed(self.mission, v)
        )

    def take_update(self, v: dict[str, Any], now: float) -> bool:
        """Adopts `v` if its version is greater than the one shown; returns whether it did."""
        if self.update is not None and self.update["version"] >= v["version"]:
            return False
        self.update = v
        self.update_log.append((now, self.round, updates.describe(v)))
        self.passes.reweight(self.prior())
        return True

    def prior(self) -> list[float]:
        """The weights the drones plan on: the heatmap through the operator's update, if one came."""
        hm = self.heatmap
        if self.update is None:
            return list(hm.weights)
        return updates.layered(list(hm.weights), hm.width, hm.height, self.update)

    def on_liveliness(self, key: str, put: bool, now: float) -> bool:
        """A liveliness token appeared (`put`) or went; False (and counted) for a foreign or odd key."""
        m = _ALIVE.match(key)
        if not m:
            self.dropped["foreign"] += 1
            return False
        if not self._accept_mission(int(m.group(1), 16)):
            return False
        if not self._known(int(m.group(2))):
            self.dropped["unknown_drone"] += 1
            return False
        if self.start is None:
            self.start = now
        d = self._drone(int(m.group(2)))
        inc = int(m.group(3), 16)
        if put:
            d.alive, d.incarnation = True, max(d.incarnation, inc)
            self.ever_alive = True
        elif inc >= d.incarnation:
            d.alive = False
            self.claims.pop(d.id, None)
        return True


# A summary travels with the digests, under the `digest` key (`swarm_proto::Body::kind`).
TOPIC_KIND = {"Claim": "claim", "Release": "claim", "Reached": "claim", "MapUpdate": "update", "Summary": "digest"}


SPATIAL_KINDS = ("state", "claim", FRAME_KIND)
"""The kinds a tiled mission (`--tile-cells`) publishes under the sender's tile (`swarm_proto::topics`)."""


def is_frame_key(key: str) -> bool:
    """Whether `key` is a tick frame's (`.../tick/<id>`, or `.../tick/<tx>/<ty>/<id>` under tiles; also as the
    tail of a key zenoh relabelled): whose payload is decoded with `decode_frame`."""
    parts = key.split("/")
    return (len(parts) >= 2 and parts[-2] == FRAME_KIND) or (len(parts) >= 4 and parts[-4] == FRAME_KIND)


def key_match(key: str, msg: Message) -> str:
    """How `key` stands to the keys the message's sender publishes it under (`swarm_proto::topics::key_match`):
    "own" (its own key, or for a state or claim a tiled key of any tile), "relabelled" (under the
    mission's root and only *ending* as one of those, like `.../searched/34/state/41` for drone 41's
    state: a key zenoh relabelled on the way, read by its tail, docs/protocol.md) or "other"."""
    root, kind, sender = expected_key(msg).rsplit("/", 2)
    if not key.startswith(root + "/"):
        return "other"
    parts = key[len(root) + 1:].split("/")
    if parts[-1] != sender:
        return "other"
    if len(parts) >= 2 and parts[-2] == kind:
        return "own" if len(parts) == 2 else "relabelled"
    plain = all(p.isdigit() and str(int(p)) == p and int(p) < 65536 for p in parts[-3:-1])
    if kind in SPATIAL_KINDS and len(parts) >= 4 and parts[-4] == kind and plain:
        return "own" if len(parts) == 4 else "relabelled"
    return "other"


def is_senders_key(key: str, msg: Message) -> bool:
    """Whether `key` is one the message's sender publishes it under (`swarm_proto::topics::is_key_of`):
    its own key, or for a state or claim a tiled key of any tile."""
    return key_match(key, msg) == "own"


def is_relabelled_key(key: str, msg: Message) -> bool:
    """Whether `key` is one zenoh relabelled on the way from the message's sender (see `key_match`)."""
    return key_match(key, msg) == "relabelled"


def expected_key(msg: Message) -> str:
    """The key a message's sender publishes it under (`swarm_proto::topics::of`)."""
    h = msg["header"]
    (kind,) = msg["body"]
    return f"swarm/v6/{h['mission']:016x}/{TOPIC_KIND.get(kind, kind.lower())}/{h['sender']}"


def now() -> float:
    """Wall-clock seconds (what recordings are stamped with)."""
    return time.time()

"""The zenoh side: a client session that only subscribes and queries, never publishes.

The observer joins as a zenoh *client* of the one drone it connects to (`swarm-lab launch` prints that
drone's endpoint); a peer routes every other drone's messages and snapshot replies to its clients. Multicast
scouting is off and nothing listens, so no packet leaves the machine and no drone can connect to us.
In a secure mission (`--secure DIR`) it connects over mutual TLS with the read-only `observer` credential
from `swarm-node keys`: the drones' access control lets it subscribe and query, never publish.
Callbacks run on zenoh threads: they only put events on a queue, which the caller drains.
"""

from __future__ import annotations

import json
import queue
from pathlib import Path
import threading
import time
from dataclasses import dataclass
from typing import Any

from .decode import MAX_MESSAGE_BYTES

KEY_ALL = "swarm/v6/**"
KEY_ALIVE = "swarm/v6/*/alive/**"


def mission_keys(mission: int | None) -> tuple[str, str, str]:
    """(data, liveliness, snapshot query) key expressions, for one mission or every one."""
    m = "*" if mission is None else f"{mission:016x}"
    if mission is None:
        return KEY_ALL, KEY_ALIVE, "swarm/v6/*/snapshot/*"
    return f"swarm/v6/{m}/**", f"swarm/v6/{m}/alive/**", f"swarm/v6/{m}/snapshot/*"


@dataclass
class Event:
    """Something that arrived: a data payload, a snapshot reply, or a liveliness change."""

    kind: str  # "data", "reply", "alive", "gone"
    key: str
    payload: bytes
    t: float


class ObserverError(RuntimeError):
    """The observer could not join the swarm; the message says why."""


def credential(secure: Path) -> tuple[Path, Path, Path]:
    """(CA certificate, observer certificate, observer key) from a `swarm-node keys` directory."""
    files = (secure / "ca.pem", secure / "observer" / "cert.pem", secure / "observer" / "key.pem")
    for f in files:
        if not f.is_file():
            raise ObserverError(f"{f} is missing: --secure takes a directory made by `swarm-node keys --out DIR`")
    return files


def config(endpoint: str, secure: Path | None = None) -> Any:
    """A zenoh client config: connect to `endpoint`, listen on nothing, multicast scouting off; with
    `secure`, mutual TLS with the observer's credential."""
    import zenoh

    if (secure is not None) != endpoint.startswith("tls/"):
        raise ObserverError(
            f"endpoint {endpoint}: a secure mission is reached at tls/ADDRESS:PORT with --secure DIR, "
            "an open one at tcp/ADDRESS:PORT without it"
        )
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps("client"))
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("listen/endpoints", json.dumps([]))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    # Reassemble no message larger than the protocol's largest plus zenoh's framing, as the drones do
    # (zenoh's default is 1 GiB, held whole before the observer sees a byte of it).
    c.insert_json5("transport/link/rx/max_message_size", str(MAX_MESSAGE_BYTES + (64 << 10)))
    if secure is not None:
        ca, cert, key = credential(secure)
        tls = {
            "root_ca_certificate": str(ca),
            "connect_certificate": str(cert),
            "connect_private_key": str(key),
            "enable_mtls": True,
            # Drones' certificates name the drone, not an address (see docs/security.md).
            "verify_name_on_connect": False,
        }
        c.insert_json5("transport/link/protocols", json.dumps(["tls"]))
        c.insert_json5("transport/link/tls", json.dumps(tls))
    return c


class Link:
    """An open session with its subscribers; events land on `self.events`."""

    def __init__(
        self, endpoint: str, mission: int | None, connect_timeout: float = 15.0, secure: Path | None = None
    ) -> None:
        import zenoh

        self.events: queue.Queue[Event] = queue.Queue(maxsize=100_000)
        self.overflow = 0
        self.mission = mission
        deadline = time.monotonic() + connect_timeout
        last: Exception | None = None
        while True:
            try:
                self.session = zenoh.open(config(endpoint, secure))
                break
            except Exception as e:  # zenoh raises ZError; the drone may not be listening yet
                last = e
                if time.monotonic() >= deadline:
                    raise ObserverError(
                        f"could not connect to {endpoint} within {connect_timeout:.0f} s ({last}); "
                        "is a swarm running there? `swarm-lab launch` prints its observer endpoint"
                    ) from None
                time.sleep(0.2)
        data_key, alive_key, _ = mission_keys(mission)
        self._subs = [
            self.session.declare_subscriber(data_key, self._on_data),
            self.session.liveliness().declare_subscriber(alive_key, self._on_alive, history=True),
        ]

    def _put(self, ev: Event) -> None:
        try:
            self.events.put_nowait(ev)
        except queue.Full:
            self.overflow += 1

    def _on_data(self, sample: Any) -> None:
        self._put(Event("data", str(sample.key_expr), sample.payload.to_bytes(), time.time()))

    def _on_alive(self, sample: Any) -> None:
        import zenoh

        kind = "alive" if sample.kind == zenoh.SampleKind.PUT else "gone"
        self._put(Event(kind, str(sample.key_expr), b"", time.time()))

    def query_snapshots(self, mission: int | None, timeout: float = 2.0) -> None:
        """Asks every drone for its snapshot (in the background); replies arrive as "reply" events."""

        def run() -> None:
            import zenoh

            _, _, key = mission_keys(mission)
            try:
                replies = self.session.get(
                    key,
                    target=zenoh.QueryTarget.ALL,
                    consolidation=zenoh.ConsolidationMode.NONE,
                    timeout=timeout,
                )
                for r in replies:
                    if r.ok is not None:
                        self._put(Event("reply", str(r.ok.key_expr), r.ok.payload.to_bytes(), time.time()))
            except Exception:  # a session closing under the query; the live stream still works
                pass

        threading.Thread(target=run, name="snapshot-query", daemon=True).start()

    def close(self) -> None:
        """Undeclares everything and closes the session."""
        try:
            for s in self._subs:
                s.undeclare()
            self.session.close()
        except Exception:
            pass

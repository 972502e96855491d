"""A small postcard decoder (and encoder) for the swarm wire protocol, version 6.

The schema is `swarm-proto/src/lib.rs` (described in `docs/protocol.md`). A decoded message has exactly the
shape serde_json gives the Rust `Envelope`, so the golden `.json` files written by the Rust tests compare
equal to what this module decodes from the matching `.bin` files:

    {"header": {"version": 6, "mission": ..., "sender": 3, "incarnation": ...},
     "body": {"State": {"round": 12, "x": 4, "y": 29, "battery": 88, "mode": "Searching", "target": 905, "update": 0}}}

Postcard: unsigned integers wider than a byte are LEB128 varints, `u8` is one raw byte, an `Option` is a
byte 0/1 then the value, a `Vec` is a varint length then the elements, an enum a varint variant index then
its fields, structs and tuples their fields in order, an `f32` four little-endian IEEE 754 bytes.
"""

from __future__ import annotations

import struct
from typing import Any, Callable

PROTOCOL_VERSION = 6
# Bucket hashes in a summary (`swarm_proto::SUMMARY_BUCKETS`).
SUMMARY_BUCKETS = 8
MAX_MESSAGE_BYTES = 4 << 20

MODES: list[str] = ["Waiting", "Searching", "Returning", "Charging", "Dead", "Done", "Ready"]
BODIES: list[str] = [
    "State",
    "Searched",
    "Claim",
    "Release",
    "Reached",
    "Digest",
    "Snapshot",
    "MapUpdate",
    "Summary",
]
LAYERS: list[str] = ["Heatmap", "Clues"]
# The sender id of every operator map update (`swarm_proto::OPERATOR_ID`).
OPERATOR_ID = 0xFFFF

Message = dict[str, Any]


class DecodeError(ValueError):
    """Bytes that are not one complete, well-formed message of protocol version 6."""


class OversizedError(DecodeError):
    """A snapshot naming more drones (counters or claims) than the mission has: it repeats entries only to
    cost memory, so it is refused before any of them is built (the drones count it as `oversized`)."""


class VersionError(DecodeError):
    """A well-formed header of another protocol version."""

    def __init__(self, version: int) -> None:
        super().__init__(f"protocol version {version}, expected {PROTOCOL_VERSION}")
        self.version = version


class _Reader:
    """A cursor over the bytes with postcard's primitive readers."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def byte(self) -> int:
        if self.pos >= len(self.data):
            raise DecodeError(f"message ends early at byte {self.pos}")
        b = self.data[self.pos]
        self.pos += 1
        return b

    def varint(self, bits: int) -> int:
        """An unsigned LEB128 varint that must fit in `bits` bits (postcard's u16/u32/u64)."""
        max_bytes = (bits + 6) // 7
        value = 0
        for i in range(max_bytes):
            b = self.byte()
            value |= (b & 0x7F) << (7 * i)
            if b & 0x80 == 0:
                if value >> bits:
                    raise DecodeError(f"varint at byte {self.pos - i - 1} overflows u{bits}")
                return value
        raise DecodeError(f"varint at byte {self.pos - max_bytes} longer than {max_bytes} bytes")

    def u8(self) -> int:
        return self.byte()

    def u16(self) -> int:
        return self.varint(16)

    def u32(self) -> int:
        return self.varint(32)

    def u64(self) -> int:
        return self.varint(64)

    def f32(self) -> float:
        if self.pos + 4 > len(self.data):
            raise DecodeError(f"message ends early at byte {self.pos}")
        (v,) = struct.unpack_from("<f", self.data, self.pos)
        self.pos += 4
        return float(v)

    def option(self, inner: Callable[[], Any]) -> Any:
        tag = self.byte()
        if tag == 0:
            return None
        if tag == 1:
            return inner()
        raise DecodeError(f"option tag {tag} at byte {self.pos - 1} (expected 0 or 1)")

    def vec(self, inner: Callable[[], Any], limit: int | None = None) -> list[Any]:
        n = self.varint(64)
        # Every element takes at least one byte: a longer length is a lie, not a reason to allocate.
        if n > len(self.data) - self.pos:
            raise DecodeError(f"sequence of {n} elements at byte {self.pos} exceeds the message")
        if limit is not None and n > limit:
            raise OversizedError(f"{n} entries at byte {self.pos}, more than the mission's {limit} drones")
        return [inner() for _ in range(n)]

    def variant(self, names: list[str], what: str) -> str:
        at = self.pos
        i = self.varint(32)
        if i >= len(names):
            raise DecodeError(f"unknown {what} variant {i} at byte {at}")
        return names[i]


def _header(r: _Reader) -> dict[str, int]:
    return {"version": r.u16(), "mission": r.u64(), "sender": r.u16(), "incarnation": r.u64()}


def _visit(r: _Reader) -> dict[str, int]:
    return {"cell": r.u32(), "count": r.u32()}


def _update(r: _Reader) -> dict[str, Any]:
    """An operator's map update: its version, its layer (a whole heatmap, or clue disks) and the operator's
    signature (ASN.1 DER ECDSA bytes; empty in open mode), which `signature.py` checks in a secure mission."""
    version = r.u64()
    kind = r.variant(LAYERS, "layer")
    if kind == "Heatmap":
        layer: Any = r.vec(r.f32)
    else:
        layer = r.vec(lambda: {"x": r.u16(), "y": r.u16(), "radius": r.u16(), "weight": r.f32()})
    return {"version": version, "layer": {kind: layer}, "signature": r.vec(r.u8)}


def _counts(r: _Reader, drones: int | None) -> list[dict[str, Any]]:
    return r.vec(lambda: {"drone": r.u16(), "visits": r.vec(lambda: _visit(r))}, drones)


def _summary(r: _Reader, drones: int | None) -> dict[str, Any]:
    """A done drone's summary of its map: searched count, the layer's (version, content hash), one hash
    per bucket of drones (`SUMMARY_BUCKETS`), the mask of the buckets it details, the landings total and
    counters' hash of each drone of those buckets, the counters it carries, and the searched cells no
    counter names (`swarm_proto::Summary`)."""
    return {
        "round": r.u32(),
        "searched": r.u32(),
        "layer": r.option(lambda: [r.u64(), r.u64()]),
        "buckets": r.vec(r.u64),
        "detailed": r.byte(),
        "landings": r.vec(
            lambda: {"drone": r.u16(), "total": r.u64(), "counters_hash": r.u64()},
            drones,
        ),
        "counts": _counts(r, drones),
        "unlanded": r.vec(r.u32),
    }


def _body(r: _Reader, drones: int | None) -> dict[str, Any]:
    kind = r.variant(BODIES, "body")
    if kind == "State":
        v: dict[str, Any] = {
            "round": r.u32(),
            "x": r.u16(),
            "y": r.u16(),
            "battery": r.option(r.u32),
            "mode": r.variant(MODES, "mode"),
            "target": r.option(r.u32),
            "update": r.u64(),
        }
    elif kind == "Searched":
        v = {"seq": r.u32(), "round": r.u32(), "visits": r.vec(lambda: _visit(r))}
    elif kind in ("Claim", "Release", "Reached"):
        v = {"round": r.u32(), "cell": r.u32()}
    elif kind == "Digest":
        v = {"round": r.u32(), "searched": r.u32(), "bits": r.vec(r.u8)}
    elif kind == "MapUpdate":
        v = _update(r)
    elif kind == "Summary":
        v = _summary(r, drones)
    else:
        v = {
            "round": r.u32(),
            "bits": r.vec(r.u8),
            "counts": _counts(r, drones),
            "claims": r.vec(lambda: [r.u16(), r.u64(), r.u32(), r.u32()], drones),
            "update": r.option(lambda: _update(r)),
        }
    return {kind: v}


def _start(data: bytes) -> tuple[_Reader, dict[str, int]]:
    """A reader past the header every payload starts with, once its size and version are checked."""
    if len(data) > MAX_MESSAGE_BYTES:
        raise DecodeError(f"message of {len(data)} bytes exceeds the {MAX_MESSAGE_BYTES}-byte limit")
    r = _Reader(bytes(data))
    header = _header(r)
    if header["version"] != PROTOCOL_VERSION:
        raise VersionError(header["version"])
    return r, header


def _end(r: _Reader) -> None:
    if r.pos != len(r.data):
        raise DecodeError(f"{len(r.data) - r.pos} trailing bytes after the message")


def decode(data: bytes, drones: int | None = None) -> Message:
    """Decodes one whole message; raises `DecodeError` (or `VersionError`) naming the cause, and
    `OversizedError` for a snapshot with more counters or claims than `drones` (the mission's size)."""
    r, header = _start(data)
    body = _body(r, drones)
    _end(r)
    return {"header": header, "body": body}


FRAME_KIND = "tick"
"""The key segment tick frames travel under (`swarm_proto::frame::FRAME_KIND`)."""
FRAMABLE = ("State", "Searched", "Claim", "Release", "Reached")
"""The kinds a tick frame may carry: those a drone sends every tick (`swarm_proto::frame::framable`)."""


def decode_frame(data: bytes, drones: int | None = None) -> dict[str, Any]:
    """Decodes a tick frame (one drone's messages of one tick under one header, published under its
    `tick` key): `{"header": ..., "bodies": [body, ...]}`, the shape serde_json gives `TickFrame`."""
    r, header = _start(data)
    bodies = r.vec(lambda: _body(r, drones))
    _end(r)
    for b in bodies:
        ((kind, _),) = b.items()
        if kind not in FRAMABLE:
            raise DecodeError(f"a tick frame may not carry a {kind} message")
    return {"header": header, "bodies": bodies}


def frame_messages(frame: dict[str, Any]) -> list[Message]:
    """The messages a decoded tick frame stands for, in order."""
    return [{"header": frame["header"], "body": b} for b in frame["bodies"]]


# --- encoding (tests and tools: bad payloads, synthetic messages) ---------------------------------------


def _varint(value: int, bits: int) -> bytes:
    if value < 0 or value >> bits:
        raise ValueError(f"{value} does not fit in u{bits}")
    out = bytearray()
    while True:
        b = value & 0x7F
        value >>= 7
        if value:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _opt(v: int | None, bits: int) -> bytes:
    return b"\x00" if v is None else b"\x01" + _varint(v, bits)


def _vec(items: list[Any], enc: Callable[[Any], bytes]) -> bytes:
    return _varint(len(items), 64) + b"".join(enc(i) for i in items)


def _enc_visit(v: dict[str, int]) -> bytes:
    return _varint(v["cell"], 32) + _varint(v["count"], 32)


def _f32(v: float) -> bytes:
    return struct.pack("<f", v)


def encode_layer(layer: dict[str, Any]) -> bytes:
    """An update's layer as postcard bytes: what the operator's signature covers, after the mission and
    version (`MapUpdate::signed_message` in swarm-proto)."""
    ((kind, items),) = layer.items()
    out = _varint(LAYERS.index(kind), 32)
    if kind == "Heatmap":
        return out + _vec(items, _f32)
    return out + _vec(
        items,
        lambda c: _varint(c["x"], 16) + _varint(c["y"], 16) + _varint(c["radius"], 16) + _f32(c["weight"]),
    )


def _enc_update(u: dict[str, Any]) -> bytes:
    out = _varint(u["version"], 64) + encode_layer(u["layer"])
    return out + _vec(u.get("signature", []), lambda b: bytes([b]))


def _enc_counts(counts: list[dict[str, Any]]) -> bytes:
    return _vec(counts, lambda c: _varint(c["drone"], 16) + _vec(c["visits"], _enc_visit))


def _enc_summary(v: dict[str, Any]) -> bytes:
    layer = v.get("layer")
    return (
        _varint(v["round"], 32)
        + _varint(v["searched"], 32)
        + (b"\x00" if layer is None else b"\x01" + _varint(layer[0], 64) + _varint(layer[1], 64))
        + _vec(v["buckets"], lambda h: _varint(h, 64))
        + bytes([v["detailed"]])
        + _vec(
            v["landings"],
            lambda l: _varint(l["drone"], 16) + _varint(l["total"], 64) + _varint(l["counters_hash"], 64),
        )
        + _enc_counts(v["counts"])
        + _vec(v["unlanded"], lambda c: _varint(c, 32))
    )


def _enc_header(h: dict[str, int]) -> bytes:
    return (
        _varint(h["version"], 16)
        + _varint(h["mission"], 64)
        + _varint(h["sender"], 16)
        + _varint(h["incarnation"], 64)
    )


def encode(msg: Message) -> bytes:
    """Encodes a message of the shape `decode` returns (the inverse of `decode`)."""
    return _enc_header(msg["header"]) + _enc_body(msg["body"])


def encode_frame(frame: dict[str, Any]) -> bytes:
    """Encodes a tick frame of the shape `decode_frame` returns (its inverse)."""
    return _enc_header(frame["header"]) + _vec(frame["bodies"], _enc_body)


def _enc_body(body: dict[str, Any]) -> bytes:
    ((kind, v),) = body.items()
    out = _varint(BODIES.index(kind), 32)
    if kind == "State":
        out += (
            _varint(v["round"], 32)
            + _varint(v["x"], 16)
            + _varint(v["y"], 16)
            + _opt(v["battery"], 32)
            + _varint(MODES.index(v["mode"]), 32)
            + _opt(v["target"], 32)
            + _varint(v.get("update", 0), 64)
        )
    elif kind == "Searched":
        out += _varint(v["seq"], 32) + _varint(v["round"], 32) + _vec(v["visits"], _enc_visit)
    elif kind in ("Claim", "Release", "Reached"):
        out += _varint(v["round"], 32) + _varint(v["cell"], 32)
    elif kind == "Digest":
        out += _varint(v["round"], 32) + _varint(v["searched"], 32) + _vec(v["bits"], lambda b: bytes([b]))
    elif kind == "MapUpdate":
        out += _enc_update(v)
    elif kind == "Summary":
        out += _enc_summary(v)
    else:
        out += (
            _varint(v["round"], 32)
            + _vec(v["bits"], lambda b: bytes([b]))
            + _enc_counts(v["counts"])
            + _vec(
                v["claims"],
                lambda c: _varint(c[0], 16) + _varint(c[1], 64) + _varint(c[2], 32) + _varint(c[3], 32),
            )
            + (b"\x00" if v.get("update") is None else b"\x01" + _enc_update(v["update"]))
        )
    return out

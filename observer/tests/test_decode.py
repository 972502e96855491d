"""The Python decoder against the Rust golden vectors, and bad payloads (counted and skipped, never fatal)."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from swarm_observer import heatmap
from swarm_observer.decode import (
    PROTOCOL_VERSION,
    DecodeError,
    VersionError,
    decode,
    decode_frame,
    encode,
    encode_frame,
    frame_messages,
)
from swarm_observer.state import MissionState

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "swarm-proto" / "tests" / "golden"
NAMES = ["state", "searched", "claim", "release", "reached", "digest", "snapshot", "summary", "update", "tick"]


def golden(name: str) -> tuple[bytes, dict]:
    return (GOLDEN / f"{name}.bin").read_bytes(), json.loads((GOLDEN / f"{name}.json").read_text())


def test_every_golden_vector_is_present() -> None:
    index = (GOLDEN / "index.txt").read_text().split()
    assert index[::2] == NAMES, "a message kind was added or renamed: decode it here too"


@pytest.mark.parametrize("name", [n for n in NAMES if n != "tick"])
def test_golden_bin_decodes_to_the_golden_json(name: str) -> None:
    data, expected = golden(name)
    assert decode(data) == expected
    assert encode(expected) == data


def test_the_golden_tick_frame_decodes_to_its_json_and_its_messages() -> None:
    data, expected = golden("tick")
    assert decode_frame(data) == expected
    assert encode_frame(expected) == data
    # Its messages are the golden state, searched delta and claim, in that order.
    assert frame_messages(expected) == [golden(n)[1] for n in ("state", "searched", "claim")]
    with pytest.raises(DecodeError):
        decode(data)


def test_a_frame_is_applied_as_its_messages_and_checked_under_its_key() -> None:
    hm = heatmap.Heatmap(name="t", width=40, height=40, weights=[1.0] * 1600)
    data, frame = golden("tick")
    root = f"swarm/v6/{frame['header']['mission']:016x}"
    st = MissionState(hm)
    assert st.on_payload(data, 1.0, f"{root}/tick/3") == frame
    assert st.by_kind["State"] == 1 and st.by_kind["Searched"] == 1 and st.by_kind["Claim"] == 1
    assert st.on_payload(data, 1.0, f"{root}/tick/4/5/3") == frame, "a tiled frame"
    assert st.on_payload(data, 1.0, f"{root}/tick/2") is None
    assert st.dropped["impersonation"] == 1
    # A digest may not ride in a frame.
    digest = golden("digest")[1]["body"]
    assert st.on_payload(encode_frame({**frame, "bodies": [digest]}), 1.0, f"{root}/tick/3") is None
    assert st.dropped["undecodable"] == 1


def test_index_hex_matches_the_bin_files() -> None:
    for line in (GOLDEN / "index.txt").read_text().splitlines():
        name, hexed = line.split()
        assert (GOLDEN / f"{name}.bin").read_bytes().hex() == hexed


def _state_msg(mission: int = 7, sender: int = 1, x: int = 2, y: int = 3, target: int | None = None) -> dict:
    return {
        "header": {"version": PROTOCOL_VERSION, "mission": mission, "sender": sender, "incarnation": 99},
        "body": {"State": {"round": 4, "x": x, "y": y, "battery": None, "mode": "Searching", "target": target,
                           "update": 0}},
    }


BAD = {
    "empty": b"",
    "truncated": golden("state")[0][:-1],
    "trailing": golden("claim")[0] + b"\x00",
    "option tag 2": golden("state")[0][:-4] + b"\x02" + golden("state")[0][-3:],
    "unknown body": bytes.fromhex("06ef9bafcdf8acd191010380e4ca91af33") + b"\x08\x00\x00",
    "unknown layer": bytes.fromhex("06ef9bafcdf8acd191010380e4ca91af33") + b"\x07\x01\x02\x00",
    "short f32": bytes.fromhex("06ef9bafcdf8acd191010380e4ca91af33") + b"\x07\x01\x00\x01\x00\x00",
    "u16 overflow": b"\xff\xff\x7f",
    "endless varint": b"\x01" + b"\xff" * 11,
    "huge vector": bytes.fromhex("06ef9bafcdf8acd191010380e4ca91af3305") + b"\x01\x01\xff\xff\xff\xff\x0f",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_payloads_raise_a_decode_error_naming_the_cause(name: str) -> None:
    with pytest.raises(DecodeError) as e:
        decode(BAD[name])
    assert str(e.value)


def test_another_version_is_recognised_from_the_header() -> None:
    msg = _state_msg()
    msg["header"]["version"] = 1
    with pytest.raises(VersionError, match="version 1"):
        decode(encode(msg))


def test_random_bytes_never_escape_as_anything_but_decode_errors() -> None:
    rng = random.Random(5)
    good = [golden(n)[0] for n in NAMES]
    for i in range(3000):
        if i % 2:
            b = bytearray(rng.choice(good))
            b[rng.randrange(len(b))] = rng.randrange(256)
            data = bytes(b[: rng.randrange(len(b) + 1)])
        else:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(40)))
        try:
            decode(data)
        except DecodeError:
            pass


def test_the_state_counts_and_skips_what_it_cannot_use() -> None:
    st = MissionState(heatmap.load(), mission=7)
    for data in BAD.values():
        assert st.on_payload(data, 1.0) is None
    assert st.dropped["undecodable"] == len(BAD)
    other_version = _state_msg()
    other_version["header"]["version"] = 2
    assert st.on_payload(encode(other_version), 1.0) is None
    assert st.on_payload(encode(_state_msg(mission=8)), 1.0) is None
    assert st.on_payload(encode(_state_msg(x=30)), 1.0) is None
    assert st.on_payload(encode(_state_msg(target=900)), 1.0) is None
    assert not st.on_liveliness("swarm/v6/zz/alive/1/x", True, 1.0)
    claim_zero = {"header": _state_msg()["header"], "body": {"Claim": {"round": 1, "cell": 0}}}
    assert st.heatmap.weights[0] == 0 and st.on_payload(encode(claim_zero), 1.0) is None
    assert st.dropped == {"undecodable": len(BAD), "version": 1, "foreign": 2, "off_grid": 2, "unknown_poi": 1}
    assert not st.drones, "a rejected message must not add a drone"
    assert st.on_payload(encode(_state_msg(target=95)), 2.0) is not None
    assert st.drones[1].x == 2 and st.claims == {1: 95}
    assert st.searched[3 * 30 + 2] == 1


def test_a_message_under_another_drones_key_is_impersonation() -> None:
    st = MissionState(heatmap.load(), mission=7)
    msg = encode(_state_msg(sender=1))
    assert st.on_payload(msg, 1.0, "swarm/v6/0000000000000007/state/2") is None
    assert st.on_payload(msg, 1.0, "swarm/v6/0000000000000007/digest/1") is None
    assert st.dropped == {"impersonation": 2} and not st.drones
    assert st.on_payload(msg, 1.0, "swarm/v6/0000000000000007/state/1") is not None
    claim = {"header": _state_msg()["header"], "body": {"Claim": {"round": 5, "cell": 23}}}
    assert st.on_payload(encode(claim), 1.0, "swarm/v6/0000000000000007/claim/1") is not None


def test_the_first_mission_heard_is_followed_when_none_is_given() -> None:
    st = MissionState(heatmap.load())
    st.on_payload(encode(_state_msg(mission=11)), 1.0)
    st.on_payload(encode(_state_msg(mission=12)), 1.0)
    assert st.mission == 11 and st.dropped["foreign"] == 1


def test_the_bundled_heatmap_copy_matches_the_repo_and_the_drones_total() -> None:
    shipped = heatmap.PACKAGE_DATA / heatmap.DEFAULT_NAME
    assert shipped.read_bytes() == (REPO / "assets" / "heatmaps" / heatmap.DEFAULT_NAME).read_bytes()
    hm = heatmap.load(shipped)
    assert (hm.width, hm.height) == (30, 30)
    assert hm.total == pytest.approx(691.0)  # coordinator-free's bundled test: total_weight() == 691


def test_a_bad_heatmap_names_file_and_line(tmp_path: Path) -> None:
    p = tmp_path / "bad.csv"
    p.write_text("1,2\n3,x\n")
    with pytest.raises(heatmap.HeatmapError, match=r"bad.csv: line 2"):
        heatmap.load(p)


def test_a_summary_comes_under_the_digest_key_and_merges_what_it_carries() -> None:
    st = MissionState(heatmap.load(), mission=7)
    summary = {
        "header": _state_msg()["header"],
        "body": {
            "Summary": {
                "round": 9,
                "searched": 3,
                "layer": None,
                "buckets": [0, 5, 2**64 - 1, 0, 0, 0, 0, 0],
                "detailed": 0b110,
                "landings": [
                    {"drone": 1, "total": 2, "counters_hash": 3},
                    {"drone": 2, "total": 1, "counters_hash": 2**64 - 1},
                ],
                "counts": [{"drone": 2, "visits": [{"cell": 40, "count": 1}]}],
                "unlanded": [41],
            }
        },
    }
    data = encode(summary)
    assert decode(data) == summary
    assert st.on_payload(data, 1.0, "swarm/v6/0000000000000007/summary/1") is None
    assert st.dropped == {"impersonation": 1}
    assert st.on_payload(data, 1.0, "swarm/v6/0000000000000007/digest/1") is not None
    assert st.summaries == 1 and st.searched[40] == 1 and st.searched[41] == 1
    off = dict(summary["body"]["Summary"], unlanded=[30 * 30])
    assert st.on_payload(encode({"header": summary["header"], "body": {"Summary": off}}), 2.0) is None
    assert st.dropped["off_grid"] == 1
    short = dict(summary["body"]["Summary"], buckets=[0] * 7)
    assert st.on_payload(encode({"header": summary["header"], "body": {"Summary": short}}), 3.0) is None
    assert st.dropped["oversized"] == 1

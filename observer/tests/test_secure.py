"""The observer in a secure mission (`swarm-lab launch --secure`): it joins with its read-only credential
and sees every drone, and the operator's update the real `swarm-node operator` signed, while the same
credential, used to publish forged "every cell searched" digests in the drones' names, changes nothing.
Real processes, as in test_live.py."""

from __future__ import annotations

import json
import re
import subprocess
import threading
import time
from pathlib import Path

import pytest

from swarm_observer.decode import OPERATOR_ID, PROTOCOL_VERSION, encode
from swarm_observer.net import ObserverError, config

from test_live import DRONES, ENV, SWARM_NODE, Procs, lab, observer

CELLS = 900  # the bundled 30x30 map


def forge(endpoint: str, keys: Path, fingerprint: int, stop: threading.Event, sent: list[int]) -> None:
    """Publishes, with the observer's credential, digests marking every cell searched in each live
    drone's name (incarnations learnt from the drones' liveliness tokens)."""
    import zenoh

    victims: dict[int, int] = {}
    root = f"swarm/v6/{fingerprint:016x}"

    def alive(sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        victims[int(parts[4])] = int(parts[5], 16)

    deadline = time.monotonic() + 20
    while True:
        try:
            session = zenoh.open(config(endpoint, keys))
            break
        except zenoh.ZError:  # the drones may not be listening yet
            if time.monotonic() > deadline or stop.is_set():
                raise
            time.sleep(0.2)
    with session as s:
        s.liveliness().declare_subscriber(f"{root}/alive/**", alive, history=True)
        while not stop.is_set():
            for sender, inc in list(victims.items()):
                msg = {
                    "header": {"version": PROTOCOL_VERSION, "mission": fingerprint, "sender": sender,
                               "incarnation": inc},
                    "body": {"Digest": {"round": 1, "searched": CELLS, "bits": [0xFF] * (CELLS // 8 + 1)}},
                }
                s.put(f"{root}/digest/{sender}", encode(msg))
                sent.append(sender)
            time.sleep(0.05)


def test_the_observer_credential_reads_a_secure_mission_but_cannot_steer_it(tmp_path: Path) -> None:
    if not SWARM_NODE.exists():
        pytest.fail(f"{SWARM_NODE} is missing: run `cargo build --release --workspace --bins` (scripts/test.sh does)")
    keys, reports, rec = tmp_path / "keys", tmp_path / "reports", tmp_path / "obs.jsonl"
    subprocess.run([str(SWARM_NODE), "keys", "--out", str(keys), "--agents", str(DRONES)], check=True,
                   capture_output=True, timeout=30)
    procs = Procs()
    stop, sent = threading.Event(), []
    attacker: threading.Thread | None = None
    try:
        launch = procs.start(
            # The real `swarm-node operator` signs a clue at round 5: the observer must verify and show it.
            lab("launch", "--agents", str(DRONES), "--secure", str(keys), "--dir", str(reports), "--tick-ms",
                "100", "--timeout-s", "60", "--target", "0.95",
                "--operator-at", "5:--clue-cell 20,20 --radius-cells 3 --weight 8"),
            stdout=subprocess.PIPE,
        )
        assert launch.stdout is not None
        first = launch.stdout.readline()
        m = re.match(r"observer endpoint: (tls/127\.0\.0\.1:\d+) \(mission ([0-9a-f]{16}), credentials", first)
        assert m, f"launch did not print the secure observer endpoint first: {first!r}"
        endpoint, fingerprint = m.group(1), int(m.group(2), 16)
        obs = procs.start(
            observer("--connect", endpoint, "--secure", str(keys), "--text", "--timeout", "60", "--record", str(rec)),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        )
        attacker = threading.Thread(target=forge, args=(endpoint, keys, fingerprint, stop, sent), daemon=True)
        attacker.start()
        out, err = obs.communicate(timeout=90)
        rest, _ = launch.communicate(timeout=30)
    finally:
        stop.set()
        if attacker is not None:
            attacker.join(timeout=20)  # closes its zenoh session before the interpreter exits
        procs.kill_all()
    assert "mission succeeded" in rest, rest
    assert obs.returncode == 0, err
    assert any(f"alive {DRONES} {list(range(DRONES))}" in line for line in out.splitlines()), out
    assert re.search(r"^operator update v\d+: clues 20,20 r3 x8 ", out, re.M), f"the signed update was not shown: {out}"
    assert "bad_signature" not in out, out
    senders = {json.loads(line)["msg"]["header"]["sender"] for line in rec.read_text().splitlines()[1:]
               if json.loads(line)["type"] == "msg"}
    assert senders == set(range(DRONES)) | {OPERATOR_ID}, senders
    assert set(sent) == set(range(DRONES)), "the attacker never learnt the drones' incarnations"
    for i in range(DRONES):
        r = json.loads((reports / f"drone-{i}.json").read_text())
        assert r["searched_cells"] < CELLS // 2, f"forged digests were merged: {r['searched_cells']} cells"


def test_the_endpoint_scheme_must_match_the_mode(tmp_path: Path) -> None:
    with pytest.raises(ObserverError, match="tls/"):
        config("tcp/127.0.0.1:7447", tmp_path)
    with pytest.raises(ObserverError, match="missing"):
        config("tls/127.0.0.1:7447", tmp_path)

"""The operator's signature on map updates, checked by the observer as a secure drone checks it: over the
mission, version and layer, with the key of a certificate the mission CA signed for `operator`. The keys
here are made as `swarm-node keys` makes them (ECDSA P-384); test_secure.py checks an update the real
`swarm-node operator` signed."""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import Any

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from swarm_observer import heatmap
from swarm_observer.decode import OPERATOR_ID, PROTOCOL_VERSION, encode
from swarm_observer.signature import OperatorKey, SignatureError, signed_message
from swarm_observer.state import MissionState

MISSION = 0x0123_4567_89AB_CDEF
CLUE = {"Clues": [{"x": 25, "y": 4, "radius": 2, "weight": 30.0}]}


def _cert(name: str, key: ec.EllipticCurvePrivateKey, issuer: x509.Name, signer: ec.EllipticCurvePrivateKey,
          ca: bool) -> x509.Certificate:
    now = datetime.datetime.now(datetime.timezone.utc)
    b = (x509.CertificateBuilder()
         .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
         .issuer_name(issuer).public_key(key.public_key()).serial_number(x509.random_serial_number())
         .not_valid_before(now - datetime.timedelta(days=1)).not_valid_after(now + datetime.timedelta(days=30)))
    if ca:
        b = b.add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
    return b.sign(signer, hashes.SHA384())


def credentials(d: Path, name: str = "operator", curve: ec.EllipticCurve = ec.SECP384R1(),
                ca_key: ec.EllipticCurvePrivateKey | None = None) -> ec.EllipticCurvePrivateKey:
    """A mission directory like `swarm-node keys` writes (ca.pem, operator/cert.pem); returns the
    operator's private key."""
    ca_key = ca_key or ec.generate_private_key(ec.SECP384R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "swarm mission CA")])
    ca = _cert("swarm mission CA", ca_key, ca_name, ca_key, ca=True)
    op_key = ec.generate_private_key(curve)
    (d / "operator").mkdir(parents=True, exist_ok=True)
    (d / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    op = _cert(name, op_key, ca_name, ca_key, ca=False)
    (d / "operator" / "cert.pem").write_bytes(op.public_bytes(serialization.Encoding.PEM))
    return op_key


def signed(key: ec.EllipticCurvePrivateKey, update: dict[str, Any], mission: int = MISSION) -> dict[str, Any]:
    h = hashes.SHA256() if key.curve.name == "secp256r1" else hashes.SHA384()
    return {**update, "signature": list(key.sign(signed_message(mission, update), ec.ECDSA(h)))}


def update_msg(update: dict[str, Any]) -> dict[str, Any]:
    return {"header": {"version": PROTOCOL_VERSION, "mission": MISSION, "sender": OPERATOR_ID, "incarnation": 1},
            "body": {"MapUpdate": update}}


@pytest.mark.parametrize("curve", [ec.SECP384R1(), ec.SECP256R1()], ids=["P-384", "P-256"])
def test_only_the_operators_signature_over_this_update_and_mission_verifies(tmp_path: Path, curve) -> None:
    op = credentials(tmp_path, curve=curve)
    key = OperatorKey.from_credentials(tmp_path)
    u = signed(op, {"version": 3, "layer": CLUE})
    assert key.signed(MISSION, u)
    assert not key.signed(MISSION + 1, u), "signed for another mission"
    assert not key.signed(MISSION, {**u, "version": 4}), "another version"
    assert not key.signed(MISSION, {**u, "layer": {"Clues": [{**CLUE["Clues"][0], "weight": 31.0}]}}), "another layer"
    assert not key.signed(MISSION, {**u, "signature": []}), "no signature"
    assert not key.signed(MISSION, {**u, "signature": [0x30, 0x06, 0x02, 0x01, 0x01, 0x02, 0x01, 0x02]}), "made up"
    other = signed(ec.generate_private_key(curve), {"version": 3, "layer": CLUE})
    assert not key.signed(MISSION, other), "another key's signature"


def test_the_signed_bytes_are_the_label_mission_version_and_layer() -> None:
    # `MapUpdate::signed_message` for version 2 of the layer Heatmap([0.0, 1.5]) (swarm-proto's golden
    # snapshot relays this layer): postcard's variant 0, length 2, two f32 LE.
    layer = b"\x00\x02" + b"\x00\x00\x00\x00" + b"\x00\x00\xc0\x3f"
    want = b"swarm map update v3" + MISSION.to_bytes(8, "little") + (2).to_bytes(8, "little") + layer
    assert signed_message(MISSION, {"version": 2, "layer": {"Heatmap": [0.0, 1.5]}}) == want


def test_a_certificate_the_mission_ca_did_not_sign_or_for_another_name_is_refused(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    credentials(a)
    credentials(b)
    (a / "operator" / "cert.pem").write_bytes((b / "operator" / "cert.pem").read_bytes())
    with pytest.raises(SignatureError, match=r"a/operator/cert.pem: not signed by the mission CA .*a/ca.pem"):
        OperatorKey.from_credentials(a)
    credentials(b, name="drone-1")
    with pytest.raises(SignatureError, match=r"common name \['drone-1'\], expected \['operator'\]"):
        OperatorKey.from_credentials(b)
    (b / "operator" / "cert.pem").unlink()
    with pytest.raises(SignatureError, match=r"b/operator/cert.pem is missing"):
        OperatorKey.from_credentials(b)
    (b / "operator" / "cert.pem").write_text("not a certificate\n")
    with pytest.raises(SignatureError, match=r"b/operator/cert.pem: not a PEM certificate"):
        OperatorKey.from_credentials(b)


def test_a_secure_view_shows_only_signed_updates_and_drops_snapshots_relaying_forgeries(tmp_path: Path) -> None:
    op = credentials(tmp_path)
    st = MissionState(heatmap.load(), mission=MISSION, operator_key=OperatorKey.from_credentials(tmp_path))
    forged = {"version": 9, "layer": CLUE, "signature": []}
    assert st.on_payload(encode(update_msg(forged)), 1.0) is None
    assert st.dropped["bad_signature"] == 1 and st.update is None
    good = signed(op, {"version": 5, "layer": CLUE})
    assert st.on_payload(encode(update_msg(good)), 2.0) is not None
    assert st.update is not None and st.update["version"] == 5
    snap = {"header": {"version": PROTOCOL_VERSION, "mission": MISSION, "sender": 2, "incarnation": 1},
            "body": {"Snapshot": {"round": 9, "searched": 1, "bits": [1] + [0] * 112,
                                  "counts": [{"drone": 2, "visits": [{"cell": 0, "count": 1}]}], "claims": [],
                                  "update": {**forged, "version": 12}}}}
    assert st.on_payload(encode(snap), 3.0) is None, "a snapshot relaying a forged update is dropped whole"
    assert st.dropped["bad_signature"] == 2 and st.update["version"] == 5 and st.searched[0] == 0
    # The same update unsigned is shown in an open mission (updates carry no signature there).
    open_view = MissionState(heatmap.load(), mission=MISSION)
    assert open_view.on_payload(encode(update_msg(forged)), 1.0) is not None and open_view.update["version"] == 9

"""The operator's signature over a map update, checked as the drones check it (docs/security.md).

In a secure mission every update must carry the operator's ECDSA signature over
`b"swarm map update v3" + mission (u64 LE) + version (u64 LE) + the layer's postcard bytes`
(`MapUpdate::signed_message` in swarm-proto). The observer reads the operator's public key from
`DIR/operator/cert.pem`, after checking that the mission CA (`DIR/ca.pem`) signed it and that it names
`operator`, exactly as a secure drone does before it starts; an update without a valid signature is then
dropped and counted (`bad_signature`), so the view never shows a forgery the drones refuse.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from .decode import encode_layer

# `swarm_proto::UPDATE_SIGNING_LABEL`: the signature covers it, so no other signed bytes pass for an update.
UPDATE_SIGNING_LABEL = b"swarm map update v3"
OPERATOR = "operator"
# The curves `swarm-node keys` may make, each with the hash the drones verify it with (ring's pairs).
_HASHES: dict[str, type[hashes.HashAlgorithm]] = {"secp256r1": hashes.SHA256, "secp384r1": hashes.SHA384}


class SignatureError(ValueError):
    """The operator's certificate cannot be trusted or used; the message names the file and why."""


def signed_message(mission: int, update: dict[str, Any]) -> bytes:
    """The bytes the operator signs for `update` in `mission`."""
    return (
        UPDATE_SIGNING_LABEL
        + mission.to_bytes(8, "little")
        + update["version"].to_bytes(8, "little")
        + encode_layer(update["layer"])
    )


def _load(path: Path) -> x509.Certificate:
    try:
        return x509.load_pem_x509_certificate(path.read_bytes())
    except FileNotFoundError:
        raise SignatureError(
            f"{path} is missing: a secure observer checks the operator's map updates against it "
            "(copy it, not operator/key.pem, from the `swarm-node keys` directory)"
        ) from None
    except ValueError as e:
        raise SignatureError(f"{path}: not a PEM certificate: {e}") from None


class OperatorKey:
    """The operator's public key, which checks an update's signature."""

    def __init__(self, key: ec.EllipticCurvePublicKey) -> None:
        if key.curve.name not in _HASHES:
            raise SignatureError(f"the operator's key is on {key.curve.name}, not P-256 or P-384")
        self._key = key
        self._hash = _HASHES[key.curve.name]

    @classmethod
    def from_credentials(cls, secure: Path) -> OperatorKey:
        """The key in `secure/operator/cert.pem`, once `secure/ca.pem` is shown to have signed it."""
        ca_path, cert_path = secure / "ca.pem", secure / OPERATOR / "cert.pem"
        ca, cert = _load(ca_path), _load(cert_path)
        try:
            cert.verify_directly_issued_by(ca)
        except (ValueError, TypeError, InvalidSignature):
            raise SignatureError(f"{cert_path}: not signed by the mission CA {ca_path}") from None
        names = [a.value for a in cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)]
        if names != [OPERATOR]:
            raise SignatureError(f"{cert_path}: common name {names}, expected ['{OPERATOR}']")
        key = cert.public_key()
        if not isinstance(key, ec.EllipticCurvePublicKey):
            raise SignatureError(f"{cert_path}: not an ECDSA key")
        return cls(key)

    def signed(self, mission: int, update: dict[str, Any]) -> bool:
        """Whether `update` carries this key's signature for `mission` (a changed version, layer or mission,
        or a missing or made-up signature, fails)."""
        try:
            self._key.verify(bytes(update["signature"]), signed_message(mission, update), ec.ECDSA(self._hash()))
        except (InvalidSignature, ValueError):
            return False
        return True

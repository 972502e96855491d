//! The operator's public key and the check of a map update's signature.
//!
//! A pure function over bytes (ring's ECDSA verification, for the key types `swarm-node keys` makes:
//! rcgen's default, P-384 with SHA-384, and P-256 with SHA-256), so the I/O-free core checks an update
//! wherever it arrives: from the operator directly, in a snapshot a peer publishes, or in a reply to a
//! late joiner's query. The shell only reads the key from the mission's credential directory.

use ring::signature::{
    ECDSA_P256_SHA256_ASN1, ECDSA_P384_SHA384_ASN1, EcdsaVerificationAlgorithm, UnparsedPublicKey,
};
use swarm_proto::MapUpdate;

/// Bytes of an uncompressed SEC1 P-256 point: the tag 0x04, then x and y of 32 bytes each.
pub const P256_POINT_BYTES: usize = 65;

/// Bytes of an uncompressed SEC1 P-384 point: the tag 0x04, then x and y of 48 bytes each.
pub const P384_POINT_BYTES: usize = 97;

/// Why bytes are no public key.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum KeyError {
    /// Not an uncompressed P-256 or P-384 point.
    #[error(
        "an ECDSA public key is an uncompressed point starting with 0x04, of {P256_POINT_BYTES} bytes (P-256) or {P384_POINT_BYTES} (P-384); got {len} bytes"
    )]
    NotEcdsa {
        /// Bytes given.
        len: usize,
    },
}

/// The curves (each with its hash) a key may be on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Curve {
    P256,
    P384,
}

/// An ECDSA public key (P-256 with SHA-256 or P-384 with SHA-384, by its size) that checks ASN.1 DER
/// signatures: the operator's over its updates, or the mission CA's over a certificate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EcdsaKey {
    curve: Curve,
    point: Vec<u8>,
}

impl EcdsaKey {
    /// The key from its uncompressed SEC1 point (a certificate's subjectPublicKey bits).
    pub fn from_sec1(point: &[u8]) -> Result<Self, KeyError> {
        let curve = match point.len() {
            P256_POINT_BYTES => Curve::P256,
            P384_POINT_BYTES => Curve::P384,
            len => return Err(KeyError::NotEcdsa { len }),
        };
        if point.first() != Some(&0x04) {
            return Err(KeyError::NotEcdsa { len: point.len() });
        }
        Ok(EcdsaKey {
            curve,
            point: point.to_vec(),
        })
    }

    /// Whether `signature` (ASN.1 DER) is this key's over `message`.
    pub fn verifies(&self, message: &[u8], signature: &[u8]) -> bool {
        let alg: &'static EcdsaVerificationAlgorithm = match self.curve {
            Curve::P256 => &ECDSA_P256_SHA256_ASN1,
            Curve::P384 => &ECDSA_P384_SHA384_ASN1,
        };
        UnparsedPublicKey::new(alg, &self.point)
            .verify(message, signature)
            .is_ok()
    }
}

/// The operator credential's public key, which every update of a secure mission must be signed for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OperatorKey(EcdsaKey);

impl OperatorKey {
    /// The operator's key from its uncompressed SEC1 point (its certificate's subjectPublicKey bits).
    pub fn from_sec1(point: &[u8]) -> Result<Self, KeyError> {
        EcdsaKey::from_sec1(point).map(OperatorKey)
    }

    /// Whether `update.signature` is this key's signature over the update for `mission`
    /// ([`MapUpdate::signed_message`]): a changed version, layer or mission, or a missing or made-up
    /// signature, fails.
    pub fn signed(&self, mission: u64, update: &MapUpdate) -> bool {
        self.0
            .verifies(&update.signed_message(mission), &update.signature)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use ring::rand::SystemRandom;
    use ring::signature::{ECDSA_P384_SHA384_ASN1_SIGNING, EcdsaKeyPair, KeyPair};
    use swarm_proto::Layer;

    /// A fresh operator key pair, as `swarm-node keys` makes one (P-384), for tests.
    pub(crate) fn key_pair() -> EcdsaKeyPair {
        let rng = SystemRandom::new();
        let pkcs8 =
            EcdsaKeyPair::generate_pkcs8(&ECDSA_P384_SHA384_ASN1_SIGNING, &rng).expect("pkcs8");
        EcdsaKeyPair::from_pkcs8(&ECDSA_P384_SHA384_ASN1_SIGNING, pkcs8.as_ref(), &rng)
            .expect("key pair")
    }

    /// `pair`'s public key as drones hold it.
    pub(crate) fn public(pair: &EcdsaKeyPair) -> OperatorKey {
        OperatorKey::from_sec1(pair.public_key().as_ref()).expect("a P-256 point")
    }

    /// `u` signed by `pair` for `mission`, as `swarm-node operator` signs it.
    pub(crate) fn sign(pair: &EcdsaKeyPair, mission: u64, mut u: MapUpdate) -> MapUpdate {
        let sig = pair
            .sign(&SystemRandom::new(), &u.signed_message(mission))
            .expect("sign");
        u.signature = sig.as_ref().to_vec();
        u
    }

    #[test]
    fn only_the_operators_signature_over_this_update_and_mission_verifies() {
        let pair = key_pair();
        let key = public(&pair);
        let u = sign(
            &pair,
            7,
            MapUpdate {
                version: 3,
                layer: Layer::Heatmap(vec![1.0, 2.0]),
                signature: vec![],
            },
        );
        assert!(key.signed(7, &u));
        assert!(!key.signed(8, &u), "signed for another mission");
        let mut tampered = u.clone();
        tampered.layer = Layer::Heatmap(vec![2.0, 1.0]);
        assert!(!key.signed(7, &tampered), "another layer");
        let mut newer = u.clone();
        newer.version = 4;
        assert!(!key.signed(7, &newer), "another version");
        let mut unsigned = u.clone();
        unsigned.signature.clear();
        assert!(!key.signed(7, &unsigned), "no signature");
        let other = sign(&key_pair(), 7, unsigned);
        assert!(!key.signed(7, &other), "another key's signature");
        assert!(OperatorKey::from_sec1(&[4; 33]).is_err());
        assert!(OperatorKey::from_sec1(&[2; 97]).is_err());
        // A P-256 key (the other curve a mission CA may use) checks P-256 signatures.
        let rng = SystemRandom::new();
        let alg = &ring::signature::ECDSA_P256_SHA256_ASN1_SIGNING;
        let pkcs8 = EcdsaKeyPair::generate_pkcs8(alg, &rng).expect("pkcs8");
        let p256 = EcdsaKeyPair::from_pkcs8(alg, pkcs8.as_ref(), &rng).expect("key pair");
        let sig = p256.sign(&rng, b"tbs").expect("sign");
        let key = EcdsaKey::from_sec1(p256.public_key().as_ref()).expect("P-256");
        assert!(key.verifies(b"tbs", sig.as_ref()) && !key.verifies(b"tbz", sig.as_ref()));
    }
}

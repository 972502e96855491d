//! The operator's signature on map updates (docs/security.md, "The operator credential").
//!
//! `swarm-node operator --secure DIR` signs each update with `DIR/operator/key.pem` (ECDSA P-384 with
//! SHA-384, rcgen's default, as `swarm-node keys` makes it). A secure drone reads the public key from `DIR/operator/cert.pem`, after
//! checking that the certificate is the mission CA's (`DIR/ca.pem`) and names `operator`, and hands it to
//! its core, which checks every update wherever it arrives (`DroneCore::with_operator_key`).

use std::path::Path;

use anyhow::{Context, Result, bail};
use coordinator_free::operator_key::{EcdsaKey, OperatorKey};
use rcgen::{KeyPair, SigningKey};
use swarm_proto::MapUpdate;
use x509_parser::certificate::X509Certificate;
use x509_parser::pem::Pem;

use crate::secure::OPERATOR;

/// Reads a PEM certificate file.
fn read_pem(path: &Path) -> Result<Pem> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (_, pem) = x509_parser::pem::parse_x509_pem(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: not a PEM certificate: {e}", path.display()))?;
    Ok(pem)
}

fn parse<'a>(pem: &'a Pem, path: &Path) -> Result<X509Certificate<'a>> {
    pem.parse_x509()
        .map_err(|e| anyhow::anyhow!("{}: not an X.509 certificate: {e}", path.display()))
}

/// The operator's public key from the credential directory `dir`: `operator/cert.pem`, which must be
/// signed by `ca.pem` and name `operator`. A secure drone refuses to start without it: it could not
/// tell the operator's updates from made-up ones.
pub fn verifying_key(dir: &Path) -> Result<OperatorKey> {
    let ca_path = dir.join("ca.pem");
    let cert_path = dir.join(OPERATOR).join("cert.pem");
    let ca_pem = read_pem(&ca_path)?;
    let cert_pem = read_pem(&cert_path).context(
        "a secure drone checks the operator's map updates against this certificate: copy it \
         (not operator/key.pem) from the `swarm-node keys` directory",
    )?;
    let ca = parse(&ca_pem, &ca_path)?;
    let cert = parse(&cert_pem, &cert_path)?;
    // `swarm-node keys` makes an ECDSA CA (P-384 with SHA-384), whose signature is checked here.
    let ca_key = EcdsaKey::from_sec1(&ca.public_key().subject_public_key.data)
        .with_context(|| format!("{}: subjectPublicKey", ca_path.display()))?;
    if !ca_key.verifies(cert.tbs_certificate.as_ref(), &cert.signature_value.data) {
        bail!(
            "{}: not signed by the mission CA {}",
            cert_path.display(),
            ca_path.display()
        );
    }
    let names: Vec<&str> = cert
        .subject()
        .iter_common_name()
        .filter_map(|n| n.as_str().ok())
        .collect();
    if names != [OPERATOR] {
        bail!(
            "{}: common name {names:?}, expected [{OPERATOR:?}]",
            cert_path.display()
        );
    }
    OperatorKey::from_sec1(&cert.public_key().subject_public_key.data)
        .with_context(|| format!("{}: subjectPublicKey", cert_path.display()))
}

/// Signs `update` for `mission` with the operator's private key at `key_pem` (its signature field is
/// set; drones check it with [`verifying_key`]'s key).
pub fn sign(update: &mut MapUpdate, mission: u64, key_pem: &Path) -> Result<()> {
    let text = std::fs::read_to_string(key_pem)
        .with_context(|| format!("reading {}", key_pem.display()))?;
    let pair = KeyPair::from_pem(&text)
        .with_context(|| format!("{}: not a PEM private key", key_pem.display()))?;
    update.signature = pair
        .sign(&update.signed_message(mission))
        .with_context(|| format!("signing the update with {}", key_pem.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_proto::Layer;

    fn keys(agents: u16) -> (tempfile::TempDir, std::path::PathBuf) {
        let t = tempfile::tempdir().expect("tempdir");
        let dir = t.path().join("k");
        crate::keys::keys(&crate::keys::KeysArgs {
            out: dir.clone(),
            agents,
            days: 1,
            routers: 0,
        })
        .expect("keys");
        (t, dir)
    }

    #[test]
    fn the_operators_signature_verifies_with_its_certificates_key_and_no_other() {
        let (_t, dir) = keys(2);
        let key = verifying_key(&dir).expect("the operator's key");
        let mut u = MapUpdate {
            version: 9,
            layer: Layer::Heatmap(vec![1.0; 4]),
            signature: vec![],
        };
        sign(&mut u, 42, &dir.join("operator/key.pem")).expect("sign");
        assert!(key.signed(42, &u));
        assert!(!key.signed(43, &u), "another mission");
        // A drone's credential is no operator: its signature does not verify.
        let mut by_drone = u.clone();
        sign(&mut by_drone, 42, &dir.join("drone-1/key.pem")).expect("sign");
        assert!(!key.signed(42, &by_drone));
    }

    #[test]
    fn a_certificate_that_is_not_the_missions_operator_is_refused() {
        let (_t, dir) = keys(2);
        let (_u, other) = keys(2);
        // Another mission's operator certificate (another CA), or a drone's certificate in its place.
        for (from, says) in [
            (
                other.join("operator/cert.pem"),
                "not signed by the mission CA",
            ),
            (dir.join("drone-0/cert.pem"), "common name [\"drone-0\"]"),
        ] {
            let bytes = std::fs::read(&from).expect("read");
            std::fs::write(dir.join("operator/cert.pem"), bytes).expect("replace");
            let e = verifying_key(&dir).expect_err(says);
            assert!(format!("{e:#}").contains(says), "{e:#}");
        }
        std::fs::remove_file(dir.join("operator/cert.pem")).expect("rm");
        let e = verifying_key(&dir).expect_err("missing");
        assert!(format!("{e:#}").contains("operator/cert.pem"), "{e:#}");
    }
}

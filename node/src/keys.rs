//! `swarm-node keys`: a mission CA and its credentials, one per drone and one read-only for the observer.
//!
//! The directory it writes (see docs/security.md):
//!
//! ```text
//! DIR/roster.json            how many drones the CA signed for, and until when
//! DIR/ca.pem                 the mission CA's certificate: every drone and the observer trust only it
//! DIR/drone-<i>/cert.pem     drone i's certificate, common name "drone-<i>"
//! DIR/drone-<i>/key.pem      its private key (mode 0600)
//! DIR/observer/cert.pem      the observer's certificate, common name "observer" (client use only)
//! DIR/observer/key.pem
//! DIR/operator/...           the operator's, common name "operator" (client use only)
//! DIR/router-<k>/...         router k's (`swarm-node router --id K`), common name "router-<k>"
//! ```
//!
//! The CA's private key is never written: once the credentials are signed it is dropped, so nothing in
//! DIR can mint another drone. A mission that needs more drones gets a new directory.

use std::fs;
use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use time::{Duration, OffsetDateTime};

use crate::secure::{OBSERVER, OPERATOR, Roster, drone_name, router_name};

/// The longest validity `--days` accepts: ten years.
pub const MAX_DAYS: u64 = 3650;

fn days(s: &str) -> Result<u32, String> {
    crate::drone::args::bounded(s, 1, MAX_DAYS, "days").map(|d| d as u32)
}

fn agents(s: &str) -> Result<u16, String> {
    crate::drone::args::bounded(s, 1, u64::from(u16::MAX), "drones").map(|n| n as u16)
}

/// Options of `keys`.
#[derive(Args, Clone, Debug)]
pub struct KeysArgs {
    /// Directory to create; it must not exist yet (or be empty), so no mission's keys are overwritten.
    #[arg(long)]
    pub out: PathBuf,
    /// Drones in the mission: credentials for ids 0 .. N-1.
    #[arg(long, value_parser = agents)]
    pub agents: u16,
    /// Days the credentials stay valid (1 ..= 3650).
    #[arg(long, default_value_t = 30, value_parser = days)]
    pub days: u32,
    /// Zenoh routers (`swarm-node router`, `swarm-lab launch --routers K`): credentials for routers
    /// 0 .. K-1, each trusted to forward every member's messages.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u16).range(..=1024))]
    pub routers: u16,
}

/// Refuses bad counts and a destination that holds anything (keys are never overwritten); removes an
/// empty destination directory, so the finished one can be renamed into its place.
fn check_destination(args: &KeysArgs) -> Result<()> {
    if args.agents == 0 {
        bail!("--agents must be at least 1");
    }
    if !(1..=MAX_DAYS).contains(&u64::from(args.days)) {
        bail!("--days must be within 1..={MAX_DAYS}");
    }
    if args.out.exists() && !args.out.is_dir() {
        bail!(
            "{} exists and is not a directory; choose a new directory for the keys",
            args.out.display()
        );
    }
    if let Ok(mut entries) = fs::read_dir(&args.out) {
        if entries.next().is_some() {
            bail!(
                "{} already exists and is not empty; choose a new directory (keys are never overwritten)",
                args.out.display()
            );
        }
        fs::remove_dir(&args.out).with_context(|| format!("removing {}", args.out.display()))?;
    }
    Ok(())
}

/// Creates the mission CA and every credential in `args.out`, atomically: everything is written to a
/// temporary sibling directory first and renamed into place, so a failure leaves nothing half-made.
pub fn keys(args: &KeysArgs) -> Result<Roster> {
    check_destination(args)?;
    let parent = match args.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&parent).with_context(|| format!("creating {}", parent.display()))?;
    let tmp = tempfile::Builder::new()
        .prefix(".swarm-keys-")
        .tempdir_in(&parent)
        .with_context(|| format!("creating a temporary directory in {}", parent.display()))?;

    let now = OffsetDateTime::now_utc();
    // An hour of slack for clocks that are a little behind.
    let not_before = now - Duration::hours(1);
    let not_after = now + Duration::days(args.days as i64);

    let mut ca_params = CertificateParams::new(Vec::new())?;
    ca_params
        .distinguished_name
        .push(DnType::CommonName, "swarm mission CA");
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca_params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    ca_params.not_before = not_before;
    ca_params.not_after = not_after;
    let ca_key = KeyPair::generate()?;
    let ca_cert = ca_params.self_signed(&ca_key)?;
    let ca = Issuer::new(ca_params, ca_key);
    write_file(&tmp.path().join("ca.pem"), ca_cert.pem().as_bytes(), 0o644)?;

    let issue = |name: &str, server: bool| -> Result<()> {
        let mut p = CertificateParams::new(Vec::new())?;
        p.distinguished_name.push(DnType::CommonName, name);
        p.use_authority_key_identifier_extension = true;
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = vec![ExtendedKeyUsagePurpose::ClientAuth];
        if server {
            p.extended_key_usages
                .push(ExtendedKeyUsagePurpose::ServerAuth);
        }
        p.not_before = not_before;
        p.not_after = not_after;
        let key = KeyPair::generate()?;
        let cert = p.signed_by(&key, &ca)?;
        let dir = tmp.path().join(name);
        fs::create_dir(&dir).with_context(|| format!("creating {}", dir.display()))?;
        write_file(&dir.join("cert.pem"), cert.pem().as_bytes(), 0o644)?;
        write_file(&dir.join("key.pem"), key.serialize_pem().as_bytes(), 0o600)?;
        Ok(())
    };
    // Drones and routers accept links (server) and dial them (client).
    let servers = (0..args.agents).map(drone_name);
    servers
        .chain((0..args.routers).map(router_name))
        .try_for_each(|name| issue(&name, true))?;
    // The observer and the operator only connect: without server-auth usage drones take them as clients.
    [OBSERVER, OPERATOR]
        .iter()
        .try_for_each(|c| issue(c, false))?;
    let roster = Roster {
        format: Roster::FORMAT,
        agents: args.agents,
        not_after: not_after.unix_timestamp(),
        routers: args.routers,
    };
    write_file(
        &tmp.path().join("roster.json"),
        &serde_json::to_vec_pretty(&roster)?,
        0o644,
    )?;
    fs::set_permissions(tmp.path(), fs::Permissions::from_mode(0o755))?;
    // On failure `tmp` is dropped and so removed: no private key stays behind in a hidden sibling.
    fs::rename(tmp.path(), &args.out).with_context(|| {
        format!(
            "moving the new keys from {} to {}",
            tmp.path().display(),
            args.out.display()
        )
    })?;
    // Its path is now `args.out`'s: nothing left for the guard to remove.
    let _ = tmp.keep();
    Ok(roster)
}

fn write_file(path: &Path, bytes: &[u8], mode: u32) -> Result<()> {
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .with_context(|| format!("creating {}", path.display()))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .with_context(|| format!("writing {}", path.display()))
}

/// Prints what was made and how to use it.
pub fn print_keys(args: &KeysArgs, r: &Roster) {
    let d = args.out.display();
    println!(
        "mission credentials for drones 0..{}, the observer and the operator in {d} (valid {} days)",
        r.agents - 1,
        args.days
    );
    println!("  a drone needs {d}/ca.pem, {d}/roster.json and its own {d}/drone-<id>/");
    println!("  the observer needs {d}/ca.pem and {d}/observer/");
    println!(
        "  the operator (`swarm-node operator --secure {d}`) needs {d}/ca.pem and {d}/operator/"
    );
    if r.routers > 0 {
        println!(
            "  router k (`swarm-node router --id k --secure {d}`, k < {}) needs {d}/ca.pem, {d}/roster.json and {d}/router-<k>/",
            r.routers
        );
    }
    println!("  the CA's private key was not kept: nothing in {d} can sign another credential");
    println!("  run: swarm-lab launch --agents {} --secure {d}", r.agents);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_every_credential_and_never_overwrites() {
        let t = tempfile::tempdir().expect("tempdir");
        let out = t.path().join("k");
        let args = KeysArgs {
            out: out.clone(),
            agents: 3,
            days: 2,
            routers: 1,
        };
        let r = keys(&args).expect("keys");
        assert_eq!(r.agents, 3);
        assert_eq!(r.routers, 1);
        for name in ["drone-0", "drone-1", "drone-2", "observer", "router-0"] {
            assert!(out.join(name).join("cert.pem").is_file(), "{name}");
            let key = out.join(name).join("key.pem");
            let mode = fs::metadata(&key).expect("key").permissions().mode();
            assert_eq!(mode & 0o777, 0o600, "{name}'s key is private");
        }
        assert!(!out.join("drone-3").exists() && !out.join("router-1").exists());
        assert!(out.join("ca.pem").is_file());
        let err = keys(&args).expect_err("second run");
        assert!(err.to_string().contains("not empty"), "{err}");
        // Nothing but the new directory was left behind.
        let left: Vec<_> = fs::read_dir(t.path()).expect("ls").collect();
        assert_eq!(left.len(), 1);
    }

    #[test]
    fn a_file_in_the_way_is_refused_and_no_key_is_left_behind() {
        let t = tempfile::tempdir().expect("tempdir");
        let file = t.path().join("plain");
        fs::write(&file, b"not keys").expect("write");
        let args = KeysArgs {
            out: file.clone(),
            agents: 2,
            days: 2,
            routers: 0,
        };
        let err = keys(&args).expect_err("a regular file");
        assert!(err.to_string().contains("not a directory"), "{err}");
        assert_eq!(fs::read(&file).expect("read"), b"not keys");
        let left: Vec<_> = fs::read_dir(t.path())
            .expect("ls")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        assert!(
            left.iter().all(|n| !n.starts_with(".swarm-keys-")),
            "{left:?}"
        );
    }

    #[test]
    fn days_and_agents_are_bounded() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            keys: KeysArgs,
        }
        for bad in [
            &["--days", "3000000"][..],
            &["--days", "0"],
            &["--days", "3651"],
            &["--agents", "0"],
            &["--agents", "65536"],
        ] {
            let args = ["x", "--out", "k", "--agents", "2"].iter().chain(bad);
            let e = Cli::try_parse_from(args)
                .err()
                .unwrap_or_else(|| panic!("{bad:?} accepted"));
            assert_eq!(e.exit_code(), 2, "{bad:?}");
        }
        let ok = Cli::try_parse_from(["x", "--out", "k", "--agents", "2", "--days", "3650"])
            .expect("ten years");
        assert_eq!(ok.keys.days, 3650);
    }
}

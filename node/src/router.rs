//! `swarm-node router`: zenoh's own router (a session opened in router mode), for swarms too large for
//! one flat peer mesh (docs/scale.md).
//!
//! Drones attach to it as clients (`swarm-node run --client --connect ROUTER,FAILOVER`); routers link
//! to each other (`--connect` other routers). Zenoh's default regions (`gateway.south: "auto"`) put
//! the clients south of their router and the routers in one region, so a message crosses at most
//! drone -> router -> router -> drone, and a drone's cost no longer grows with the swarm. The router
//! holds no mission state: it forwards; the map and its anti-entropy stay in the drones.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use clap::builder::TypedValueParser;
use tracing::info;

use crate::drone::args::bounded;
use crate::drone::transport::{set_handshake_timeout, zenoh_config, zenoh_error};
use crate::secure::{
    Credentials, Role, Security, access_control_under, allow_routers, any_mission_root,
};

/// Sessions a router accepts by default (zenoh's default: 1000): a ground station's drones, its links
/// to the other routers, observers. Each session costs a file descriptor: past ~1000, raise the
/// process's `ulimit -n` too.
pub const MAX_SESSIONS: usize = 1024;

/// Connections a router accepts at once before their handshake ends (zenoh's default: 100; a drone's:
/// 512). A whole region's drones start together and dial their router at once: with 100, the 101st
/// of a launch was closed on arrival and had to retry. This many sockets fit one process's default
/// 1024 descriptors beside [`MAX_SESSIONS`] only because handshakes end in milliseconds.
pub const ACCEPT_PENDING: usize = 1024;

/// How long a handshake with a router may take, ms, both ways (zenoh's default: 10 s; a drone's: 2 s).
/// A router takes a whole region's TLS handshakes at once on a loaded machine; 10 s leaves it room,
/// and a connection that says nothing still gives its slot back.
pub const HANDSHAKE_MS: u64 = 10_000;

fn ms(s: &str) -> Result<u64, String> {
    bounded(s, 1, crate::drone::args::MAX_MS, "milliseconds")
}

/// Options of `router`.
#[derive(Args, Clone, Debug)]
pub struct RouterArgs {
    /// Endpoint to listen on, an explicit address such as tcp/127.0.0.1:7600 (tls/ with --secure).
    #[arg(long, env = "SWARM_ROUTER_LISTEN")]
    pub listen: String,
    /// Other routers to link to (comma-separated or repeated); zenoh redials them when a link drops.
    #[arg(long, value_delimiter = ',', env = "SWARM_ROUTER_CONNECT")]
    pub connect: Vec<String>,
    /// This router's number: its credential in secure mode is DIR/router-<id>/.
    #[arg(long, default_value_t = 0)]
    pub id: u16,
    /// Zenoh's lease, ms: a silent link is closed after it (use the drones' --lease-ms).
    #[arg(long, default_value_t = 1000, value_parser = ms)]
    pub lease_ms: u64,
    /// Most sessions at once (drones, other routers, observers).
    #[arg(long, default_value_t = MAX_SESSIONS, value_parser = clap::value_parser!(u16).range(1..).map(usize::from))]
    pub max_sessions: usize,
    /// Secure mode: mutual TLS with DIR/router-<id>/ and the roster's access control (from
    /// `swarm-node keys --routers N`): each drone may write only under its own id, checked here.
    #[arg(long, value_name = "DIR", env = "SWARM_SECURE")]
    pub secure: Option<PathBuf>,
    /// Allow open (unauthenticated) mode on a non-loopback address.
    #[arg(long, conflicts_with = "secure")]
    pub insecure: bool,
    /// Once listening, write this process's id to FILE (for launchers, which start drones after it).
    #[arg(long, value_name = "FILE")]
    pub ready_file: Option<PathBuf>,
}

/// The router's zenoh configuration: router mode, explicit listen and router links, multicast
/// scouting and gossip off (links are explicit, so nothing is learnt or advertised behind the
/// operator's back), the drones' message-size bound, and the limits of [`MAX_SESSIONS`],
/// [`ACCEPT_PENDING`] and [`HANDSHAKE_MS`].
pub fn router_config(args: &RouterArgs) -> Result<zenoh::Config> {
    let (security, roster) = match &args.secure {
        Some(dir) => {
            let creds = Credentials::load(dir, Role::Router(args.id))?;
            let roster = creds.roster.clone();
            let s = Security::Mutual { creds, acl: None };
            (s, Some(roster))
        }
        None => (
            Security::Open {
                insecure: args.insecure,
            },
            None,
        ),
    };
    let listen = std::slice::from_ref(&args.listen);
    let mut cfg = zenoh_config(listen, &args.connect, args.lease_ms, &security)?;
    set_handshake_timeout(&mut cfg, HANDSHAKE_MS)?;
    let mut set = |k: &str, v: String| {
        cfg.insert_json5(k, &v)
            .map_err(|e| zenoh_error(&format!("zenoh config {k}"), e))
    };
    set("mode", r#""router""#.into())?;
    set("scouting/gossip/enabled", "false".into())?;
    set(
        "transport/unicast/max_sessions",
        args.max_sessions.to_string(),
    )?;
    set(
        "transport/unicast/accept_pending",
        ACCEPT_PENDING.to_string(),
    )?;
    if let Some(r) = roster {
        // Any mission of this roster: the router need not know the fingerprint to check who writes.
        let root = any_mission_root();
        let mut acl = access_control_under(&root, r.agents);
        allow_routers(&mut acl, &root, r.routers);
        set("access_control", acl.to_string())?;
    }
    Ok(cfg)
}

/// Runs the router until SIGTERM or SIGINT, then closes its session (its links close cleanly, so its
/// drones fail over at once rather than after a lease).
pub fn route(args: &RouterArgs) -> Result<bool> {
    let cfg = router_config(args)?;
    crate::tokio_main(async move {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = signal(SignalKind::terminate()).context("SIGTERM handler")?;
        let mut int = signal(SignalKind::interrupt()).context("SIGINT handler")?;
        let session = zenoh::open(cfg)
            .await
            .map_err(|e| zenoh_error("opening the zenoh router", e))?;
        info!(listen = %args.listen, links = ?args.connect, zid = %session.zid(), "router up");
        if let Some(p) = &args.ready_file {
            swarm_files::atomic_file::write(p, std::process::id().to_string().as_bytes())
                .with_context(|| format!("writing {}", p.display()))?;
        }
        let why = tokio::select! {
            _ = term.recv() => "SIGTERM",
            _ = int.recv() => "SIGINT",
        };
        info!("{why}: closing the router");
        session
            .close()
            .await
            .map_err(|e| zenoh_error("closing the zenoh router", e))?;
        Ok(true)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        router: RouterArgs,
    }

    fn parse(extra: &[&str]) -> RouterArgs {
        let base = ["x", "--listen", "tcp/127.0.0.1:7600"];
        Cli::try_parse_from(base.iter().chain(extra))
            .expect("parses")
            .router
    }

    #[test]
    fn a_router_is_zenohs_router_with_explicit_links_and_raised_limits() {
        let a = parse(&["--connect", "tcp/127.0.0.1:7601,tcp/127.0.0.1:7600"]);
        let cfg = router_config(&a).expect("config");
        let get = |k: &str| cfg.get_json(k).expect(k);
        assert_eq!(get("mode"), r#""router""#);
        assert_eq!(get("listen/endpoints"), r#"["tcp/127.0.0.1:7600"]"#);
        // Never itself.
        assert_eq!(get("connect/endpoints"), r#"["tcp/127.0.0.1:7601"]"#);
        assert_eq!(get("scouting/multicast/enabled"), "false");
        assert_eq!(get("scouting/gossip/enabled"), "false");
        assert_eq!(get("transport/unicast/max_sessions"), "1024");
        assert_eq!(get("transport/unicast/accept_pending"), "1024");
        assert_eq!(get("transport/unicast/accept_timeout"), "10000");
        assert_eq!(get("transport/unicast/open_timeout"), "10000");
        assert_eq!(get("transport/link/rx/max_message_size"), "4259840");
        assert_eq!(get("transport/link/tx/lease"), "1000");
    }

    #[test]
    fn a_router_refuses_what_a_drone_refuses() {
        for bad in [
            &["--listen", "tcp/0.0.0.0:7600"][..],
            &["--listen", "tcp/10.1.2.3:7600"],
            &["--listen", "tls/127.0.0.1:7600"],
        ] {
            let mut a = parse(&[]);
            a.listen = bad[1].into();
            assert!(router_config(&a).is_err(), "{bad:?}");
        }
    }
}

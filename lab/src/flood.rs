//! `swarm-lab flood`: an attacker that tries to exhaust a drone's resources, for tests of the limits
//! in the drones' zenoh configuration (`node::drone::transport::zenoh_config`).
//!
//! - `--idle-tcp N --target ENDPOINT` opens N TCP connections to one drone's port, never says a word
//!   on them, and holds them for `--hold-s` (with `--reopen`, it also reopens any the drone closes).
//! - `--oversized BYTES --count K` joins the mesh as a zenoh peer (open, or with a credential as
//!   `inject --secure DIR --as WHO` does), learns the mission from the live drones' liveliness tokens,
//!   and publishes K payloads of BYTES bytes on a mission key.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use swarm_proto::{PROTOCOL_VERSION, topics};
use zenoh::bytes::ZBytes;
use zenoh::qos::CongestionControl;

use node::drone::transport::{zenoh_config, zenoh_error};
use node::drone::write_json;
use node::secure::{Credentials, Role, Security};

/// Options of `flood`.
#[derive(Args, Clone, Debug)]
pub struct FloodArgs {
    /// Idle TCP connections to open to --target.
    #[arg(long, default_value_t = 0, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=10_000))]
    pub idle_tcp: usize,
    /// The drone endpoint the idle connections go to (`tcp/IP:PORT` or `tls/IP:PORT`).
    #[arg(long)]
    pub target: Option<String>,
    /// Seconds to hold the idle connections.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(0..=86_400))]
    pub hold_s: u64,
    /// Reopen every idle connection the drone closes, so N stay open (or pending) all along.
    #[arg(long)]
    pub reopen: bool,
    /// Sizes in bytes of the oversized payloads to publish (comma-separated: --count of each).
    #[arg(long, value_name = "BYTES", value_delimiter = ',', value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=(1 << 30)))]
    pub oversized: Vec<usize>,
    /// Payloads of each size to publish (one every 200 ms).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(0..=10_000))]
    pub count: u32,
    /// Publish only once this many drones of one mission are live (at most 30 s), so the payloads reach
    /// a mission in flight rather than nobody.
    #[arg(long, default_value_t = 1)]
    pub wait_drones: usize,
    /// Zenoh endpoint to listen on (for --oversized); none by default: the attacker dials every
    /// drone in --connect and no drone dials it.
    #[arg(long)]
    pub listen: Option<String>,
    /// Peers to connect to (for --oversized).
    #[arg(long, value_delimiter = ',')]
    pub connect: Vec<String>,
    /// Publish with a credential from this directory (see --as) over TLS, instead of none.
    #[arg(long, value_name = "DIR")]
    pub secure: Option<PathBuf>,
    /// Whose credential: `drone:ID` or `observer`.
    #[arg(long = "as", value_name = "WHO", default_value = "observer")]
    pub who: String,
    /// Write what the attacker did here (JSON).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// What the attacker did.
#[derive(Debug, Default, serde::Serialize)]
pub struct FloodReport {
    /// Idle connections opened (the first N, and every reopening).
    pub connections_opened: u64,
    /// Idle connections the target closed while they were held.
    pub connections_closed: u64,
    /// Connection attempts that failed.
    pub connect_failed: u64,
    /// Oversized payloads handed to zenoh.
    pub published: u64,
    /// Data samples of the mission it received (it was in the mesh).
    pub received: u64,
    /// Live drones of the mission it attacked, as it saw them (liveliness tokens) before publishing.
    pub drones_seen: usize,
    /// The mission it attacked (fingerprint, hex), learnt from those tokens.
    pub mission: Option<String>,
}

/// Runs the attacks asked for (both at once if both are), then writes the report.
pub async fn flood(args: FloodArgs) -> Result<()> {
    if let Some(p) = &args.report {
        crate::launch::check_writable(p)?;
    }
    if args.idle_tcp == 0 && args.oversized.is_empty() {
        bail!("nothing to do: give --idle-tcp N --target ENDPOINT and/or --oversized BYTES");
    }
    let idle = match args.idle_tcp {
        0 => None,
        n => {
            let target = socket_addr(
                args.target
                    .as_deref()
                    .context("--idle-tcp needs --target")?,
            )?;
            let (hold, reopen) = (Duration::from_secs(args.hold_s), args.reopen);
            Some(tokio::task::spawn_blocking(move || {
                hold_idle(target, n, hold, reopen)
            }))
        }
    };
    let mut report = FloodReport::default();
    if !args.oversized.is_empty() {
        publish_oversized(&args, &mut report).await?;
    }
    if let Some(idle) = idle {
        let r = idle.await.context("the idle connections' thread")?;
        report.connections_opened = r.connections_opened;
        report.connections_closed = r.connections_closed;
        report.connect_failed = r.connect_failed;
    }
    tracing::info!(?report, "flood done");
    if let Some(p) = &args.report {
        write_json(p, &report)?;
    }
    Ok(())
}

/// `tcp/IP:PORT` (or `tls/`) as a socket address.
fn socket_addr(endpoint: &str) -> Result<SocketAddr> {
    let addr = endpoint
        .split_once('/')
        .map_or(endpoint, |(_, a)| a)
        .split('#')
        .next()
        .unwrap_or_default();
    addr.parse()
        .with_context(|| format!("--target {endpoint:?}: expected tcp/IP:PORT"))
}

/// Opens `n` connections to `target` and holds them, silent, for `hold`; counts what the target closed.
/// A connection refused is tried again each 50 ms until it is once open (the drone may not listen yet);
/// one the target closed is reopened only with `reopen`.
fn hold_idle(target: SocketAddr, n: usize, hold: Duration, reopen: bool) -> FloodReport {
    let mut r = FloodReport::default();
    let end = Instant::now() + hold;
    // Each connection, and whether it was ever open.
    let mut conns: Vec<(Option<TcpStream>, bool)> = (0..n).map(|_| (None, false)).collect();
    let mut buf = [0u8; 4096];
    while Instant::now() < end {
        for (c, was_open) in conns.iter_mut() {
            let closed = match c.as_mut().map(|s| s.read(&mut buf)) {
                Some(Ok(0)) => true,
                Some(Err(e)) => e.kind() != std::io::ErrorKind::WouldBlock,
                Some(Ok(_)) | None => false,
            };
            if closed {
                r.connections_closed += 1;
                *c = None;
            }
            if c.is_none() && (reopen || !*was_open) {
                match TcpStream::connect_timeout(&target, Duration::from_secs(1)) {
                    Ok(s) if s.set_nonblocking(true).is_ok() => {
                        r.connections_opened += 1;
                        (*c, *was_open) = (Some(s), true);
                    }
                    _ => r.connect_failed += 1,
                }
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    r
}

/// The zenoh security of the attacker: none, or `who`'s credential from `dir` (without access control
/// of its own: what stops it must be the drones'); and the drone id it holds, if any.
fn credential(secure: Option<&PathBuf>, who: &str) -> Result<(Security, Option<u16>)> {
    let Some(dir) = secure else {
        return Ok((Security::Open { insecure: false }, None));
    };
    let role = crate::inject::role(who)?;
    let own = match role {
        Role::Drone(id) => Some(id),
        Role::Observer | Role::Operator | Role::Router(_) => None,
    };
    let creds = Credentials::load(dir, role)?;
    Ok((Security::Mutual { creds, acl: None }, own))
}

/// Joins the mesh, waits for `--wait-drones` live drones of a mission, and publishes `--count` payloads
/// of each `--oversized` size under its snapshot key (its own drone's with a drone credential, else
/// drone 0's).
async fn publish_oversized(args: &FloodArgs, report: &mut FloodReport) -> Result<()> {
    let (security, own) = credential(args.secure.as_ref(), &args.who)?;
    let listen: Vec<String> = args.listen.iter().cloned().collect();
    // Dial only listening drones: a dial zenoh must retry may come after the drones dialled this
    // attacker back through gossip, which fails for the observer's credential (a client certificate:
    // drones refuse it as a server's), and the attacker was then seen never to join the mission.
    for e in &args.connect {
        wait_listening(socket_addr(e)?).await;
    }
    let session = zenoh::open(zenoh_config(&listen, &args.connect, 1000, &security)?)
        .await
        .map_err(|e| zenoh_error("opening zenoh", e))?;
    let received = Arc::new(AtomicU64::new(0));
    let counter = received.clone();
    let _sub = session
        .declare_subscriber(format!("swarm/v{PROTOCOL_VERSION}/**"))
        .allowed_origin(zenoh::sample::Locality::Remote)
        .callback(move |_| {
            counter.fetch_add(1, Ordering::Relaxed);
        })
        .await
        .map_err(|e| zenoh_error("subscribing", e))?;
    let (fp, seen) = find_mission(&session, args.wait_drones).await;
    report.drones_seen = seen;
    let Some(fp) = fp else {
        bail!("no live mission found in 30 s");
    };
    report.mission = Some(format!("{fp:016x}"));
    let key = topics::of(fp, "snapshot", own.unwrap_or(0));
    for &bytes in &args.oversized {
        // One buffer shared by every put of a size (ZBytes clones are reference counts).
        let payload = ZBytes::from(vec![0xa5u8; bytes]);
        for _ in 0..args.count {
            // Block, not drop: a fragmented put dropped under congestion would be no attack at all.
            match session
                .put(&key, payload.clone())
                .congestion_control(CongestionControl::Block)
                .await
            {
                Ok(()) => report.published += 1,
                Err(e) => tracing::warn!("flood publish failed: {e}"),
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }
    // Let the last fragments leave before the session closes.
    tokio::time::sleep(Duration::from_millis(500)).await;
    report.received = received.load(Ordering::Relaxed);
    let _ = session.close().await;
    Ok(())
}

/// Waits (at most 30 s) until something listens at `addr`.
async fn wait_listening(addr: SocketAddr) {
    let start = Instant::now();
    // A refused loopback dial returns at once: blocking for it is cheap, and nothing else runs yet.
    while TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err()
        && start.elapsed() < Duration::from_secs(30)
    {
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Waits (at most 30 s) until some mission has `n` live drones; returns the mission with the most live
/// drones and how many, from the drones' liveliness tokens (`swarm/v6/<mission>/alive/<id>/<inc>`).
async fn find_mission(session: &zenoh::Session, n: usize) -> (Option<u64>, usize) {
    let start = Instant::now();
    loop {
        let mut live: BTreeMap<u64, BTreeSet<u16>> = BTreeMap::new();
        if let Ok(replies) = session
            .liveliness()
            .get(format!("swarm/v{PROTOCOL_VERSION}/*/alive/**"))
            .timeout(Duration::from_millis(500))
            .await
        {
            while let Ok(r) = replies.recv_async().await {
                let Ok(sample) = r.result() else { continue };
                let key = sample.key_expr().as_str();
                let fp = key
                    .split('/')
                    .nth(2)
                    .and_then(|f| u64::from_str_radix(f, 16).ok());
                if let Some(fp) = fp
                    && let Some((id, _)) = topics::parse_alive(fp, key)
                {
                    live.entry(fp).or_default().insert(id);
                }
            }
        }
        let best = live.into_iter().max_by_key(|(_, ids)| ids.len());
        let seen = best.as_ref().map_or(0, |(_, ids)| ids.len());
        if seen >= n || start.elapsed() > Duration::from_secs(30) {
            return (best.map(|(fp, _)| fp), seen);
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_are_zenoh_endpoints() {
        let a = socket_addr("tcp/127.0.0.1:7447").expect("tcp");
        assert_eq!(a.port(), 7447);
        assert!(socket_addr("tls/127.0.0.1:1").is_ok());
        assert!(socket_addr("tcp/localhost:1").is_err());
    }
}

//! The options of one drone process (`swarm-node run`), checked before anything starts.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use crate::mission::MissionArgs;

use super::link_protocol::LinkProtocol;
use super::zenoh_mode::ZenohMode;

/// The longest duration any millisecond option may name: one day. Longer ones are surely a mistake,
/// and `Instant + Duration` overflows for values near `u64::MAX`.
pub const MAX_MS: u64 = 86_400_000;

/// The longest `--max-seconds`: one day.
pub const MAX_SECONDS: u64 = MAX_MS / 1000;

fn ms(s: &str) -> Result<u64, String> {
    bounded(s, 1, MAX_MS, "milliseconds")
}

fn ms_or_zero(s: &str) -> Result<u64, String> {
    bounded(s, 0, MAX_MS, "milliseconds")
}

fn seconds(s: &str) -> Result<u64, String> {
    bounded(s, 1, MAX_SECONDS, "seconds")
}

/// Parses a whole number within `lo..=hi` (`unit` names it in the message).
pub fn bounded(s: &str, lo: u64, hi: u64, unit: &str) -> Result<u64, String> {
    let v: u64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number of {unit}"))?;
    if !(lo..=hi).contains(&v) {
        return Err(format!("{v} {unit} is outside {lo}..={hi}"));
    }
    Ok(v)
}

/// Options of one drone process.
#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// This drone's id (unique within the mission).
    #[arg(long, env = "SWARM_ID")]
    pub id: u16,
    /// Zenoh endpoint to listen on, an explicit address such as tcp/127.0.0.1:7503 (not with --client).
    #[arg(
        long,
        env = "SWARM_LISTEN",
        required_unless_present = "client",
        conflicts_with = "client"
    )]
    pub listen: Option<String>,
    /// Seed peers to connect to (comma-separated or repeated), e.g. tcp/127.0.0.1:7500; with --client,
    /// the routers, tried in this order (the later ones are the failover).
    #[arg(long, value_delimiter = ',', env = "SWARM_CONNECT")]
    pub connect: Vec<String>,
    /// Attach as a zenoh client to the routers in --connect (`swarm-node router`) instead of joining a
    /// flat peer mesh: one session to the first router that answers, the next one when it goes.
    #[arg(long, env = "SWARM_CLIENT", requires = "connect")]
    pub client: bool,
    /// The zenoh role of a meshing drone: peer (it hears only the drones it has a link to; the map
    /// crosses hops through the drones) or router (zenoh routes every message, liveliness and claims
    /// included, over several hops of drones). Not with --client or --secure.
    #[arg(long, value_enum, default_value_t = ZenohMode::Peer, env = "SWARM_ZENOH_MODE", conflicts_with = "client")]
    pub zenoh_mode: ZenohMode,
    /// The mission.
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Milliseconds per tick (one move per tick).
    #[arg(long, default_value_t = 100, value_parser = ms, env = "SWARM_TICK_MS")]
    pub tick_ms: u64,
    /// Drones in the swarm, this one included: wait until the others are seen (or --wait-ms passes).
    /// In open mode, messages naming a drone id outside 0..N are dropped (secure mode: the roster's N).
    #[arg(long, default_value_t = 1, env = "SWARM_AGENTS_EXPECTED")]
    pub agents_expected: usize,
    /// Longest wait for the expected peers before moving anyway, ms. Default: 10 ticks, at least
    /// 10000 (`node::drone::leases`).
    #[arg(long, value_parser = ms_or_zero, env = "SWARM_WAIT_MS")]
    pub wait_ms: Option<u64>,
    /// A peer not heard for this long is no longer live and its claim lapses, ms (also zenoh's lease);
    /// at least one tick. Default: 3 ticks, at least 1000 (`node::drone::leases`).
    #[arg(long, value_parser = ms, env = "SWARM_LEASE_MS")]
    pub lease_ms: Option<u64>,
    /// Zenoh's link lease, ms: a link that brings nothing for this long is closed (its peer's token goes)
    /// and dialled again. Default: --lease-ms. Over a lossy radio give it several TCP retransmission
    /// timeouts (`swarm-lab launch --netns` gives 4000 under loss): a 1 s lease closed a link whenever
    /// one segment was lost twice running, and dialling again costs a new handshake through the loss.
    /// Peers still lapse, and their claims with them, after --lease-ms without a message.
    #[arg(long, value_parser = ms, env = "SWARM_LINK_LEASE_MS")]
    pub link_lease_ms: Option<u64>,
    /// How long a new link's handshake may take, dialling or accepting, ms (default 2000: a connection
    /// that says nothing gives its accept slot back that soon, docs/security.md). Over a lossy radio give
    /// it several TCP retransmissions (`swarm-lab launch --netns` gives 10000 under loss).
    #[arg(long, value_parser = ms, env = "SWARM_HANDSHAKE_MS")]
    pub handshake_ms: Option<u64>,
    /// The zenoh link: tcp (tls/ in secure mode), quic (secure mode only: QUIC is always TLS) or udp
    /// (zenoh's reliable UDP, `udp/ADDRESS:PORT?rel=1`; open mode only). --listen and --connect may be
    /// written with any scheme: they are rewritten to this one.
    #[arg(long, value_enum, default_value_t = LinkProtocol::Tcp, env = "SWARM_TRANSPORT")]
    pub transport: LinkProtocol,
    /// Publish a digest of the searched set every this many rounds.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    pub digest_every: u32,
    /// A done drone stops once every peer has held its map (or been gone for a few leases) at more
    /// than this many ticks in a row, sending its map at each; it stops anyway after ten times as many
    /// ticks done (or two grace periods of 5 leases, if longer) without that confirmation.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(..=100_000))]
    pub linger_ticks: u32,
    /// Stop after this many seconds whatever happens (a safety net for tests and launchers); a drone
    /// stuck past it (before its first tick, say) is ended 10 s later by a watchdog, exit code 3.
    #[arg(long, value_parser = seconds, env = "SWARM_MAX_SECONDS")]
    pub max_seconds: Option<u64>,
    /// Write this drone's JSON report here.
    #[arg(long, env = "SWARM_REPORT")]
    pub report: Option<PathBuf>,
    /// Flight log: append every cell this drone publishes as searched to FILE, one per line.
    #[arg(long, value_name = "FILE")]
    pub journal: Option<PathBuf>,
    /// Secure mode: mutual TLS and access control with the credentials in DIR (from `swarm-node keys`):
    /// DIR/ca.pem, DIR/roster.json and DIR/drone-<id>/. Endpoints are then tls/ADDRESS:PORT.
    #[arg(long, value_name = "DIR", env = "SWARM_SECURE")]
    pub secure: Option<PathBuf>,
    /// Allow open (unauthenticated) mode on a non-loopback address. Without it the drone refuses,
    /// because anyone who can reach the address could steer the mission.
    #[arg(long, conflicts_with = "secure", env = "SWARM_INSECURE")]
    pub insecure: bool,
}

impl RunArgs {
    /// The claim lease, ms: `--lease-ms`, or the one for `--tick-ms` ([`super::leases::lease_ms`]).
    pub fn lease_ms(&self) -> u64 {
        self.lease_ms
            .unwrap_or_else(|| super::leases::lease_ms(self.tick_ms))
    }

    /// The start barrier's longest wait, ms: `--wait-ms`, or the one for `--tick-ms`
    /// ([`super::leases::wait_ms`]).
    pub fn wait_ms(&self) -> u64 {
        self.wait_ms
            .unwrap_or_else(|| super::leases::wait_ms(self.tick_ms))
    }

    /// Checks what the parsers alone cannot: options that must agree with each other.
    pub fn validate(&self) -> Result<()> {
        if self.lease_ms() < self.tick_ms {
            bail!(
                "--lease-ms {} is shorter than one tick (--tick-ms {}): every peer would lapse between two of its states",
                self.lease_ms(),
                self.tick_ms
            );
        }
        if self.link_lease_ms.is_some_and(|l| l < self.tick_ms) {
            bail!(
                "--link-lease-ms is shorter than one tick (--tick-ms {})",
                self.tick_ms
            );
        }
        if self.agents_expected == 0 {
            bail!("--agents-expected must be at least 1 (this drone)");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        run: RunArgs,
    }

    fn parse(extra: &[&str]) -> Result<RunArgs, clap::Error> {
        let base = ["swarm-node", "--id", "0", "--listen", "tcp/127.0.0.1:7500"];
        Cli::try_parse_from(base.iter().chain(extra)).map(|c| c.run)
    }

    #[test]
    fn zero_and_huge_durations_are_refused_up_front() {
        assert!(parse(&[]).is_ok());
        for bad in [
            &["--tick-ms", "0"][..],
            &["--lease-ms", "0"],
            &["--max-seconds", "18446744073709551615"],
            &["--max-seconds", "0"],
            &["--wait-ms", "18446744073709551615"],
            &["--tick-ms", "-1"],
            &["--digest-every", "0"],
        ] {
            let e = parse(bad)
                .err()
                .unwrap_or_else(|| panic!("{bad:?} accepted"));
            assert_eq!(e.exit_code(), 2, "{bad:?}");
        }
    }

    #[test]
    fn a_client_names_routers_and_no_listen_endpoint() {
        let c = Cli::try_parse_from([
            "x",
            "--id",
            "1",
            "--client",
            "--connect",
            "tcp/127.0.0.1:7600",
        ])
        .expect("client")
        .run;
        assert!(c.client && c.listen.is_none());
        for bad in [
            &["x", "--id", "1", "--client"][..],
            &["x", "--id", "1"],
            &[
                "x",
                "--id",
                "1",
                "--client",
                "--connect",
                "tcp/127.0.0.1:7600",
                "--listen",
                "tcp/127.0.0.1:7601",
            ],
        ] {
            assert!(Cli::try_parse_from(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn a_lease_shorter_than_a_tick_is_refused() {
        let a = parse(&["--tick-ms", "200", "--lease-ms", "100"]).expect("parses");
        let e = a.validate().expect_err("a lease shorter than a tick");
        assert!(e.to_string().contains("--lease-ms 100"), "{e}");
        let a = parse(&["--tick-ms", "100", "--lease-ms", "100"]).expect("parses");
        assert!(a.validate().is_ok());
        // Without --lease-ms, a slow tick gets a lease that outlasts it.
        let a = parse(&["--tick-ms", "3000"]).expect("parses");
        assert!(a.validate().is_ok());
        assert_eq!((a.lease_ms(), a.wait_ms()), (9000, 30_000));
    }
}

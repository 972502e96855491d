//! One drone: a thin tokio + zenoh shell around `coordinator_free::drone::DroneCore`.
//!
//! One task owns the core and does everything but the network's own work: ticks, merges, snapshot
//! answers. Zenoh's callbacks queue what arrives ([`transport`]); a thread publishes what leaves; the
//! fault seam ([`crate::faults`]) sits between arrival and the core.

pub mod args;
mod barrier;
pub mod clock;
pub mod journal;
pub mod leases;
pub mod link_protocol;
mod mission_loop;
pub mod report;
pub mod shell;
pub mod tiles;
pub mod traffic;
pub mod transport;
pub mod zenoh_mode;

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use coordinator_free::drone::{DroneConfig, DroneCore};
use tokio::sync::mpsc;
use tracing::{info, warn};

pub use args::RunArgs;
pub use report::{DroneReport, DropCounts, write_json};

use crate::faults::Faults;
use crate::mission::Mission;
use crate::secure::{Credentials, Role, Security};
use clock::{Stopwatch, cpu_ms, wall_us};
use link_protocol::LinkProtocol;
use shell::Shell;
use transport::{
    Event, Transport, attach_as_client, limit_sessions, set_handshake_timeout, zenoh_config,
};

/// How long past `--max-seconds` a stuck drone process is ended by its watchdog (exit code 3); the
/// normal deadline check stops a ticking drone sooner, with its report.
const WATCHDOG_SLACK: Duration = Duration::from_secs(10);

/// A drone in flight: the core, the node's bookkeeping and the network.
struct Drone<'a> {
    args: &'a RunArgs,
    core: DroneCore,
    shell: Shell,
    transport: Transport,
    clock: Stopwatch,
}

/// How a mission went, beyond what the core knows.
struct Flown {
    wait_ms: u64,
    mission_ms: u64,
    late_join: bool,
    snapshot_replies: u32,
    stopped_by: &'static str,
}

/// Runs one drone until its mission ends, with `faults` in its fault seam; writes its report.
pub async fn run(args: RunArgs, faults: Box<dyn Faults>) -> Result<DroneReport> {
    args.validate()?;
    let started = Instant::now();
    let deadline = args.max_seconds.map(|s| started + Duration::from_secs(s));
    start_watchdog(&args);
    let mission = args.mission.load()?;
    if let Some(p) = &args.report {
        // Before the flight, so a bad path cannot lose the report of a whole mission.
        report::check_writable(p)?;
    }
    let fp = mission.fingerprint;
    // Later starts get greater incarnations; the pid tells apart two starts in one millisecond.
    let incarnation = (wall_us() / 1000) << 16 | (std::process::id() as u64 & 0xffff);
    let creds = match &args.secure {
        Some(dir) => Some(Credentials::load(dir, Role::Drone(args.id))?),
        None => None,
    };
    let mut core = DroneCore::new(
        config(&args, &mission, incarnation, creds.as_ref()),
        mission.grid.clone(),
        mission.policy.clone(),
    )
    .with_detection(mission.detection)
    // The drones it was told to expect: one it never hears while flying holds it back once done.
    .expecting(args.agents_expected);
    if let Some(dir) = &args.secure {
        // Every map update, direct or relayed in a snapshot, must carry the operator's signature.
        core = core.with_operator_key(crate::operator::key::verifying_key(dir)?);
    }
    info!(
        id = args.id,
        mission = %format!("{fp:016x}"),
        heatmap = %mission.heatmap_name,
        policy = %mission.policy_name,
        spawn = %format!("{},{}", mission.spawn.x, mission.spawn.y),
        place = %mission.place(mission.spawn),
        "starting drone"
    );
    let journal = match &args.journal {
        Some(p) => Some(journal::Journal::open(p)?),
        None => None,
    };
    let agents = core.config().agents;
    let zcfg = session_config(&args, fp, creds, agents)?;
    let tiling = mission.tile_cells.map(|side| {
        let t = tiles::Tiling {
            side,
            width: mission.grid.width(),
            height: mission.grid.height(),
        };
        (t, mission.spawn)
    });
    let (transport, mut events) = Transport::open(zcfg, fp, (args.id, incarnation), tiling).await?;
    let mut drone = Drone {
        args: &args,
        core,
        shell: Shell::new(args.tick_ms, faults, journal),
        transport,
        clock: Stopwatch::start(),
    };
    let late_join = drone.barrier(&mut events).await;
    let wait_ms = started.elapsed().as_millis() as u64;
    // A late joiner (some peer is past waiting) catches up from two peers' snapshots before its first
    // move (the replies take a few ms; the query gives up after 500 ms).
    let mut snapshot_replies = 0;
    if late_join {
        // It cannot know how many rounds the mission has played, so it must not bound peers' growth by
        // its own clock (coordinator-free's `growth`).
        drone.core.joined_under_way();
        snapshot_replies += drone.catch_up(&mut events).await;
    }
    let mission_start = Instant::now();
    let (stopped_by, replies) = drone.fly(&mut events, deadline).await;
    let flown = Flown {
        wait_ms,
        mission_ms: mission_start.elapsed().as_millis() as u64,
        late_join,
        snapshot_replies: snapshot_replies + replies,
        stopped_by,
    };
    let report = drone.report(&mission, &flown);
    if let Some(path) = args.report.clone() {
        let r = report.clone();
        tokio::task::spawn_blocking(move || write_json(&path, &r))
            .await
            .context("the report writer")??;
    }
    drone.transport.close().await;
    if let Some(j) = drone.shell.journal.take() {
        j.close().await;
    }
    Ok(report)
}

/// The core's configuration for drone `args.id` of `mission`. The mission's drones are the roster's in
/// secure mode, else `--agents-expected` (widened to this drone's own id, so a drone started alone with
/// a higher id still counts itself).
fn config(
    args: &RunArgs,
    mission: &Mission,
    incarnation: u64,
    creds: Option<&Credentials>,
) -> DroneConfig {
    let agents = match creds {
        Some(c) => usize::from(c.roster.agents),
        None => args.agents_expected.max(usize::from(args.id) + 1),
    };
    DroneConfig {
        id: args.id,
        incarnation,
        mission: mission.fingerprint,
        spawn: mission.spawn,
        target_found: mission.target,
        cap_rounds: mission.cap_rounds,
        lease_ms: args.lease_ms(),
        digest_every: args.digest_every,
        battery: mission.battery,
        agents,
    }
}

/// The zenoh configuration of this drone: its listen address, its seeds (never itself), its security,
/// sessions enough for a mission of `agents` drones; with `--client`, a client of the routers it names.
fn session_config(
    args: &RunArgs,
    fp: u64,
    creds: Option<Credentials>,
    agents: usize,
) -> Result<zenoh::Config> {
    let secure = creds.is_some();
    if args.client && args.transport != LinkProtocol::Tcp {
        bail!(
            "--client attaches to `swarm-node router`s, which listen on tcp (tls with --secure) only: drop --transport"
        );
    }
    let listen = match &args.listen {
        Some(l) => Some(args.transport.endpoint(l, secure)?),
        None => None,
    };
    let connect = args
        .connect
        .iter()
        .map(|c| args.transport.endpoint(c, secure))
        .collect::<Result<Vec<_>>>()?;
    let security = match creds {
        Some(creds) => Security::Mutual {
            creds,
            acl: Some(fp),
        },
        None => Security::Open {
            insecure: args.insecure,
        },
    };
    let listen: Vec<String> = listen.into_iter().collect();
    let link_lease_ms = args.link_lease_ms.unwrap_or(args.lease_ms());
    let mut cfg = zenoh_config(&listen, &connect, link_lease_ms, &security)?;
    match args.client {
        true => attach_as_client(&mut cfg, args.wait_ms())?,
        false => limit_sessions(&mut cfg, agents)?,
    }
    args.zenoh_mode.apply(&mut cfg, secure)?;
    if let Some(ms) = args.handshake_ms {
        set_handshake_timeout(&mut cfg, ms)?;
    }
    Ok(cfg)
}

/// The loop checks the deadline once per tick; a drone stuck before its first tick, or a zenoh call
/// that never returns, would outlive it. This thread, outside tokio and zenoh, cannot.
fn start_watchdog(args: &RunArgs) {
    let Some(s) = args.max_seconds else { return };
    let id = args.id;
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(s) + WATCHDOG_SLACK);
        tracing::error!(
            id,
            "still running {WATCHDOG_SLACK:?} after --max-seconds {s}: exiting"
        );
        std::process::exit(3);
    });
}

impl Drone<'_> {
    /// Queries the snapshots of a few live peers (`DroneCore::catch_up_sources`) and merges the
    /// replies; returns how many arrived.
    ///
    /// Only replies from the incarnations whose tokens this drone holds are merged: a joiner knows
    /// nothing of the mission's age, so a whole map from anyone else (a second process with a stolen
    /// credential answering first) would be taken as the truth. What it skips, the digests repair.
    async fn catch_up(&mut self, events: &mut mpsc::Receiver<Event>) -> u32 {
        let sources = self.core.catch_up_sources(self.clock.ms());
        let replies = self
            .transport
            .snapshots(self.core.config().mission, &sources)
            .await;
        // Tokens and messages that arrived meanwhile first, so the live incarnations are known.
        while let Ok(ev) = events.try_recv() {
            self.event(ev).await;
        }
        let now = self.clock.ms();
        let fp = self.core.config().mission;
        for (key, bytes) in &replies {
            match swarm_proto::Envelope::decode(bytes, fp) {
                Ok(env) if !self.core.vouched(env.header.sender, env.header.incarnation) => {
                    warn!(key = %key, "snapshot reply from an incarnation without a token; skipped");
                }
                _ => self.shell.deliver(&mut self.core, key, bytes, now),
            }
        }
        replies.len() as u32
    }

    /// Handles one inbound event.
    async fn event(&mut self, ev: Event) {
        let now = self.clock.ms();
        self.shell
            .event(&mut self.core, &self.transport, ev, now)
            .await;
    }

    /// Hands the samples the fault seam held and that are now due to the core.
    fn release_held(&mut self) {
        let now = self.clock.ms();
        self.shell.release_due(&mut self.core, now);
    }

    /// The drone's report at the end of its mission.
    fn report(&self, mission: &Mission, f: &Flown) -> DroneReport {
        let (core, shell) = (&self.core, &self.shell);
        let fp = mission.fingerprint;
        let report = DroneReport {
            id: self.args.id,
            incarnation: core.config().incarnation,
            mission: format!("{fp:016x}"),
            success: core.found() >= mission.target,
            found: core.found(),
            rounds: core.round(),
            rounds_to_target: core.reached_round(),
            first_tick: shell.first_tick,
            reached_tick: shell.reached_tick,
            moves: core.moves(),
            searched_cells: core.map().searched_count(),
            searched_hash: format!("{:016x}", core.map().searched_hash()),
            map_hash: format!("{:016x}", core.map().hash()),
            landings: core
                .map()
                .drone_counts()
                .iter()
                .map(|d| (d.drone, d.visits.iter().map(|v| v.count).sum()))
                .collect(),
            passes: shell.passes.items.clone(),
            passes_dropped: shell.passes.dropped,
            messages_sent: shell.messages_sent,
            bytes_sent: shell.bytes_sent,
            messages_received: shell.messages_received,
            bytes_received: shell.bytes_received,
            traffic: shell.traffic.clone(),
            dropped: DropCounts::new(
                core.dropped(),
                self.transport.overflow() + shell.held_overflow,
                self.transport.oversized(),
            ),
            relabelled_keys: core.relabelled_keys(),
            late_join: f.late_join,
            snapshot_replies: f.snapshot_replies,
            rejoins: core.rejoins(),
            operator: report::OperatorSeen::of(core),
            faults: shell.faults.report(),
            searched_bits: core
                .map()
                .bits()
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
            peers_seen: shell.seen.len(),
            peers_live_at_end: core.live_peers(self.clock.ms()),
            stopped_by: f.stopped_by.to_string(),
            wait_ms: f.wait_ms,
            mission_ms: f.mission_ms,
            cpu_ms: cpu_ms(),
            peak_rss_kib: report::peak_rss_kib(),
            sent_at: shell.sent_at.items.clone(),
            merged_at: shell.merged_at.items.clone(),
            traces_dropped: shell.sent_at.dropped + shell.merged_at.dropped,
            journal_dropped: shell.journal.as_ref().map_or(0, |j| j.dropped),
            path: shell.path.items.clone(),
            path_dropped: shell.path.dropped,
        };
        info!(
            success = report.success,
            found = report.found,
            rounds = report.rounds,
            rounds_to_target = ?report.rounds_to_target,
            moves = report.moves,
            dropped = report.dropped.total(),
            peak_rss_kib = ?report.peak_rss_kib,
            "mission over"
        );
        if report.traces_dropped > 0 {
            warn!(
                kept = shell::TRACE,
                dropped = report.traces_dropped,
                "latency traces full"
            );
        }
        report
    }
}

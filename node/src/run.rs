//! `swarm-node run`: one drone, a thin tokio + zenoh shell around `coordinator_free::drone::DroneCore`.
//!
//! Zenoh callbacks only copy bytes into a bounded queue (they run on zenoh's threads and must stay short);
//! one task owns the core and does everything else: ticks, merges, publishes, answers snapshot queries.

use std::collections::{BTreeSet, HashMap};
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use coordinator_free::drone::{DroneConfig, DroneCore};
use swarm_proto::{Body, Mode, topics};
use tokio::sync::mpsc;
use tracing::{debug, info, warn};
use zenoh::qos::CongestionControl;
use zenoh::query::{ConsolidationMode, Query, QueryTarget};
use zenoh::sample::SampleKind;

use crate::mission::MissionArgs;
use crate::report::{DroneReport, DropCounts};
use crate::secure::{Credentials, Role, Security, access_control, tls_link};

/// Options of one drone process.
#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// This drone's id (unique within the mission).
    #[arg(long, env = "SWARM_ID")]
    pub id: u16,
    /// Zenoh endpoint to listen on, an explicit address such as tcp/127.0.0.1:7503.
    #[arg(long, env = "SWARM_LISTEN")]
    pub listen: String,
    /// Seed peers to connect to (comma-separated or repeated), e.g. tcp/127.0.0.1:7500.
    #[arg(long, value_delimiter = ',', env = "SWARM_CONNECT")]
    pub connect: Vec<String>,
    /// The mission.
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Milliseconds per tick (one move per tick).
    #[arg(long, default_value_t = 100, env = "SWARM_TICK_MS")]
    pub tick_ms: u64,
    /// Drones in the swarm, this one included: wait until the others are seen (or --wait-ms passes).
    #[arg(long, default_value_t = 1, env = "SWARM_AGENTS_EXPECTED")]
    pub agents_expected: usize,
    /// Longest wait for the expected peers before moving anyway, ms.
    #[arg(long, default_value_t = 10_000, env = "SWARM_WAIT_MS")]
    pub wait_ms: u64,
    /// A peer not heard for this long is no longer live and its claim lapses, ms (also zenoh's lease).
    #[arg(long, default_value_t = 1000, env = "SWARM_LEASE_MS")]
    pub lease_ms: u64,
    /// Publish a digest of the searched set every this many rounds.
    #[arg(long, default_value_t = 10)]
    pub digest_every: u32,
    /// Ticks a done drone keeps listening (without moving) at least, even once every peer holds its map
    /// (or is gone for a few leases); it stops anyway after ten times as many ticks (or two grace
    /// periods of 5 leases, if longer) without that confirmation.
    #[arg(long, default_value_t = 2)]
    pub linger_ticks: u32,
    /// Stop after this many seconds whatever happens (a safety net for tests and launchers); a drone
    /// stuck past it (before its first tick, say) is ended 10 s later by a watchdog, exit code 3.
    #[arg(long, env = "SWARM_MAX_SECONDS")]
    pub max_seconds: Option<u64>,
    /// Write this drone's JSON report here.
    #[arg(long, env = "SWARM_REPORT")]
    pub report: Option<PathBuf>,
    /// Secure mode: mutual TLS and access control with the credentials in DIR (from `swarm-node keys`):
    /// DIR/ca.pem, DIR/roster.json and DIR/drone-<id>/. Endpoints are then tls/ADDRESS:PORT.
    #[arg(long, value_name = "DIR", env = "SWARM_SECURE")]
    pub secure: Option<PathBuf>,
    /// Allow open (unauthenticated) mode on a non-loopback address. Without it the drone refuses,
    /// because anyone who can reach the address could steer the mission.
    #[arg(long, conflicts_with = "secure", env = "SWARM_INSECURE")]
    pub insecure: bool,
    /// Fault injection the launcher's `--chaos` passes down (hidden).
    #[command(flatten)]
    pub chaos: crate::chaos::NodeChaos,
}

/// How long past `--max-seconds` a stuck drone process is ended by its watchdog (exit code 3); the
/// normal deadline check stops a ticking drone sooner, with its report.
const WATCHDOG_SLACK: Duration = Duration::from_secs(10);

/// What the zenoh callbacks hand to the main task.
enum Event {
    /// A data sample: the key it came under and its payload.
    Msg(String, Vec<u8>),
    Alive(String),
    Gone(String),
    Query(Query),
}

/// Logs a warning at most once a second, counting what it held back.
struct WarnLimiter {
    last: Option<Instant>,
    suppressed: u64,
}

impl WarnLimiter {
    fn warn(&mut self, what: &str) {
        if self
            .last
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
        {
            warn!(
                suppressed = self.suppressed,
                "dropped network input: {what}"
            );
            self.last = Some(Instant::now());
            self.suppressed = 0;
        } else {
            self.suppressed += 1;
        }
    }
}

/// Microseconds since the Unix epoch (all drones on one machine share this clock).
pub fn wall_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// CPU time of this process (user + system), ms, from /proc; `None` elsewhere.
pub fn cpu_ms() -> Option<u64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = f.get(11)?.parse().ok()?;
    let stime: u64 = f.get(12)?.parse().ok()?;
    // Linux reports clock ticks of 1/100 s on every mainstream configuration.
    Some((utime + stime) * 10)
}

/// Refuses listen endpoints that would expose the drone on every interface.
fn check_endpoint(e: &str) -> Result<()> {
    if crate::secure::endpoint_ip(e)?.is_unspecified() {
        bail!(
            "endpoint {e:?} listens on every interface; give an explicit address such as 127.0.0.1"
        );
    }
    Ok(())
}

/// The zenoh configuration of the notes' working peer-to-peer setup: explicit listen address, seed
/// peers, gossip, multicast scouting off; in secure mode, mutual TLS and the mission's access control.
pub fn zenoh_config(
    listen: &[String],
    connect: &[String],
    lease_ms: u64,
    security: &Security,
) -> Result<zenoh::Config> {
    for e in listen {
        check_endpoint(e)?;
    }
    security.check_endpoints(listen)?;
    security.check_endpoints(connect)?;
    let mut link = serde_json::json!({ "tx": { "lease": lease_ms, "keep_alive": 4 } });
    let mut cfg = serde_json::json!({
        "mode": "peer",
        "listen": { "endpoints": listen },
        "connect": {
            "endpoints": connect,
            "retry": { "period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2 }
        },
        "scouting": {
            "delay": 50,
            "multicast": { "enabled": false },
            "gossip": {
                "enabled": true,
                "multihop": false,
                "autoconnect_strategy": { "peer": { "to_router": "always", "to_peer": "greater-zid" } }
            }
        },
    });
    if let Security::Mutual { creds, acl } = security {
        if let (Some(l), serde_json::Value::Object(tls)) = (link.as_object_mut(), tls_link(creds)) {
            l.extend(tls);
        }
        if let Some(mission) = acl {
            cfg["access_control"] = access_control(*mission, creds.roster.agents);
        }
    }
    cfg["transport"] = serde_json::json!({ "link": link });
    zenoh::Config::from_json5(&cfg.to_string()).map_err(|e| anyhow!("zenoh config: {e}"))
}

/// Runs one drone until its mission ends; writes its report.
pub async fn run(args: RunArgs) -> Result<DroneReport> {
    let started = Instant::now();
    let deadline = args.max_seconds.map(|s| started + Duration::from_secs(s));
    if let Some(s) = args.max_seconds {
        // The loop checks the deadline once per tick; a drone stuck before its first tick, or a zenoh
        // call that never returns, would outlive it. This thread, outside tokio and zenoh, cannot be.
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
    let mission = args.mission.load()?;
    let fp = mission.fingerprint;
    // Later starts get greater incarnations; the pid tells apart two starts in one millisecond.
    let incarnation = (wall_us() / 1000) << 16 | (std::process::id() as u64 & 0xffff);
    let cfg = DroneConfig {
        id: args.id,
        incarnation,
        mission: fp,
        spawn: mission.spawn,
        target_found: mission.target,
        cap_rounds: mission.cap,
        lease_ms: args.lease_ms,
        digest_every: args.digest_every,
        battery: mission.battery,
    };
    let mut core = DroneCore::new(cfg, mission.grid.clone(), mission.policy.clone());
    info!(
        id = args.id,
        mission = %format!("{fp:016x}"),
        heatmap = %mission.heatmap_name,
        policy = %mission.policy_name,
        spawn = %format!("{},{}", mission.spawn.x, mission.spawn.y),
        "starting drone"
    );

    let connect: Vec<String> = args
        .connect
        .iter()
        .filter(|c| **c != args.listen)
        .cloned()
        .collect();
    let security = match &args.secure {
        Some(dir) => Security::Mutual {
            creds: Credentials::load(dir, Role::Drone(args.id))?,
            acl: Some(fp),
        },
        None => Security::Open {
            insecure: args.insecure,
        },
    };
    let zcfg = zenoh_config(
        std::slice::from_ref(&args.listen),
        &connect,
        args.lease_ms,
        &security,
    )?;
    let session = zenoh::open(zcfg)
        .await
        .map_err(|e| anyhow!("opening zenoh: {e}"))?;

    let (tx, mut rx) = mpsc::channel::<Event>(8192);
    let overflow = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let msg_tx = tx.clone();
    let msg_overflow = overflow.clone();
    let loss = args.chaos.chaos_loss.map(|p| {
        std::sync::Arc::new(crate::chaos::LossFilter::new(
            p,
            args.chaos.chaos_seed,
            args.id,
        ))
    });
    let msg_loss = loss.clone();
    // The in-node delay: samples wait in a delay line before they reach the main task.
    let msg_delay = args.chaos.chaos_delay_ms.map(|ms| {
        let d = crate::chaos::Delay::new(
            ms,
            args.chaos.chaos_jitter_ms,
            args.chaos.chaos_seed,
            args.id,
        );
        (d, crate::chaos::Delay::line(tx.clone()))
    });
    let _sub = session
        .declare_subscriber(topics::all(fp))
        .callback(move |sample| {
            if msg_loss.as_ref().is_some_and(|l| l.drop_next()) {
                return;
            }
            let key = sample.key_expr().as_str().to_string();
            let bytes = sample.payload().to_bytes().into_owned();
            if let Some((d, line)) = &msg_delay {
                let _ = line.send((
                    tokio::time::Instant::now() + d.next_hold(),
                    Event::Msg(key, bytes),
                ));
                return;
            }
            if msg_tx.try_send(Event::Msg(key, bytes)).is_err() {
                msg_overflow.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        })
        .await
        .map_err(|e| anyhow!("subscribing: {e}"))?;
    let live_tx = tx.clone();
    let _live_sub = session
        .liveliness()
        .declare_subscriber(topics::alive_all(fp))
        .history(true)
        .callback(move |sample| {
            let key = sample.key_expr().as_str().to_string();
            let ev = match sample.kind() {
                SampleKind::Put => Event::Alive(key),
                SampleKind::Delete => Event::Gone(key),
            };
            // Liveliness events are rare; a full queue here means the node is flooded anyway.
            let _ = live_tx.try_send(ev);
        })
        .await
        .map_err(|e| anyhow!("liveliness subscriber: {e}"))?;
    let query_tx = tx.clone();
    let _queryable = session
        .declare_queryable(topics::snapshot(fp, args.id))
        .callback(move |q| {
            let _ = query_tx.try_send(Event::Query(q));
        })
        .await
        .map_err(|e| anyhow!("queryable: {e}"))?;
    let _token = session
        .liveliness()
        .declare_token(topics::alive(fp, args.id, incarnation))
        .await
        .map_err(|e| anyhow!("liveliness token: {e}"))?;
    let mut publishers = HashMap::new();
    for kind in ["state", "searched", "claim", "digest", "snapshot"] {
        // A state is superseded next tick, so it may be dropped under congestion; everything else waits
        // for room (zenoh's default drops after 1 ms without a free batch, which a loaded 2-core machine hits).
        let congestion = if kind == "state" {
            CongestionControl::Drop
        } else {
            CongestionControl::Block
        };
        let p = session
            .declare_publisher(topics::of(fp, kind, args.id))
            .congestion_control(congestion)
            .await
            .map_err(|e| anyhow!("publisher: {e}"))?;
        publishers.insert(kind, p);
    }

    let clock = Instant::now();
    let now_ms = || clock.elapsed().as_millis() as u64;
    let mut node = Node {
        limiter: WarnLimiter {
            last: None,
            suppressed: 0,
        },
        seen: BTreeSet::new(),
        messages_sent: 0,
        bytes_sent: 0,
        messages_received: 0,
        bytes_received: 0,
        sent_at: Vec::new(),
        merged_at: Vec::new(),
        partition: crate::chaos::Partition::from_args(&args.chaos, args.id)?,
        tick_ms: args.tick_ms.max(1),
        first_tick: None,
        reached_tick: None,
        journal: match &args.chaos.journal {
            Some(p) => Some(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)
                    .with_context(|| format!("opening {}", p.display()))?,
            ),
            None => None,
        },
    };

    // The start barrier. Phase 1: wait until data (a state) has arrived from every expected peer, which
    // proves the mesh routes their messages here (liveliness alone comes earlier). Phase 2: announce
    // "ready" and wait until every peer is ready too (or already flying), so the swarm starts within about
    // one tick. Waiting or ready states go out every tick so the peers see this drone as well.
    let wait_until = Instant::now() + Duration::from_millis(args.wait_ms);
    let mut beat = tokio::time::interval(Duration::from_millis(args.tick_ms));
    let heard = |core: &DroneCore| {
        core.members()
            .all()
            .filter(|(_, p)| p.state.is_some())
            .count()
    };
    let ready = |core: &DroneCore| {
        core.members()
            .all()
            .filter(|(_, p)| p.state.is_some_and(|s| s.mode != Mode::Waiting))
            .count()
    };
    let expected = args.agents_expected.saturating_sub(1);
    let flying = |core: &DroneCore| {
        core.members().all().any(|(_, p)| {
            p.state
                .is_some_and(|s| !matches!(s.mode, Mode::Waiting | Mode::Ready))
        })
    };
    // A mission already under way (a late joiner, a restart) does not wait for drones that may be dead.
    while ready(&core) < expected && !flying(&core) && Instant::now() < wait_until {
        tokio::select! {
            _ = beat.tick() => {
                let st = core.waiting_state(heard(&core) >= expected);
                node.publish(&publishers, &st).await;
            }
            Some(ev) = rx.recv() => node.event(&mut core, ev, now_ms()).await,
        }
    }
    if heard(&core) >= expected {
        // Peers that turn ready only now still need one ready state from us.
        let st = core.waiting_state(true);
        node.publish(&publishers, &st).await;
    }
    let wait_ms = started.elapsed().as_millis() as u64;
    if ready(&core) < expected {
        warn!(
            heard = heard(&core),
            ready = ready(&core),
            expected,
            "peers missing after the wait; starting anyway"
        );
    }
    info!(peers = node.seen.len(), wait_ms, "starting mission");

    // A late joiner (some peer is past waiting) catches up from the others' snapshots before its first
    // move (the replies take a few ms; the query gives up after 500 ms).
    let under_way = flying(&core);
    let mut snapshot_replies = 0u32;
    if under_way {
        snapshot_replies += fetch_snapshots(&session, &mut core, &mut node, now_ms()).await;
    }

    // Tick in phase with the wall clock (at multiples of --tick-ms), so drones sharing a clock decide
    // together, as in the simulator's round: everyone observes, then everyone moves.
    let tick = args.tick_ms.max(1);
    let phase = Duration::from_micros(tick * 1000 - wall_us() % (tick * 1000));
    let mission_start = Instant::now();
    let mut ticker = tokio::time::interval_at(
        tokio::time::Instant::now() + phase,
        Duration::from_millis(tick),
    );
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let (mut linger, mut synced, mut stopped_by) = (0u32, false, "deadline");
    loop {
        tokio::select! {
            _ = ticker.tick() => {
                let t = core.tick(now_ms());
                for m in &t.out {
                    node.publish(&publishers, m).await;
                }
                node.after_tick(&core, &t, &args.chaos);
                if t.rejoined {
                    // Hung past the lease: the peers presumed this drone dead. It has announced itself
                    // again; it catches up from their snapshots before its next move.
                    warn!("presumed dead by the peers (hung past the lease); rejoining");
                    snapshot_replies += fetch_snapshots(&session, &mut core, &mut node, now_ms()).await;
                }
                debug!(round = core.round(), action = ?t.action, found = core.found(), "tick");
                if core.is_done() {
                    // Stop once the core says no cell would leave with this drone or be missed by it
                    // (every peer done with the same map, or unheard for a few leases: see
                    // `DroneCore::may_stop`), after at least --linger-ticks ticks; in any case once done
                    // for ten times that or twice the grace, whichever is longer, so a peer that never
                    // answers cannot hold this drone forever (--max-seconds stays the last resort).
                    linger += 1;
                    let now = now_ms();
                    let check = core.stop_check(now);
                    if let Some(r) = check.filter(|_| !synced) {
                        info!(ticks_done = linger, why = r.name(), "every peer holds this map or is gone; stopping");
                    }
                    synced = check.is_some();
                    let cap_ms = (u64::from(args.linger_ticks) * 10 * tick).max(
                        2 * args.lease_ms * coordinator_free::drone::STOP_GRACE_LEASES,
                    );
                    if let Some(r) = check.filter(|_| linger > args.linger_ticks) {
                        stopped_by = r.name();
                        break;
                    }
                    if core.done_for(now).is_some_and(|d| d >= cap_ms) {
                        warn!(
                            live = core.live_peers(now),
                            "peers still unconfirmed after {cap_ms} ms done; stopping anyway"
                        );
                        stopped_by = "cap";
                        break;
                    }
                }
                if deadline.is_some_and(|d| Instant::now() >= d) {
                    warn!("deadline reached; stopping");
                    break;
                }
            }
            Some(ev) = rx.recv() => node.event(&mut core, ev, now_ms()).await,
        }
    }
    let mission_ms = mission_start.elapsed().as_millis() as u64;
    let now = now_ms();
    let report = DroneReport {
        id: args.id,
        incarnation,
        mission: format!("{fp:016x}"),
        success: core.found() >= mission.target,
        found: core.found(),
        rounds: core.round(),
        rounds_to_target: core.reached_round(),
        first_tick: node.first_tick,
        reached_tick: node.reached_tick,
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
        messages_sent: node.messages_sent,
        bytes_sent: node.bytes_sent,
        messages_received: node.messages_received,
        bytes_received: node.bytes_received,
        dropped: DropCounts::new(
            core.dropped(),
            overflow.load(std::sync::atomic::Ordering::Relaxed),
        ),
        late_join: under_way,
        snapshot_replies,
        rejoins: core.rejoins(),
        chaos_dropped: loss
            .as_ref()
            .map_or(0, |l| l.dropped.load(std::sync::atomic::Ordering::Relaxed))
            + node.partition.as_ref().map_or(0, |p| p.dropped),
        repair_ms: node.partition.as_ref().and_then(|p| p.repair_ms),
        searched_bits: core
            .map()
            .bits()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect(),
        peers_seen: node.seen.len(),
        peers_live_at_end: core.live_peers(now),
        stopped_by: stopped_by.to_string(),
        wait_ms,
        mission_ms,
        cpu_ms: cpu_ms(),
        sent_at: node.sent_at,
        merged_at: node.merged_at,
    };
    info!(
        success = report.success,
        found = report.found,
        rounds = report.rounds,
        rounds_to_target = ?report.rounds_to_target,
        moves = report.moves,
        dropped = report.dropped.total(),
        "mission over"
    );
    if let Some(path) = &args.report {
        write_json(path, &report)?;
    }
    drop(publishers);
    let _ = session.close().await;
    Ok(report)
}

/// Writes JSON atomically (a temporary file, then a rename), so a reader never sees half a report.
pub fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> Result<()> {
    swarm_files::atomic_file::write(path, &serde_json::to_vec_pretty(value)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// The node's own bookkeeping around the core.
struct Node {
    limiter: WarnLimiter,
    seen: BTreeSet<u16>,
    messages_sent: u64,
    bytes_sent: u64,
    messages_received: u64,
    bytes_received: u64,
    sent_at: Vec<(u32, u64)>,
    merged_at: Vec<(u16, u32, u64)>,
    partition: Option<crate::chaos::Partition>,
    journal: Option<std::fs::File>,
    tick_ms: u64,
    first_tick: Option<u64>,
    reached_tick: Option<u64>,
}

/// Queries every peer's snapshot and merges the replies; returns how many arrived.
async fn fetch_snapshots(
    session: &zenoh::Session,
    core: &mut DroneCore,
    node: &mut Node,
    now: u64,
) -> u32 {
    let fp = core.config().mission;
    let mut n = 0;
    match session
        .get(topics::snapshot_all(fp))
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(Duration::from_millis(500))
        .await
    {
        Ok(replies) => {
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result() {
                    n += 1;
                    let key = sample.key_expr().as_str().to_string();
                    let bytes = sample.payload().to_bytes().into_owned();
                    node.event(core, Event::Msg(key, bytes), now).await;
                }
            }
        }
        Err(e) => warn!("snapshot query failed: {e}"),
    }
    n
}

impl Node {
    /// Bookkeeping after a tick: the swarm clock's tick numbers, and for chaos the start file, the
    /// journal of published cells, the partition.
    fn after_tick(
        &mut self,
        core: &DroneCore,
        t: &coordinator_free::drone::Tick,
        c: &crate::chaos::NodeChaos,
    ) {
        // Ticks fire at multiples of --tick-ms of the shared wall clock: rounding names this one.
        let now = (wall_us() / 1000 + self.tick_ms / 2) / self.tick_ms;
        self.first_tick.get_or_insert(now);
        if core.reached_round().is_some() {
            self.reached_tick.get_or_insert(now);
        }
        if let Some(p) = &c.started_file
            && core.round() <= 1
            && !p.exists()
        {
            let _ = swarm_files::atomic_file::write(p, (wall_us() / 1000).to_string().as_bytes());
        }
        if let Some(j) = self.journal.as_mut() {
            use std::io::Write;
            let mut lines = String::new();
            for m in &t.out {
                if let Body::Searched(s) = &m.body {
                    for v in &s.visits {
                        lines.push_str(&format!("{}\n", v.cell));
                    }
                }
            }
            if !lines.is_empty() {
                let _ = j.write_all(lines.as_bytes());
            }
        }
        if let Some(p) = self.partition.as_mut() {
            p.tick(core);
        }
    }

    async fn publish(
        &mut self,
        publishers: &HashMap<&'static str, zenoh::pubsub::Publisher<'static>>,
        m: &swarm_proto::Envelope,
    ) {
        let Some(p) = publishers.get(m.body.kind()) else {
            return;
        };
        let bytes = m.encode();
        self.messages_sent += 1;
        self.bytes_sent += bytes.len() as u64;
        if let Body::Searched(s) = &m.body {
            self.sent_at.push((s.seq, wall_us()));
        }
        if let Err(e) = p.put(bytes).await {
            warn!("publish failed: {e}");
        }
    }

    async fn event(&mut self, core: &mut DroneCore, ev: Event, now: u64) {
        let fp = core.config().mission;
        match ev {
            Event::Msg(key, bytes) => {
                self.messages_received += 1;
                self.bytes_received += bytes.len() as u64;
                let r = core.decode_from(&key, &bytes).and_then(|env| {
                    let sender = env.header.sender;
                    if let Some(p) = self.partition.as_mut() {
                        if p.cuts(core, sender) {
                            return Ok(None);
                        }
                        if matches!(env.body, Body::Digest(_) | Body::Snapshot(_)) {
                            p.merged_repair(sender);
                        }
                    }
                    let delta = match &env.body {
                        Body::Searched(s) => Some((env.header.sender, s.seq)),
                        _ => None,
                    };
                    core.handle(env, now).map(|()| delta)
                });
                match r {
                    Ok(Some((sender, seq))) if sender != core.config().id => {
                        self.merged_at.push((sender, seq, wall_us()));
                    }
                    Ok(_) => {}
                    Err(e) => self.limiter.warn(&e.to_string()),
                }
            }
            Event::Alive(key) => match topics::parse_alive(fp, &key) {
                Some((id, inc)) if id != core.config().id || inc != core.config().incarnation => {
                    match core.peer_alive(id, inc, now) {
                        Ok(()) => {
                            if self.seen.insert(id) {
                                info!(peer = id, "peer joined");
                            }
                        }
                        Err(e) => self.limiter.warn(&format!("liveliness of drone {id}: {e}")),
                    }
                }
                Some(_) => {}
                None => self.limiter.warn(&format!("liveliness key {key:?}")),
            },
            Event::Gone(key) => {
                if let Some((id, inc)) = topics::parse_alive(fp, &key) {
                    info!(peer = id, "peer left");
                    core.peer_gone(id, inc);
                }
            }
            Event::Query(q) => {
                let snap = core.snapshot(now).encode();
                // Under our own key, the one the access control lets this drone answer on.
                let key = topics::snapshot(fp, core.config().id);
                if let Err(e) = q.reply(key, snap).await {
                    warn!("snapshot reply failed: {e}");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listen_endpoints_must_be_explicit_ip_addresses() {
        assert!(check_endpoint("tcp/127.0.0.1:7500").is_ok());
        assert!(check_endpoint("tcp/[::1]:7500").is_ok());
        assert!(check_endpoint("tcp/0.0.0.0:7500").is_err());
        assert!(check_endpoint("tcp/[::]:7500").is_err());
        assert!(check_endpoint("tcp/localhost:7500").is_err());
        assert!(check_endpoint("7500").is_err());
    }

    #[test]
    fn the_zenoh_config_turns_multicast_scouting_off() {
        let open = Security::Open { insecure: false };
        let cfg = zenoh_config(&["tcp/127.0.0.1:7500".into()], &[], 1000, &open).expect("config");
        let get = |k: &str| cfg.get_json(k).expect(k);
        assert_eq!(get("scouting/multicast/enabled"), "false");
        assert_eq!(get("listen/endpoints"), r#"["tcp/127.0.0.1:7500"]"#);
        assert_eq!(get("mode"), r#""peer""#);
        assert!(zenoh_config(&["tcp/0.0.0.0:1".into()], &[], 1000, &open).is_err());
        let insecure = Security::Open { insecure: true };
        assert!(zenoh_config(&["tcp/0.0.0.0:1".into()], &[], 1000, &insecure).is_err());
    }
}

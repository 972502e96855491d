//! The node's bookkeeping around the core: what came in and went out, the latency traces, the samples
//! the fault seam holds back, and the tick numbers on the swarm's clock.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use coordinator_free::drone::{DroneCore, Tick};
use swarm_proto::frame::{self, Packet};
use swarm_proto::{Body, Envelope, topics};
use tracing::{info, warn};

use super::clock::wall_us;
use super::journal::Journal;
use super::traffic::{self, Traffic};
use super::transport::{Event, Transport};
use crate::faults::{Fate, Faults};

/// Samples the fault seam may hold at once; more are dropped and counted as overflow.
const HELD: usize = 8192;

/// Entries each latency trace keeps; later ones are counted, not kept.
pub const TRACE: usize = 50_000;

/// The most cells of its own path (and of its own landings) a drone keeps for its report: the track
/// `launch --export` writes and the passes `launch` rolls the simulated survivor over.
pub const PATH: usize = 100_000;

/// Logs a warning at most once a second, counting what it held back.
#[derive(Default)]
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
            warn!(suppressed = self.suppressed, "{what}");
            self.last = Some(Instant::now());
            self.suppressed = 0;
        } else {
            self.suppressed += 1;
        }
    }
}

/// A log that keeps its first `cap` entries and counts the rest.
#[derive(Debug)]
pub struct BoundedLog<T> {
    /// The kept entries, oldest first.
    pub items: Vec<T>,
    /// Entries not kept.
    pub dropped: u64,
    cap: usize,
}

impl<T> BoundedLog<T> {
    /// An empty log keeping at most `cap` entries.
    pub fn new(cap: usize) -> Self {
        BoundedLog {
            items: Vec::new(),
            dropped: 0,
            cap,
        }
    }

    /// Keeps `t` if there is room, else counts it.
    pub fn push(&mut self, t: T) {
        if self.items.len() < self.cap {
            self.items.push(t);
        } else {
            self.dropped += 1;
        }
    }
}

/// The node's bookkeeping around one core.
pub struct Shell {
    limiter: WarnLimiter,
    /// Keys zenoh relabelled (taken, not dropped): logged apart, so drops are not held back by them.
    relabel_limiter: WarnLimiter,
    /// Distinct peers seen.
    pub seen: BTreeSet<u16>,
    /// Messages published.
    pub messages_sent: u64,
    /// Payload bytes published.
    pub bytes_sent: u64,
    /// Messages received (and not lost to the fault seam).
    pub messages_received: u64,
    /// Payload bytes received.
    pub bytes_received: u64,
    /// The same, per message kind (see [`super::traffic`]).
    pub traffic: Traffic,
    /// Its searched deltas: (seq, wall-clock microseconds when published).
    pub sent_at: BoundedLog<(u32, u64)>,
    /// Deltas merged from others: (sender, seq, wall-clock microseconds when merged).
    pub merged_at: BoundedLog<(u16, u32, u64)>,
    /// Samples the seam holds: (due, arrival number) -> (key, payload).
    held: BTreeMap<(Instant, u64), (String, Vec<u8>)>,
    arrivals: u64,
    /// Samples dropped because `held` was full.
    pub held_overflow: u64,
    /// The fault seam.
    pub faults: Box<dyn Faults>,
    /// The flight log, if asked for.
    pub journal: Option<Journal>,
    tick_ms: u64,
    /// First mission tick on the swarm's clock.
    pub first_tick: Option<u64>,
    /// Tick at which the merged map first showed the target.
    pub reached_tick: Option<u64>,
    /// Its own landings: (cell, tick on the swarm's clock), one per move (what `launch` rolls the
    /// simulated survivor's detection over).
    pub passes: BoundedLog<(u32, u64)>,
    /// Its own path: the spawn, then each cell it moved to.
    pub path: BoundedLog<(i32, i32)>,
}

impl Shell {
    /// Bookkeeping for a drone ticking every `tick_ms`, with `faults` in its seam.
    pub fn new(tick_ms: u64, faults: Box<dyn Faults>, journal: Option<Journal>) -> Self {
        Shell {
            limiter: WarnLimiter::default(),
            relabel_limiter: WarnLimiter::default(),
            seen: BTreeSet::new(),
            messages_sent: 0,
            bytes_sent: 0,
            messages_received: 0,
            bytes_received: 0,
            traffic: Traffic::new(),
            sent_at: BoundedLog::new(TRACE),
            merged_at: BoundedLog::new(TRACE),
            held: BTreeMap::new(),
            arrivals: 0,
            held_overflow: 0,
            faults,
            journal,
            tick_ms: tick_ms.max(1),
            first_tick: None,
            reached_tick: None,
            passes: BoundedLog::new(PATH),
            path: BoundedLog::new(PATH),
        }
    }

    /// Bookkeeping after a tick whose messages are out: the swarm clock's tick numbers, the journal,
    /// then the seam's hook.
    pub fn after_tick(&mut self, core: &DroneCore, t: &Tick) {
        // Ticks fire at multiples of --tick-ms of the shared wall clock: rounding names this one.
        let now = (wall_us() / 1000 + self.tick_ms / 2) / self.tick_ms;
        self.first_tick.get_or_insert(now);
        if core.reached_round().is_some() {
            self.reached_tick.get_or_insert(now);
        }
        for m in &t.out {
            if let Body::Searched(s) = &m.body {
                for v in &s.visits {
                    self.passes.push((v.cell, now));
                }
            }
        }
        if let Some(j) = self.journal.as_mut() {
            j.record(t);
        }
        if self.path.items.is_empty() {
            let s = core.config().spawn;
            self.path.push((s.x, s.y));
        }
        let pos = core.pos();
        if self.path.items.last() != Some(&(pos.x, pos.y)) {
            self.path.push((pos.x, pos.y));
        }
        self.faults.after_tick(core, t);
    }

    /// Publishes `m` alone (counted, a searched delta traced).
    pub async fn publish(&mut self, transport: &Transport, m: &Envelope) {
        self.trace(m);
        self.put(transport, &Packet::One(m.clone())).await;
    }

    /// Publishes one tick's messages packed into frames (`swarm_proto::frame::pack`; under tiles the
    /// searched delta goes alone): counted per payload, searched deltas traced.
    pub async fn publish_tick(&mut self, transport: &Transport, out: &[Envelope]) {
        out.iter().for_each(|m| self.trace(m));
        for p in frame::pack(out.to_vec(), transport.is_tiled()) {
            self.put(transport, &p).await;
        }
    }

    fn trace(&mut self, m: &Envelope) {
        if let Body::Searched(s) = &m.body {
            self.sent_at.push((s.seq, wall_us()));
        }
    }

    async fn put(&mut self, transport: &Transport, p: &Packet) {
        let bytes = p.encode();
        self.messages_sent += 1;
        self.bytes_sent += bytes.len() as u64;
        traffic::count_sent(&mut self.traffic, traffic::packet_kind_name(p), bytes.len());
        transport.put(p.kind(), p.goes_under_tile(), bytes).await;
    }

    /// When the earliest held sample is due.
    pub fn next_due(&self) -> Option<Instant> {
        self.held.keys().next().map(|&(due, _)| due)
    }

    /// Hands every held sample that is due to the core, earliest first.
    pub fn release_due(&mut self, core: &mut DroneCore, now: u64) {
        while let Some(e) = self.held.first_entry() {
            if e.key().0 > Instant::now() {
                break;
            }
            let (key, bytes) = e.remove();
            self.deliver(core, &key, &bytes, now);
        }
    }

    /// Handles one inbound event.
    pub async fn event(&mut self, core: &mut DroneCore, t: &Transport, ev: Event, now: u64) {
        let fp = core.config().mission;
        match ev {
            Event::Msg(key, bytes) => self.arrive(core, key, bytes, now),
            Event::Alive(key) => self.alive(core, &key, now),
            Event::Gone(key) => {
                if let Some((id, inc)) = topics::parse_alive(fp, &key) {
                    info!(peer = id, "peer left");
                    core.peer_gone_at(id, inc, now);
                }
            }
            Event::Query(q) => {
                let snap = core.snapshot(now).encode();
                traffic::count_sent(&mut self.traffic, traffic::SNAPSHOT_REPLY, snap.len());
                // Under our own key, the one the access control lets this drone answer on.
                t.reply(q, topics::snapshot(fp, core.config().id).to_string(), snap)
                    .await;
            }
        }
    }

    /// A data sample arrived from the network: the seam decides its fate.
    pub fn arrive(&mut self, core: &mut DroneCore, key: String, bytes: Vec<u8>, now: u64) {
        match self.faults.arrival(&key, &bytes) {
            Fate::Deliver => self.deliver(core, &key, &bytes, now),
            Fate::Drop => {}
            Fate::HoldUntil(due) if self.held.len() < HELD => {
                self.held.insert((due, self.arrivals), (key, bytes));
                self.arrivals += 1;
            }
            Fate::HoldUntil(_) => self.held_overflow += 1,
        }
    }

    /// Decodes a sample and merges what it carries (one message, or a tick frame's), unless the seam
    /// discards it.
    pub fn deliver(&mut self, core: &mut DroneCore, key: &str, bytes: &[u8], now: u64) {
        self.messages_received += 1;
        self.bytes_received += bytes.len() as u64;
        let relabelled = core.relabelled_keys();
        let packet = match core.decode_packet_from(key, bytes) {
            Ok(p) => p,
            Err(e) => {
                traffic::count_received(&mut self.traffic, traffic::UNDECODED, bytes.len());
                return self
                    .limiter
                    .warn(&format!("dropped network input: {e} (key {key})"));
            }
        };
        if core.relabelled_keys() > relabelled {
            self.relabel_limiter.warn(&format!(
                "key {key} relabelled by zenoh on the way: taken by its tail"
            ));
        }
        let kind = traffic::packet_kind_name(&packet);
        traffic::count_received(&mut self.traffic, kind, bytes.len());
        for env in packet.into_envelopes() {
            self.merge(core, env, now);
        }
    }

    /// Hands one decoded message to the core, unless the seam discards it.
    fn merge(&mut self, core: &mut DroneCore, env: Envelope, now: u64) {
        if !self.faults.admit(core, &env) {
            return;
        }
        let delta = match &env.body {
            Body::Searched(s) => Some((env.header.sender, s.seq)),
            _ => None,
        };
        let updates = core.updates_applied();
        match core.handle(env, now) {
            Ok(()) => {
                if core.updates_applied() > updates {
                    tracing::info!(
                        version = core.update_version(),
                        round = core.round(),
                        "adopted the operator's map update"
                    );
                }
                if let Some((sender, seq)) = delta.filter(|&(s, _)| s != core.config().id) {
                    self.merged_at.push((sender, seq, wall_us()));
                }
            }
            Err(e) => self.limiter.warn(&format!("dropped network input: {e}")),
        }
    }

    fn alive(&mut self, core: &mut DroneCore, key: &str, now: u64) {
        let fp = core.config().mission;
        match topics::parse_alive(fp, key) {
            Some((id, inc)) if id != core.config().id || inc != core.config().incarnation => {
                match core.peer_alive(id, inc, now) {
                    Ok(()) => {
                        if self.seen.insert(id) {
                            info!(peer = id, "peer joined");
                        }
                    }
                    Err(e) => self.limiter.warn(&format!(
                        "dropped network input: liveliness of drone {id}: {e}"
                    )),
                }
            }
            Some(_) => {}
            None => self
                .limiter
                .warn(&format!("dropped network input: liveliness key {key:?}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::MissionArgs;
    use coordinator_free::battery::ReturnRule;
    use coordinator_free::drone::DroneConfig;

    #[test]
    fn a_bounded_log_keeps_the_first_entries_and_counts_the_rest() {
        let mut l = BoundedLog::new(3);
        for i in 0..10 {
            l.push(i);
        }
        assert_eq!(l.items, vec![0, 1, 2]);
        assert_eq!(l.dropped, 7);
    }

    fn core(id: u16) -> DroneCore {
        let m = MissionArgs {
            heatmap: None,
            area: None,
            cell_m: None,
            speed_mps: crate::mission::DEFAULT_SPEED_MPS,
            alt_m: crate::mission::DEFAULT_ALT_M,
            policy: None,
            mission: "shell-test".into(),
            seed: 1,
            spawn: None,
            target: 0.8,
            cap_rounds: None,
            battery: None,
            recharge_rounds: 10,
            return_rule: ReturnRule::Safe { margin: 2 },
            pod: Default::default(),
            tile_cells: None,
        }
        .load()
        .expect("the bundled mission");
        let cfg = DroneConfig {
            id,
            incarnation: 1,
            mission: m.fingerprint,
            spawn: m.spawn,
            target_found: m.target,
            cap_rounds: m.cap_rounds,
            lease_ms: 1000,
            digest_every: 10,
            battery: None,
            agents: 2,
        };
        DroneCore::new(cfg, m.grid, m.policy)
    }

    /// Drops every third sample, holds the others 30 ms.
    struct Script(u32);

    impl Faults for Script {
        fn arrival(&mut self, _: &str, _: &[u8]) -> Fate {
            self.0 += 1;
            match self.0 % 3 {
                0 => Fate::Drop,
                _ => Fate::HoldUntil(Instant::now() + Duration::from_millis(30)),
            }
        }
    }

    #[test]
    fn the_seam_drops_and_holds_samples_until_they_are_due() {
        let mut peer = core(1);
        let mut me = core(0);
        let mut shell = Shell::new(100, Box::new(Script(0)), None);
        let fp = me.config().mission;
        let state = peer.tick(0).out;
        assert!(!state.is_empty());
        for _ in 0..3 {
            for m in &state {
                let key = topics::of(fp, m.body.kind(), 1);
                shell.arrive(&mut me, key, m.encode(), 0);
            }
        }
        let sent = 3 * state.len() as u64;
        assert_eq!(shell.messages_received, 0, "everything is held or dropped");
        assert!(shell.next_due().is_some());
        shell.release_due(&mut me, 0);
        assert_eq!(shell.messages_received, 0, "nothing is due yet");
        std::thread::sleep(Duration::from_millis(40));
        shell.release_due(&mut me, 40);
        assert_eq!(shell.messages_received, sent - sent / 3);
        assert!(shell.next_due().is_none());
        assert!(
            me.members().all().any(|(id, _)| id == 1),
            "the peer's messages merged"
        );
    }

    #[test]
    fn samples_beyond_the_held_bound_are_counted_as_overflow() {
        let mut me = core(0);
        struct HoldAll;
        impl Faults for HoldAll {
            fn arrival(&mut self, _: &str, _: &[u8]) -> Fate {
                Fate::HoldUntil(Instant::now() + Duration::from_secs(60))
            }
        }
        let mut shell = Shell::new(100, Box::new(HoldAll), None);
        for _ in 0..(HELD + 100) {
            shell.arrive(&mut me, "k".into(), vec![], 0);
        }
        assert_eq!(shell.held.len(), HELD);
        assert_eq!(shell.held_overflow, 100);
    }
}

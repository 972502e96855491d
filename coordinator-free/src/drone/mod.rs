//! One drone of the distributed swarm, free of I/O: messages and time in, messages and moves out.
//!
//! [`DroneCore`] is what a `swarm-node` process runs between its socket and its clock. Each tick plays the
//! round of [`crate::round`] (the same functions the trainer's simulator calls) from its own merged map:
//! it picks the best unclaimed unsearched target (drones with a lower id pick first and win conflicts),
//! observes, takes the Q-table's best valid move, applies the battery rule and publishes what it did.
//! Every input from the network is validated here; anything bad is dropped and counted, and never
//! changes the merged map.
//!
//! By concept: `config` (mission parameters), `inbound` (messages in), `outbound` (messages out), `tick`
//! (one round), `stop` (when a done drone may stop), `summary` (confirming a peer's map from its
//! summary), `confirm` (from its snapshot), `drops` (what was refused), `growth` (how much a
//! message may grow the map), `path` (where a peer can be), `rate` (how many messages a peer may send).

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use rand_xoshiro::Xoshiro256PlusPlus;
use swarm_proto::DroneId;

use crate::battery::Battery;
use crate::claims::Claims;
use crate::detection::Detection;
use crate::grid::{Cell, Grid};
use crate::guidance::{CLAIM_EXPONENT, TargetScorer, claim_exponent};
use crate::membership::Membership;
use crate::merged_map::MergedMap;
use crate::operator_key::OperatorKey;
use crate::policy::Policy;
use crate::round;

mod config;
mod confirm;
mod drops;
mod growth;
mod inbound;
mod outbound;
mod path;
mod rate;
mod stop;
mod summary;
mod tick;

pub use config::{DroneConfig, mission_fingerprint};
pub use drops::{DropReason, Dropped};
pub use growth::{SLACK_ROUNDS, SLACK_SHARE};
pub use outbound::DIGEST_SWARM;
pub use rate::{RATE_BURST, RATE_PER_MS};
pub use stop::{STOP_GRACE_LEASES, StopReason};
pub use tick::{ANSWER_SPACING_DRONES, Tick};

use growth::MissionClock;
use path::Paths;
use rate::RateLimits;
use stop::PeerDigest;
use summary::PeerSummary;

/// How many peers a catching-up drone asks for their snapshots. Each holds the whole merged map as it
/// heard it, and the digests repair what that missed. Until session 13 a catch-up asked every peer: at
/// 256 drones, the ~220 drones that rejoined after the start-up stall drew 255 snapshots each, and
/// snapshot replies were the most a drone sent (docs/benchmarks.md, "The first round at 256 drones").
pub const CATCH_UP_PEERS: usize = 2;

/// The catch-up sources of drone `me` among `heard`: the first [`CATCH_UP_PEERS`] ids after its own
/// (wrapping), so that drones catching up together ask different peers.
pub fn catch_up_picks(me: DroneId, heard: impl IntoIterator<Item = DroneId>) -> Vec<DroneId> {
    let mut ids: Vec<DroneId> = heard.into_iter().filter(|&id| id != me).collect();
    ids.sort_unstable_by_key(|&id| (id < me, id));
    ids.truncate(CATCH_UP_PEERS);
    ids
}

/// How far below the target the running sum of `check_done` may be and still call for the exact
/// found share: far above the rounding of either sum (~4e-12 of the total at 16,384 cells), so the
/// exact share decides whenever it could reach the target.
const FOUND_SLACK: f64 = 1e-6;

/// The prior's weight summed over the searched cells, in the order they were marked.
#[derive(Clone, Copy, Debug)]
struct FoundSum {
    /// The rank of the layer whose prior it sums (`None`: the mission's grid).
    layer: Option<(u64, u64)>,
    /// The searched cells it has added.
    cells: usize,
    /// Their weight.
    weight: f64,
}

/// One drone's decision logic and merged knowledge.
#[derive(Clone, Debug)]
pub struct DroneCore {
    cfg: DroneConfig,
    grid: Arc<Grid>,
    policy: Arc<Policy>,
    scorer: TargetScorer,
    map: MergedMap,
    claims: Claims,
    members: Membership,
    pos: Cell,
    battery: Option<Battery>,
    round: u32,
    seq: u32,
    target: Option<Cell>,
    rng: Xoshiro256PlusPlus,
    done: bool,
    reached_round: Option<u32>,
    dropped: Dropped,
    /// Messages taken under a key zenoh relabelled on the way (see [`DroneCore::decode_from`]).
    relabelled_keys: u64,
    moves: u32,
    dead: bool,
    finished: bool,
    last_tick: Option<u64>,
    idle_ticks: u32,
    rejoins: u32,
    /// Per peer, its latest digest or snapshot (see [`DroneCore::may_stop`]).
    digests: BTreeMap<DroneId, PeerDigest>,
    /// Per peer, its latest summary (see `summary`).
    summaries: BTreeMap<DroneId, PeerSummary>,
    /// Drones a peer's detailed summary showed fewer landings of (or other counters): their counters go
    /// in the next summaries, at most `summary::MAX_CARRIED_DRONES` a summary.
    carry: BTreeSet<DroneId>,
    /// (peer, bucket): the peer's latest summary hashed that bucket of drones otherwise than this map.
    /// A detailed summary's gaps in a bucket are carried only if it was so already (see
    /// `summary::DroneCore::note_gaps`).
    gaps: BTreeSet<(DroneId, usize)>,
    /// A peer's summary showed a lower layer: the next answer is a whole snapshot (it carries the update).
    owe_snapshot: bool,
    /// A peer's digest lacked some of this map's searched cells, or a peer came back: the next answer
    /// includes this drone's digest. Until session 9 a done drone's answer was its snapshot, which
    /// carried the searched set; a summary does not, and a flying peer (and the repair bound of
    /// `tests/sim.rs`) needs the cells, not only the counters that summaries settle at the end.
    owe_digest: bool,
    /// A done drone owes its peers a summary: its map grew, or a peer's digest, snapshot or summary
    /// differed from it.
    answer: bool,
    /// The [`confirm::MapMark`] of the map as of this drone's last snapshot (or its last done tick).
    sent_mark: Option<confirm::MapMark>,
    /// The mark of the map when `check_done` last computed the found share (see there).
    done_checked: Option<confirm::MapMark>,
    /// The running sum `check_done` rules the target out by (see `may_show_target`).
    found_sum: Option<FoundSum>,
    /// `idle_ticks` at this drone's latest snapshot (see `tick::ANSWER_SPACING_DRONES`).
    snapshot_tick: u32,
    /// Local time (ms) at which this drone first ticked as done.
    done_at: Option<u64>,
    /// Local time (ms) of its latest tick after a gap longer than the lease (0 before any): it was
    /// not listening before that, so a peer's silence is counted from then (see `may_stop`).
    awake_since: u64,
    /// Local time (ms) of its first tick (`None` before it): until then it waited at the start barrier,
    /// where links were still coming up, so a peer heard only before it may simply not be connected yet
    /// (see `may_stop`).
    flying_since: Option<u64>,
    /// Drones `0..expected` fly this mission (the node's `--agents-expected`; 0: none expected beyond
    /// those heard). One not heard since this drone's first tick holds it back once done (`may_stop`).
    expected: usize,
    /// Per drone, local time (ms) at which another drone's snapshot last brought this one a landing of
    /// it that it lacked: its map was still spreading here, whoever carried it (see `may_stop`).
    relayed: BTreeMap<DroneId, u64>,
    /// Per peer, its incarnation and the local time (ms) of the first of its snapshots this drone
    /// refused since it last took one: such a peer cannot confirm this map, so it holds the node's cap
    /// for a bounded time only (see `hears_unconfirmed`).
    refused: BTreeMap<DroneId, (u64, u64)>,
    /// Rounds the mission can have played, by this drone's ticks (see `growth`).
    clock: MissionClock,
    /// Each peer's newest reported position (see `path`).
    paths: Paths,
    /// Each peer's message budget (see `rate`).
    rates: RateLimits,
    /// The probability that one pass detects a survivor (docs/model.md section 13).
    detection: Detection,
    /// Operator updates this drone adopted (each one that outranked the layer it held).
    updates: u32,
    /// The round at which it adopted its latest update.
    update_round: Option<u32>,
    /// The first claim decided after adopting it: its round and target (what it re-planned to).
    replanned: Option<(u32, Option<Cell>)>,
    /// In a secure mission, the operator's public key: every update must carry its signature.
    operator_key: Option<OperatorKey>,
}

impl DroneCore {
    /// A drone at the mission's spawn, which counts as searched.
    pub fn new(cfg: DroneConfig, grid: Arc<Grid>, policy: Arc<Policy>) -> Self {
        let mut map = MergedMap::new(grid.len());
        let spawn = if grid.contains(cfg.spawn) {
            cfg.spawn
        } else {
            Cell::new(0, 0)
        };
        // Every drone knows the spawn, so every drone marks it searched itself (no message needed).
        map.mark(grid.index(spawn));
        let rng = round::drone_rng(cfg.mission, cfg.id);
        let agents = cfg.agents;
        DroneCore {
            // The simulator's claim guidance scores targets with this exponent (trainer `World::new`).
            scorer: TargetScorer::with_exponent(&grid, CLAIM_EXPONENT),
            members: Membership::new(cfg.lease_ms),
            battery: cfg.battery.as_ref().map(Battery::full),
            cfg: DroneConfig { spawn, ..cfg },
            grid,
            policy,
            map,
            claims: Claims::default(),
            pos: spawn,
            round: 0,
            seq: 0,
            target: None,
            rng,
            done: false,
            reached_round: None,
            dropped: Dropped::default(),
            relabelled_keys: 0,
            moves: 0,
            dead: false,
            finished: false,
            last_tick: None,
            idle_ticks: 0,
            rejoins: 0,
            digests: BTreeMap::new(),
            summaries: BTreeMap::new(),
            carry: BTreeSet::new(),
            gaps: BTreeSet::new(),
            owe_snapshot: false,
            owe_digest: false,
            answer: false,
            sent_mark: None,
            done_checked: None,
            found_sum: None,
            snapshot_tick: 0,
            done_at: None,
            awake_since: 0,
            flying_since: None,
            expected: 0,
            relayed: BTreeMap::new(),
            refused: BTreeMap::new(),
            clock: MissionClock::new(),
            paths: Paths::new(spawn),
            rates: RateLimits::new(agents),
            detection: Detection::CERTAIN,
            updates: 0,
            update_round: None,
            replanned: None,
            operator_key: None,
        }
    }

    /// The same drone in a secure mission: it adopts a map update, direct or relayed in a snapshot,
    /// only with `key`'s signature over it (docs/security.md, "The operator credential").
    pub fn with_operator_key(mut self, key: OperatorKey) -> Self {
        self.operator_key = Some(key);
        self
    }

    /// The same drone under the detection model `detection` (before its first tick): its values,
    /// claims and progress read remaining probability and POS, as the simulator's do.
    pub fn with_detection(mut self, detection: Detection) -> Self {
        self.detection = detection;
        self.claims = Claims::under(detection);
        self.scorer = TargetScorer::with_exponent(&self.grid, claim_exponent(detection));
        self
    }

    /// The same drone in a mission of `drones` drones that all fly (ids `0..drones`; the node's
    /// `--agents-expected`): once done, it waits for every one of them it has not heard since its own
    /// first tick (until the caller's cap), rather than only for those it heard (see `may_stop`).
    pub fn expecting(mut self, drones: usize) -> Self {
        self.expected = drones.min(self.cfg.agents);
        self
    }

    /// The detection model this drone flies under.
    pub fn detection(&self) -> Detection {
        self.detection
    }

    /// The spawn's cell index, which counts as one pass.
    fn home_index(&self) -> Option<usize> {
        let s = self.cfg.spawn;
        self.grid.contains(s).then(|| self.grid.index(s))
    }

    /// Marks the drone done once its merged map shows the target. It runs after every message
    /// handled, and the found share is a pass over every cell (16,384 on 128 x 128): at 128 drones,
    /// ~520 messages a tick, that was 29% of a flying drone's CPU (perf, session 9). The share depends
    /// on the map only, and one growing map with the same [`confirm::MapMark`] is the same map, so it
    /// is computed again only when the mark moved. At P = 1 the mark moves with nearly every delta
    /// (10.5% of a flying drone's CPU at 128, session 10), so a running sum of the searched weight
    /// ([`FoundSum`]) rules the target out first, and the exact share decides only near it.
    fn check_done(&mut self) {
        if self.done {
            return;
        }
        let mark = self.map_mark();
        if self.done_checked == Some(mark) {
            return;
        }
        self.done_checked = Some(mark);
        if self.detection.is_certain() && !self.may_show_target() {
            return;
        }
        if self.found() >= self.cfg.target_found {
            self.done = true;
            self.reached_round = Some(self.round);
        }
    }

    /// Whether the found share may have reached the target, by the running sum of the prior's weight
    /// over the searched cells (P = 1 only): it adds the cells marked since it last looked, and starts
    /// again when the layer (so the prior) changed. The sum runs in marking order, the exact share
    /// ([`MergedMap::found`]) in cell order, so the two may differ by rounding (at most about
    /// cells x 2^-52 of the total for weights >= 0): below the target by more than [`FOUND_SLACK`]
    /// the exact share is below it too, and the decision is the exact share's, as before.
    fn may_show_target(&mut self) -> bool {
        let layer = self.map.layer().map(|l| l.rank());
        let prior = self.map.prior(&self.grid);
        let mut sum = match self.found_sum {
            Some(s) if s.layer == layer => s,
            _ => FoundSum {
                layer,
                cells: 0,
                weight: 0.0,
            },
        };
        let w = prior.weights();
        sum.weight += self
            .map
            .marked_since(sum.cells)
            .iter()
            .map(|&c| f64::from(w[c as usize]))
            .sum::<f64>();
        sum.cells = self.map.searched_count() as usize;
        let share = sum.weight / prior.total_weight();
        self.found_sum = Some(sum);
        share + FOUND_SLACK >= self.cfg.target_found
    }

    /// The merged map.
    pub fn map(&self) -> &MergedMap {
        &self.map
    }

    /// The claims heard.
    pub fn claims(&self) -> &Claims {
        &self.claims
    }

    /// Membership as known here.
    pub fn members(&self) -> &Membership {
        &self.members
    }

    /// Whether `incarnation` is the incarnation of `id` whose liveliness token this drone holds: the one
    /// a catching-up drone may take a whole map from (a snapshot from any other is no catch-up source).
    pub fn vouched(&self, id: DroneId, incarnation: u64) -> bool {
        self.members
            .all()
            .any(|(i, p)| i == id && p.incarnation == incarnation && p.confirmed && !p.gone)
    }

    /// The peers a catch-up (a late join, a restart, a rejoin) asks for their snapshots: among the
    /// live token holders that have spoken, [`catch_up_picks`].
    pub fn catch_up_sources(&self, now: u64) -> Vec<DroneId> {
        let heard = (self.members.live(now))
            .filter(|(_, p)| p.confirmed && p.spoke)
            .map(|(id, _)| id);
        catch_up_picks(self.cfg.id, heard)
    }

    /// Found share of the merged map (under imperfect detection its POS, the same number at P = 1).
    pub fn found(&self) -> f64 {
        if self.detection.is_certain() {
            return self.map.found(&self.grid);
        }
        self.map.pos(&self.grid, self.detection, self.home_index())
    }

    /// Whether this drone stopped (target reached or cap).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The round at which the merged map first showed the target, if it did.
    pub fn reached_round(&self) -> Option<u32> {
        self.reached_round
    }

    /// Rounds played.
    pub fn round(&self) -> u32 {
        self.round
    }

    /// Moves made.
    pub fn moves(&self) -> u32 {
        self.moves
    }

    /// Current cell.
    pub fn pos(&self) -> Cell {
        self.pos
    }

    /// The battery, when the mission models one.
    pub fn battery(&self) -> Option<Battery> {
        self.battery
    }

    /// Current claimed target.
    pub fn target(&self) -> Option<Cell> {
        self.target
    }

    /// How often this drone found itself presumed dead (a tick more than a lease after the previous one).
    pub fn rejoins(&self) -> u32 {
        self.rejoins
    }

    /// Dropped inputs.
    pub fn dropped(&self) -> Dropped {
        self.dropped
    }

    /// Messages taken under a key zenoh relabelled on the way, read by the key's tail.
    pub fn relabelled_keys(&self) -> u64 {
        self.relabelled_keys
    }

    /// Live peers at `now`.
    pub fn live_peers(&self, now: u64) -> usize {
        self.members.live(now).count()
    }

    /// Operator updates adopted: each that outranked the layer held (docs/model.md, "Operator updates").
    pub fn updates_applied(&self) -> u32 {
        self.updates
    }

    /// The round at which this drone adopted its latest operator update, and the first claim it decided
    /// after it (round and target): how soon it re-planned.
    pub fn replan(&self) -> (Option<u32>, Option<(u32, Option<Cell>)>) {
        (self.update_round, self.replanned)
    }

    /// The version of the operator's update this drone plans on (0: none).
    pub fn update_version(&self) -> u64 {
        self.map.layer().map_or(0, |l| l.version())
    }

    /// The configuration.
    pub fn config(&self) -> &DroneConfig {
        &self.cfg
    }
}

#[cfg(test)]
mod bounds_tests;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod update_tests;

//! One drone of the distributed swarm, free of I/O: messages and time in, messages and moves out.
//!
//! [`DroneCore`] is what a `swarm-node` process runs between its socket and its clock. Each tick it plays
//! the simulator's claims round (`trainer`'s `World::begin_round`, `guide`, `observe`) from its own merged
//! map: it picks the best unclaimed unsearched target (drones with a lower id pick first and win
//! conflicts), observes, takes the Q-table's best valid move, applies the battery rule and publishes what
//! it did. Every input from the network is validated here; anything bad is dropped and counted, and never
//! changes the merged map.

use std::collections::BTreeMap;
use std::sync::Arc;

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use swarm_proto::{
    Body, ClaimMsg, DecodeError, Digest, DroneId, Envelope, Header, Mode, PROTOCOL_VERSION,
    Searched, Snapshot, State, Visit,
};

use crate::action::{Action, step, valid_mask};
use crate::battery::{Battery, BatteryConfig, Decision, Mode as BatteryMode};
use crate::claims::{ClaimEntry, ClaimKind, Claims};
use crate::grid::{Cell, Grid};
use crate::guidance::{CLAIM_EXPONENT, TargetScorer};
use crate::membership::{Membership, Refusal};
use crate::merged_map::MergedMap;
use crate::observation::observe;
use crate::policy::Policy;

/// How long a done drone waits for a peer it no longer hears before it may stop without that peer's
/// confirmation, in leases (see [`DroneCore::may_stop`]). A killed drone never comes back; one cut off
/// by a stalled link or a partition usually does: zenoh closes the link after one lease and retries the
/// connection at least once a second, but under heavy loss (20% of the packets, `--netns`) getting a TCP
/// connection and zenoh's handshake through took up to 3-4 s, so the grace is 5 leases.
pub const STOP_GRACE_LEASES: u64 = 5;

/// The latest digest (or snapshot) a peer incarnation sent: its round and its whole searched set.
#[derive(Clone, Debug, PartialEq, Eq)]
struct PeerDigest {
    incarnation: u64,
    round: u32,
    searched: u32,
    bits: Vec<u8>,
}

/// Parameters every drone of a mission shares, plus this drone's identity.
#[derive(Clone, Debug)]
pub struct DroneConfig {
    /// This drone's id.
    pub id: DroneId,
    /// Unique per process start; later starts compare greater.
    pub incarnation: u64,
    /// The mission fingerprint (see [`mission_fingerprint`]).
    pub mission: u64,
    /// Where every drone starts (and recharges).
    pub spawn: Cell,
    /// Found share that ends the mission (0.8 in the thesis).
    pub target_found: f64,
    /// Rounds after which a drone stops even short of the target.
    pub cap_rounds: u32,
    /// A peer not heard for this long (ms) is no longer live; its claims lapse.
    pub lease_ms: u64,
    /// Publish a digest every this many rounds (0: never, except once when done).
    pub digest_every: u32,
    /// Battery parameters, if the mission models one.
    pub battery: Option<BatteryConfig>,
}

/// Why a done drone may stop (see [`DroneCore::stop_check`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// Every peer it heard is done with exactly its map.
    Synced,
    /// Some peer was only silent for the grace (killed, or cut off that long): its map is unconfirmed.
    Grace,
}

impl StopReason {
    /// The name reports use (`stopped_by`).
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Synced => "synced",
            StopReason::Grace => "grace",
        }
    }
}

/// Why an input was dropped; every variant is counted in [`Dropped`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DropReason {
    /// Not a message (see [`DecodeError`]).
    Undecodable(String),
    /// Another protocol version.
    Version(u16),
    /// Another mission.
    Mission(u64),
    /// A cell off the grid, or a bitset of the wrong length.
    OffGrid,
    /// A claim of a cell that is no target: off the grid or of zero weight.
    UnknownPoi,
    /// One drone id at two positions (or two live incarnations) at once, or a message sent as this drone.
    Conflict,
    /// From a dead or superseded incarnation.
    Stale,
    /// Published under another drone's key than its header's sender: the key is what the network's access
    /// control checks against the publisher's credential, so the header must agree with it.
    Impersonation,
}

impl DropReason {
    /// A short stable name, for counters and logs.
    pub fn name(&self) -> &'static str {
        match self {
            DropReason::Undecodable(_) => "undecodable",
            DropReason::Version(_) => "version",
            DropReason::Mission(_) => "mission",
            DropReason::OffGrid => "off_grid",
            DropReason::UnknownPoi => "unknown_poi",
            DropReason::Conflict => "conflict",
            DropReason::Stale => "stale",
            DropReason::Impersonation => "impersonation",
        }
    }
}

impl std::fmt::Display for DropReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DropReason::Undecodable(e) => write!(f, "undecodable: {e}"),
            DropReason::Version(v) => write!(f, "protocol version {v}"),
            DropReason::Mission(m) => write!(f, "mission {m:016x}"),
            r => f.write_str(r.name()),
        }
    }
}

/// Counts of dropped inputs, by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Dropped {
    /// Undecodable bytes.
    pub undecodable: u64,
    /// Another protocol version.
    pub version: u64,
    /// Another mission's fingerprint.
    pub mission: u64,
    /// Cells off the grid.
    pub off_grid: u64,
    /// Claims of cells that are no target.
    pub unknown_poi: u64,
    /// One id at two positions at once.
    pub conflict: u64,
    /// Dead or superseded incarnations.
    pub stale: u64,
    /// Header sender different from the drone id of the key it came under.
    #[serde(default)]
    pub impersonation: u64,
}

impl Dropped {
    /// Total dropped.
    pub fn total(&self) -> u64 {
        self.undecodable
            + self.version
            + self.mission
            + self.off_grid
            + self.unknown_poi
            + self.conflict
            + self.stale
            + self.impersonation
    }

    /// Adds another drone's counters.
    pub fn add(&mut self, o: &Dropped) {
        self.undecodable += o.undecodable;
        self.version += o.version;
        self.mission += o.mission;
        self.off_grid += o.off_grid;
        self.unknown_poi += o.unknown_poi;
        self.conflict += o.conflict;
        self.stale += o.stale;
        self.impersonation += o.impersonation;
    }

    fn count(&mut self, r: &DropReason) {
        let c = match r {
            DropReason::Undecodable(_) => &mut self.undecodable,
            DropReason::Version(_) => &mut self.version,
            DropReason::Mission(_) => &mut self.mission,
            DropReason::OffGrid => &mut self.off_grid,
            DropReason::UnknownPoi => &mut self.unknown_poi,
            DropReason::Conflict => &mut self.conflict,
            DropReason::Stale => &mut self.stale,
            DropReason::Impersonation => &mut self.impersonation,
        };
        *c += 1;
    }
}

/// The fingerprint of a mission: the grid (size and every weight), the policy file, and the parameters
/// every drone must share. Drones of different missions never merge each other's messages.
pub fn mission_fingerprint(grid: &Grid, policy: &[u8], params: &str) -> u64 {
    let mut weights = Vec::with_capacity(grid.len() * 4 + 16);
    weights.extend_from_slice(&(grid.width() as u64).to_le_bytes());
    weights.extend_from_slice(&(grid.height() as u64).to_le_bytes());
    for w in grid.weights() {
        weights.extend_from_slice(&w.to_bits().to_le_bytes());
    }
    swarm_proto::Fingerprint::default()
        .field("grid", &weights)
        .field("policy", policy)
        .field("params", params.as_bytes())
        .finish()
}

/// What one tick decided.
#[derive(Clone, Debug, Default)]
pub struct Tick {
    /// The move taken, if any.
    pub action: Option<Action>,
    /// Messages to publish, in order.
    pub out: Vec<Envelope>,
    /// More than a lease passed since the previous tick (the process was hung or cut off), so the peers
    /// presumed it dead: this tick announced it again without moving, and the caller should fetch the
    /// peers' snapshots before the next one.
    pub rejoined: bool,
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
    moves: u32,
    dead: bool,
    finished: bool,
    last_tick: Option<u64>,
    idle_ticks: u32,
    rejoins: u32,
    /// Per peer, its latest digest or snapshot (see [`DroneCore::may_stop`]).
    digests: BTreeMap<DroneId, PeerDigest>,
    /// A done drone owes its peers a snapshot: its map grew, or a peer's digest differed from it.
    answer: bool,
    /// Searched cells in the last snapshot this drone sent.
    sent_searched: u32,
    /// Local time (ms) at which this drone first ticked as done.
    done_at: Option<u64>,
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
        let seed = cfg.mission ^ (cfg.id as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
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
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            done: false,
            reached_round: None,
            dropped: Dropped::default(),
            moves: 0,
            dead: false,
            finished: false,
            last_tick: None,
            idle_ticks: 0,
            rejoins: 0,
            digests: BTreeMap::new(),
            answer: false,
            sent_searched: 0,
            done_at: None,
        }
    }

    fn header(&self) -> Header {
        Header {
            version: PROTOCOL_VERSION,
            mission: self.cfg.mission,
            sender: self.cfg.id,
            incarnation: self.cfg.incarnation,
        }
    }

    fn envelope(&self, body: Body) -> Envelope {
        Envelope {
            header: self.header(),
            body,
        }
    }

    /// Decodes and handles bytes from the network; a drop is counted and returned.
    pub fn handle_bytes(&mut self, bytes: &[u8], now: u64) -> Result<(), DropReason> {
        let env = self.decode(bytes)?;
        self.handle(env, now)
    }

    /// Decodes bytes from the network without handling them; a failure is counted and returned.
    pub fn decode(&mut self, bytes: &[u8]) -> Result<Envelope, DropReason> {
        Envelope::decode(bytes, self.cfg.mission).map_err(|e| {
            let r = match e {
                DecodeError::Version(v) => DropReason::Version(v),
                DecodeError::Mission { got, .. } => DropReason::Mission(got),
                e => DropReason::Undecodable(e.to_string()),
            };
            self.dropped.count(&r);
            r
        })
    }

    /// Decodes bytes that arrived under the key expression `key`, and checks that the key is the one the
    /// header's sender publishes this kind under (`swarm/v1/<mission>/<kind>/<sender>`). In secure mode the
    /// network lets a drone publish only under its own id, so this check binds the header to the
    /// authenticated publisher; in open mode it still stops a sender from speaking under two names.
    pub fn decode_from(&mut self, key: &str, bytes: &[u8]) -> Result<Envelope, DropReason> {
        let env = self.decode(bytes)?;
        if key != swarm_proto::topics::of(self.cfg.mission, env.body.kind(), env.header.sender) {
            self.dropped.count(&DropReason::Impersonation);
            return Err(DropReason::Impersonation);
        }
        Ok(env)
    }

    /// Handles a decoded message; a drop is counted and returned, and leaves the map untouched.
    pub fn handle(&mut self, env: Envelope, now: u64) -> Result<(), DropReason> {
        let r = self.try_handle(env, now);
        if let Err(e) = &r {
            self.dropped.count(e);
        }
        r
    }

    fn refusal(r: Refusal) -> DropReason {
        match r {
            Refusal::Conflict => DropReason::Conflict,
            Refusal::Stale => DropReason::Stale,
        }
    }

    fn try_handle(&mut self, env: Envelope, now: u64) -> Result<(), DropReason> {
        let h = env.header;
        if h.version != PROTOCOL_VERSION {
            return Err(DropReason::Version(h.version));
        }
        if h.mission != self.cfg.mission {
            return Err(DropReason::Mission(h.mission));
        }
        if h.sender == self.cfg.id {
            // Our own echo is harmless; another process using our id is a conflict.
            return if h.incarnation == self.cfg.incarnation {
                Ok(())
            } else {
                Err(DropReason::Conflict)
            };
        }
        // Validate everything before touching any state, so a bad message changes nothing.
        let n = self.grid.len();
        let on_grid = |c: u32| (c as usize) < n;
        let bits_ok = |b: &[u8]| b.len() == n.div_ceil(8);
        match &env.body {
            Body::State(s) => {
                let c = Cell::new(s.x as i32, s.y as i32);
                if !self.grid.contains(c) || s.target.is_some_and(|t| !on_grid(t)) {
                    return Err(DropReason::OffGrid);
                }
            }
            Body::Searched(s) => {
                if !s.visits.iter().all(|v| on_grid(v.cell)) {
                    return Err(DropReason::OffGrid);
                }
            }
            Body::Claim(c) | Body::Release(c) | Body::Reached(c) => {
                if !on_grid(c.cell) || self.grid.weights()[c.cell as usize] <= 0.0 {
                    return Err(DropReason::UnknownPoi);
                }
            }
            Body::Digest(d) => {
                if !bits_ok(&d.bits) {
                    return Err(DropReason::OffGrid);
                }
            }
            Body::Snapshot(s) => {
                let cells_ok = s
                    .counts
                    .iter()
                    .all(|d| d.visits.iter().all(|v| on_grid(v.cell)));
                if !bits_ok(&s.bits) || !cells_ok || !s.claims.iter().all(|c| on_grid(c.3)) {
                    return Err(DropReason::OffGrid);
                }
            }
        }
        // A snapshot relays others' knowledge; it does not speak for its sender's liveness.
        if !matches!(env.body, Body::Snapshot(_))
            && let Err(r) = self.members.accept(h.sender, h.incarnation, now)
        {
            // A message of an incarnation whose token went (killed or cut off, sent before that): what it
            // searched still counts for the map, never for liveness, positions or claims.
            if self.members.went(h.sender, h.incarnation) {
                match env.body {
                    Body::Searched(s) => {
                        for v in s.visits {
                            self.map.merge_visit(h.sender, v);
                        }
                    }
                    Body::Reached(c) => {
                        self.map.mark(c.cell as usize);
                    }
                    Body::Digest(d) => {
                        self.map.merge_bits(&d.bits);
                        self.note_digest(h, d.round, d.searched, d.bits);
                    }
                    _ => return Err(DropReason::Stale),
                }
                self.check_done();
                return Ok(());
            }
            return Err(Self::refusal(r));
        }
        match env.body {
            Body::State(s) => {
                self.members.set_state(h.sender, s).map_err(Self::refusal)?;
                // The state renews the claim's lease; it also carries the claim, for a drone that
                // missed the claim message itself.
                if let Some(t) = s.target
                    && self.grid.weights()[t as usize] > 0.0
                {
                    self.claims.apply(
                        h.sender,
                        ClaimEntry {
                            incarnation: h.incarnation,
                            // The state of round r comes from the tick that played round r - 1, where
                            // the claim was decided (and where a Release or new Claim would carry r - 1).
                            round: s.round.saturating_sub(1),
                            kind: ClaimKind::Claim,
                            cell: t,
                        },
                    );
                }
            }
            Body::Searched(s) => {
                for v in s.visits {
                    self.map.merge_visit(h.sender, v);
                }
            }
            Body::Claim(c) => self.apply_claim(h, ClaimKind::Claim, c),
            Body::Release(c) => self.apply_claim(h, ClaimKind::Release, c),
            Body::Reached(c) => {
                self.apply_claim(h, ClaimKind::Reached, c);
                self.map.mark(c.cell as usize);
            }
            Body::Digest(d) => {
                self.map.merge_bits(&d.bits);
                self.note_digest(h, d.round, d.searched, d.bits);
            }
            Body::Snapshot(s) => {
                self.map.merge_bits(&s.bits);
                let searched = s.bits.iter().map(|b| b.count_ones()).sum();
                self.note_digest(h, s.round, searched, s.bits.clone());
                for d in s.counts {
                    for v in d.visits {
                        self.map.merge_visit(d.drone, v);
                    }
                }
                for (holder, incarnation, round, cell) in s.claims {
                    if holder != self.cfg.id && self.grid.weights()[cell as usize] > 0.0 {
                        self.claims.apply(
                            holder,
                            ClaimEntry {
                                incarnation,
                                round,
                                kind: ClaimKind::Claim,
                                cell,
                            },
                        );
                    }
                }
            }
        }
        self.check_done();
        Ok(())
    }

    /// Keeps a peer's digest (or snapshot) if it is its current incarnation's newest: a later round, or
    /// the same round with more cells (a map only grows). A done peer's round no longer changes, so a
    /// digest of the round of its `done` state was sent after its last move. When this drone's map
    /// differs from it, a done drone answers with its own snapshot on its next tick.
    fn note_digest(&mut self, h: Header, round: u32, searched: u32, bits: Vec<u8>) {
        if self
            .members
            .all()
            .all(|(id, p)| id != h.sender || p.incarnation != h.incarnation)
        {
            return;
        }
        if bits != self.map.bits() {
            self.answer = true;
        }
        let newer = self.digests.get(&h.sender).is_none_or(|d| {
            d.incarnation != h.incarnation || (round, searched) >= (d.round, d.searched)
        });
        if newer {
            self.digests.insert(
                h.sender,
                PeerDigest {
                    incarnation: h.incarnation,
                    round,
                    searched,
                    bits,
                },
            );
        }
    }

    /// Whether this drone, done, may stop now without taking a searched cell away from the swarm.
    ///
    /// The rule, for every peer ever heard (its current incarnation):
    /// - it is *synced*: its latest state is `done`, and its latest digest or snapshot, of that state's
    ///   round or later (so sent after its last move), holds exactly this drone's searched set: each
    ///   holds every cell the other has; or
    /// - it has not been heard for [`STOP_GRACE_LEASES`] leases (killed, or cut off for that long).
    ///
    /// A peer whose token comes back (a healed partition, a resumed process) must send a new digest
    /// first: what it sent before it went no longer counts ([`DroneCore::peer_alive`]). A peer that is
    /// live but not done, or done with a different map, holds this drone back; a done drone answers a
    /// differing digest with its snapshot (see [`DroneCore::tick`]), so two done drones that can talk
    /// converge within a tick or two. The wait is not bounded here: the caller stops anyway some time
    /// after [`DroneCore::done_for`] (the node: `--linger-ticks`).
    pub fn may_stop(&self, now: u64) -> bool {
        self.stop_check(now).is_some()
    }

    /// [`DroneCore::may_stop`], saying why: `Some(Synced)` when every peer holds exactly this map,
    /// `Some(Grace)` when some peer counted only by having been silent for the grace.
    pub fn stop_check(&self, now: u64) -> Option<StopReason> {
        if !self.done {
            return None;
        }
        let grace = self.cfg.lease_ms.saturating_mul(STOP_GRACE_LEASES);
        let ours = self.map.bits();
        let mut reason = StopReason::Synced;
        for (id, p) in self.members.all() {
            let synced = p.state.is_some_and(|s| {
                s.mode == Mode::Done
                    && self.digests.get(&id).is_some_and(|d| {
                        d.incarnation == p.incarnation && d.round >= s.round && d.bits == ours
                    })
            });
            if !synced {
                if now.saturating_sub(p.last_heard) <= grace {
                    return None;
                }
                reason = StopReason::Grace;
            }
        }
        Some(reason)
    }

    /// How long (ms) this drone has been done, counted from its first tick as done.
    pub fn done_for(&self, now: u64) -> Option<u64> {
        self.done_at.map(|t| now.saturating_sub(t))
    }

    fn apply_claim(&mut self, h: Header, kind: ClaimKind, c: ClaimMsg) {
        self.claims.apply(
            h.sender,
            ClaimEntry {
                incarnation: h.incarnation,
                round: c.round,
                kind,
                cell: c.cell,
            },
        );
    }

    /// A peer's liveliness token appeared.
    pub fn peer_alive(
        &mut self,
        id: DroneId,
        incarnation: u64,
        now: u64,
    ) -> Result<(), DropReason> {
        if id == self.cfg.id {
            return if incarnation == self.cfg.incarnation {
                Ok(())
            } else {
                self.dropped.conflict += 1;
                Err(DropReason::Conflict)
            };
        }
        let revived = self.members.went(id, incarnation);
        self.members.confirm(id, incarnation, now).map_err(|r| {
            let r = Self::refusal(r);
            self.dropped.count(&r);
            r
        })?;
        if revived {
            // Back from a partition or a hang: it may hold cells this drone never saw, so only a digest
            // sent from now on says whether the two maps agree.
            self.digests.remove(&id);
            self.answer = true;
        }
        Ok(())
    }

    /// A peer's liveliness token was withdrawn: it is gone and its claims lapse at once.
    pub fn peer_gone(&mut self, id: DroneId, incarnation: u64) {
        self.members.gone(id, incarnation);
    }

    fn check_done(&mut self) {
        if !self.done && self.map.found(&self.grid) >= self.cfg.target_found {
            self.done = true;
            self.reached_round = Some(self.round);
        }
    }

    fn mode(&self) -> Mode {
        if self.done {
            return Mode::Done;
        }
        if self.dead {
            return Mode::Dead;
        }
        match self.battery.map(|b| b.mode) {
            Some(BatteryMode::Returning) => Mode::Returning,
            Some(BatteryMode::Charging(_)) => Mode::Charging,
            Some(BatteryMode::Dead) => Mode::Dead,
            _ => Mode::Searching,
        }
    }

    /// This drone's state message.
    pub fn state(&self) -> Envelope {
        self.envelope(Body::State(State {
            round: self.round,
            x: self.pos.x as u16,
            y: self.pos.y as u16,
            battery: self.battery.map(|b| b.level),
            mode: self.mode(),
            target: self.target.map(|t| self.grid.index(t) as u32),
        }))
    }

    /// This drone's state before its first move: waiting for its peers, or `ready` (it has heard them all).
    pub fn waiting_state(&self, ready: bool) -> Envelope {
        let mut env = self.state();
        if let Body::State(s) = &mut env.body {
            s.mode = if ready { Mode::Ready } else { Mode::Waiting };
        }
        env
    }

    /// A digest of the merged searched set.
    pub fn digest(&self) -> Envelope {
        self.envelope(Body::Digest(Digest {
            round: self.round,
            searched: self.map.searched_count(),
            bits: self.map.bits(),
        }))
    }

    /// The whole merged map and the live claims, for a late joiner.
    pub fn snapshot(&self, now: u64) -> Envelope {
        let mut claims: Vec<_> = self
            .claims
            .entries()
            .filter(|&(h, e)| e.claimed().is_some() && self.members.is_live(h, now))
            .map(|(h, e)| (h, e.incarnation, e.round, e.cell))
            .collect();
        if let Some(t) = self.target {
            claims.push((
                self.cfg.id,
                self.cfg.incarnation,
                self.round.saturating_sub(1),
                self.grid.index(t) as u32,
            ));
        }
        self.envelope(Body::Snapshot(Snapshot {
            round: self.round,
            bits: self.map.bits(),
            counts: self.map.drone_counts(),
            claims,
        }))
    }

    /// Plays one round: returns the move taken (if any) and the messages to publish.
    pub fn tick(&mut self, now: u64) -> Tick {
        let mut out = Vec::new();
        let gap = self.last_tick.map(|t| now.saturating_sub(t));
        self.last_tick = Some(now);
        if gap.is_some_and(|g| g > self.cfg.lease_ms) && !self.done {
            // Hung (or cut off) for longer than the lease: every peer presumed this drone dead and may
            // have taken its targets. Announce it again (state and digest) and stay this tick; the peers
            // accept it back, and the caller merges their snapshots before it moves on.
            self.rejoins += 1;
            out.push(self.state());
            out.push(self.digest());
            return Tick {
                action: None,
                out,
                rejoined: true,
            };
        }
        self.check_done();
        if !self.done && self.round >= self.cfg.cap_rounds {
            // The cap ends the mission for this drone, short of the target.
            self.done = true;
        }
        if self.done {
            self.done_at.get_or_insert(now);
            if !self.finished {
                // Once, on stopping: give the claim up and send the whole map, which repairs any delta
                // (and visit counter) a peer missed, so the final maps agree.
                self.finished = true;
                if let Some(t) = self.target.take() {
                    out.push(self.release(t));
                }
                out.push(self.snapshot(now));
            } else {
                // A stopped drone keeps repairing its peers: a peer cut off when this drone stopped
                // (or that missed the final snapshot) still gets every cell and counter it searched.
                // It also answers at once when its map grew since its last snapshot, when a peer's
                // digest differed from its map, or when a peer came back: that is what lets two done
                // drones confirm they hold the same map (see `may_stop`).
                self.idle_ticks += 1;
                let periodic = self.cfg.digest_every > 0
                    && self.idle_ticks.is_multiple_of(self.cfg.digest_every);
                if periodic || self.answer || self.map.searched_count() > self.sent_searched {
                    out.push(self.snapshot(now));
                }
            }
            self.answer = false;
            self.sent_searched = self.map.searched_count();
            out.push(self.state());
            return Tick {
                action: None,
                out,
                rejoined: false,
            };
        }
        let me = self.cfg.id;
        let grid = Arc::clone(&self.grid);
        // (1)-(2): candidates and the claims of lower-id live drones, then this drone's target.
        let candidates: Vec<u32> = (0..grid.len() as u32)
            .filter(|&i| !self.map.is_searched(i as usize) && grid.weights()[i as usize] > 0.0)
            .collect();
        let taken = self.taken(&candidates, now);
        let target = self.scorer.best(&grid, &candidates, self.pos, &taken);
        if target != self.target {
            if let Some(old) = self.target {
                out.push(self.release(old));
            }
            if let Some(t) = target {
                out.push(self.envelope(Body::Claim(ClaimMsg {
                    round: self.round,
                    cell: grid.index(t) as u32,
                })));
            }
            self.target = target;
        }
        // (3)-(4): observe from the merged map and the live peers' positions, take the best valid move.
        let values = self.map.values(&grid);
        let others: Vec<Cell> = self
            .members
            .live(now)
            .filter_map(|(_, p)| p.state)
            .map(|s| Cell::new(s.x as i32, s.y as i32))
            .collect();
        let obs = observe(&grid, &values, self.pos, self.target, others);
        let mask = valid_mask(&grid, self.pos);
        let (proposed, _lookup) = self.policy.decide(&obs, mask, &mut self.rng);
        // (5): the battery may override the move.
        let decision = match (self.cfg.battery, self.battery.as_mut()) {
            (Some(cfg), Some(b)) => b.decide(&cfg, self.pos, self.cfg.spawn, proposed, |c| {
                if grid.contains(c) {
                    values[grid.index(c)]
                } else {
                    f32::MIN
                }
            }),
            _ => proposed.map_or(Decision::Stay, Decision::Move),
        };
        let mut action = None;
        if let Decision::Move(a) = decision
            && grid.contains(step(self.pos, a))
        {
            action = Some(a);
            self.pos = step(self.pos, a);
            self.moves += 1;
            let i = grid.index(self.pos);
            let count = self.map.land(me, i);
            self.seq += 1;
            out.push(self.envelope(Body::Searched(Searched {
                seq: self.seq,
                round: self.round,
                visits: vec![Visit {
                    cell: i as u32,
                    count,
                }],
            })));
            if let (Some(cfg), Some(b)) = (self.cfg.battery, self.battery.as_mut())
                && b.after_move(&cfg, self.pos, self.cfg.spawn)
            {
                self.dead = true;
            }
            if self.target == Some(self.pos) {
                self.target = None;
                let reached = ClaimMsg {
                    round: self.round,
                    cell: i as u32,
                };
                self.claims.apply(
                    me,
                    ClaimEntry {
                        incarnation: self.cfg.incarnation,
                        round: self.round,
                        kind: ClaimKind::Reached,
                        cell: i as u32,
                    },
                );
                out.push(self.envelope(Body::Reached(reached)));
            }
        }
        self.round += 1;
        self.check_done();
        out.push(self.state());
        if self.cfg.digest_every > 0 && self.round.is_multiple_of(self.cfg.digest_every) {
            out.push(self.digest());
        }
        Tick {
            action,
            out,
            rejoined: false,
        }
    }

    /// The targets of the live lower-id drones this round, which this drone must leave to them.
    ///
    /// The simulator's round lets drones claim in id order, each seeing the claims made before it in the
    /// same round. A claim message arrives one tick late, so instead each drone replays that order itself:
    /// for every live lower-id drone whose position it knows, it computes the pick that drone makes from
    /// the same merged map (the same deterministic rule, so the same answer wherever maps agree). A lower-id
    /// drone whose position is unknown yet is represented by the claim it announced.
    fn taken(&self, candidates: &[u32], now: u64) -> Vec<Cell> {
        let me = self.cfg.id;
        let mut taken: Vec<Cell> = Vec::new();
        for (id, peer) in self.members.live(now) {
            if id >= me {
                break;
            }
            let pick = match peer.state {
                Some(s) if s.mode == Mode::Done => None,
                Some(s) => {
                    let pos = Cell::new(s.x as i32, s.y as i32);
                    self.scorer.best(&self.grid, candidates, pos, &taken)
                }
                None => self.claims.claim_of(id).map(|c| self.grid.cell(c as usize)),
            };
            taken.extend(pick);
        }
        taken
    }

    fn release(&self, t: Cell) -> Envelope {
        self.envelope(Body::Release(ClaimMsg {
            round: self.round,
            cell: self.grid.index(t) as u32,
        }))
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

    /// Found share of the merged map.
    pub fn found(&self) -> f64 {
        self.map.found(&self.grid)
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

    /// Live peers at `now`.
    pub fn live_peers(&self, now: u64) -> usize {
        self.members.live(now).count()
    }

    /// The configuration.
    pub fn config(&self) -> &DroneConfig {
        &self.cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use swarm_proto::DroneCounts;

    const MISSION: u64 = 0xfeed;

    fn grid() -> Arc<Grid> {
        let w: Vec<f32> = (0..100).map(|i| ((i * 7) % 11) as f32).collect();
        Arc::new(Grid::new(10, 10, w).expect("grid"))
    }

    fn cfg(id: DroneId) -> DroneConfig {
        DroneConfig {
            id,
            incarnation: 100 + id as u64,
            mission: MISSION,
            spawn: Cell::new(5, 5),
            target_found: 0.8,
            cap_rounds: 100,
            lease_ms: 1000,
            digest_every: 5,
            battery: None,
        }
    }

    fn swarm(n: u16) -> Vec<DroneCore> {
        let (g, t) = (grid(), Arc::new(Policy::default()));
        (0..n)
            .map(|id| DroneCore::new(cfg(id), Arc::clone(&g), Arc::clone(&t)))
            .collect()
    }

    /// Plays rounds in-process: every drone ticks, then every message reaches every other drone.
    fn play(drones: &mut [DroneCore], rounds: u32) {
        for r in 0..rounds {
            let now = r as u64 * 100;
            let mut sent = Vec::new();
            for d in drones.iter_mut() {
                sent.extend(d.tick(now).out);
            }
            for d in drones.iter_mut() {
                for m in &sent {
                    // Through the wire format, as the node does.
                    let _ = d.handle_bytes(&m.encode(), now);
                }
            }
        }
    }

    #[test]
    fn in_process_swarm_completes_with_identical_maps() {
        let mut drones = swarm(4);
        play(&mut drones, 100);
        let h = drones[0].map().hash();
        for d in &drones {
            assert!(d.is_done(), "drone {} found {}", d.config().id, d.found());
            assert!(d.found() >= 0.8);
            assert_eq!(d.map().hash(), h);
            assert_eq!(d.dropped().total(), 0);
        }
        // Each drone searched something: the work was shared.
        assert!(drones.iter().all(|d| d.moves() > 0));
    }

    #[test]
    fn claims_resolve_to_the_lower_id() {
        let mut drones = far_swarm(2);
        play(&mut drones, 1);
        // Both spawned on the same cell and picked the same target; drone 1 then heard drone 0's claim,
        // lost the conflict and re-picked.
        play(&mut drones, 1);
        let (a, b) = (drones[0].target(), drones[1].target());
        assert!(a.is_some() && b.is_some());
        assert_ne!(a, b);
    }

    fn bad_inputs(d: &DroneCore) -> Vec<(Vec<u8>, &'static str)> {
        let h = |sender, incarnation| Header {
            version: PROTOCOL_VERSION,
            mission: MISSION,
            sender,
            incarnation,
        };
        let env = |body| Envelope {
            header: h(7, 1),
            body,
        };
        let state = |round, x| State {
            round,
            x,
            y: 0,
            battery: None,
            mode: Mode::Searching,
            target: None,
        };
        let mut other_version = env(Body::State(state(0, 0)));
        other_version.header.version = 2;
        let mut other_mission = env(Body::State(state(0, 0)));
        other_mission.header.mission = 1;
        let zero_weight = (0..100u32)
            .find(|&i| d.grid.weights()[i as usize] == 0.0)
            .expect("a zero-weight cell");
        vec![
            (vec![0xff, 0xff, 0xff], "undecodable"),
            (Vec::new(), "undecodable"),
            (other_version.encode(), "version"),
            (other_mission.encode(), "mission"),
            (
                env(Body::Searched(Searched {
                    seq: 1,
                    round: 0,
                    visits: vec![
                        Visit { cell: 0, count: 1 },
                        Visit {
                            cell: 100,
                            count: 1,
                        },
                    ],
                }))
                .encode(),
                "off_grid",
            ),
            (env(Body::State(state(1, 10))).encode(), "off_grid"),
            (
                env(Body::Digest(Digest {
                    round: 0,
                    searched: 0,
                    bits: vec![0xff; 3],
                }))
                .encode(),
                "off_grid",
            ),
            (
                env(Body::Snapshot(Snapshot {
                    round: 0,
                    bits: vec![0; 13],
                    counts: vec![DroneCounts {
                        drone: 2,
                        visits: vec![Visit {
                            cell: 500,
                            count: 1,
                        }],
                    }],
                    claims: vec![],
                }))
                .encode(),
                "off_grid",
            ),
            (
                env(Body::Claim(ClaimMsg {
                    round: 0,
                    cell: 100,
                }))
                .encode(),
                "unknown_poi",
            ),
            (
                env(Body::Claim(ClaimMsg {
                    round: 0,
                    cell: zero_weight,
                }))
                .encode(),
                "unknown_poi",
            ),
            // Drone 7 announces itself at (1,0) in round 3, then at (2,0) in round 3: the second is dropped.
            (env(Body::State(state(3, 1))).encode(), "ok"),
            (env(Body::State(state(3, 2))).encode(), "conflict"),
            // A second live incarnation of drone 7.
            (
                Envelope {
                    header: h(7, 2),
                    body: Body::Searched(Searched {
                        seq: 1,
                        round: 0,
                        visits: vec![Visit { cell: 1, count: 1 }],
                    }),
                }
                .encode(),
                "conflict",
            ),
            // Someone else sending as this drone.
            (
                Envelope {
                    header: h(d.config().id, 999),
                    body: Body::Reached(ClaimMsg { round: 0, cell: 1 }),
                }
                .encode(),
                "conflict",
            ),
        ]
    }

    #[test]
    fn every_bad_input_is_dropped_counted_and_harmless() {
        let mut d = swarm(1).remove(0);
        d.tick(0);
        let before = d.map().clone();
        let claims_before = d.claims().clone();
        let inputs = bad_inputs(&d);
        let mut expected = 0;
        for (bytes, what) in &inputs {
            let r = d.handle_bytes(bytes, 10);
            match r {
                Ok(()) => assert_eq!(*what, "ok"),
                Err(e) => {
                    assert_eq!(e.name(), *what, "{e}");
                    expected += 1;
                }
            }
        }
        assert_eq!(
            d.map(),
            &before,
            "a bad message never changes the merged map"
        );
        assert_eq!(d.claims(), &claims_before);
        let dr = d.dropped();
        assert_eq!(dr.total(), expected);
        assert_eq!(
            (
                dr.undecodable,
                dr.version,
                dr.mission,
                dr.off_grid,
                dr.unknown_poi,
                dr.conflict
            ),
            (2, 1, 1, 4, 2, 3)
        );
    }

    #[test]
    fn a_message_under_another_drones_key_is_impersonation() {
        let mut d = swarm(1).remove(0);
        d.tick(0);
        let before = d.map().clone();
        let fp = d.config().mission;
        let all = grid().len().div_ceil(8);
        let forged = Envelope {
            header: Header {
                version: PROTOCOL_VERSION,
                mission: fp,
                sender: 5,
                incarnation: 1,
            },
            body: Body::Digest(Digest {
                round: 1,
                searched: (all * 8) as u32,
                bits: vec![0xff; all],
            }),
        }
        .encode();
        // Drone 3's credential may publish only under .../3: a header claiming drone 5 is refused.
        let key3 = swarm_proto::topics::of(fp, "digest", 3);
        assert_eq!(
            d.decode_from(&key3, &forged),
            Err(DropReason::Impersonation)
        );
        // The kind in the key must match the body too.
        let state5 = swarm_proto::topics::of(fp, "state", 5);
        assert_eq!(
            d.decode_from(&state5, &forged),
            Err(DropReason::Impersonation)
        );
        assert_eq!(d.dropped().impersonation, 2);
        assert_eq!(d.map(), &before);
        let key5 = swarm_proto::topics::of(fp, "digest", 5);
        assert!(d.decode_from(&key5, &forged).is_ok());
    }

    #[test]
    fn a_late_joiner_catches_up_from_a_snapshot() {
        let mut drones = swarm(2);
        play(&mut drones, 10);
        let (g, t) = (grid(), Arc::new(Policy::default()));
        let mut late = DroneCore::new(cfg(9), g, t);
        late.handle(drones[0].snapshot(1000), 1000)
            .expect("snapshot");
        assert_eq!(late.map().searched_hash(), drones[0].map().searched_hash());
        assert_eq!(late.map(), drones[0].map());
    }

    /// All the weight lies in the east column, far from the spawn: no target is reached within 2 rounds.
    fn far_swarm(n: u16) -> Vec<DroneCore> {
        let w: Vec<f32> = (0..100)
            .map(|i| if i % 10 == 9 { 5.0 } else { 0.0 })
            .collect();
        let g = Arc::new(Grid::new(10, 10, w).expect("grid"));
        let t = Arc::new(Policy::default());
        (0..n)
            .map(|id| DroneCore::new(cfg(id), Arc::clone(&g), Arc::clone(&t)))
            .collect()
    }

    #[test]
    fn a_dead_holders_claim_lapses() {
        let mut drones = far_swarm(2);
        play(&mut drones, 1);
        let holder_target = drones[0].target().expect("target");
        let live_now = |d: &DroneCore, now| {
            let m = d.members();
            d.claims()
                .winner(d.grid.index(holder_target) as u32, |h| m.is_live(h, now))
        };
        assert_eq!(live_now(&drones[1], 0), Some(0));
        drones[1].peer_gone(0, 100);
        assert_eq!(live_now(&drones[1], 0), None);
    }

    #[test]
    fn a_done_drone_waits_for_every_peer_to_hold_its_map_or_fall_silent() {
        let mut drones = swarm(4);
        play(&mut drones, 100);
        assert!(drones.iter().all(DroneCore::is_done));
        let now = 100 * 100;
        // Every message reached every drone: the maps agree and each holds the others' post-done snapshots.
        assert!(drones.iter().all(|d| d.may_stop(now)));
        assert_eq!(drones[0].stop_check(now), Some(StopReason::Synced));
        // Another drone was heard once and then went silent: it holds drone 0 back for the grace.
        let (g, t) = (grid(), Arc::new(Policy::default()));
        let silent = DroneCore::new(cfg(9), g, t);
        drones[0].handle(silent.state(), now).expect("a state");
        let grace = 1000 * STOP_GRACE_LEASES;
        assert!(!drones[0].may_stop(now + grace));
        assert_eq!(
            drones[0].stop_check(now + grace + 1),
            Some(StopReason::Grace)
        );
        // Drone 1's token goes and comes back: only a digest sent since then counts.
        drones[0].peer_gone(1, 101);
        drones[0].peer_alive(1, 101, now + 10).expect("token back");
        assert!(!drones[0].may_stop(now + grace + 1));
        let snap = drones[1].snapshot(now + 20);
        drones[0].handle(snap, now + 20).expect("snapshot");
        assert!(drones[0].may_stop(now + grace + 1));
    }

    proptest! {
        /// Two drones that received the same messages in any order hold the same map and claims.
        #[test]
        fn same_messages_any_order_same_state(seed: u64, rounds in 1u32..25) {
            let mut drones = swarm(3);
            let mut all = Vec::new();
            for r in 0..rounds {
                for d in drones.iter_mut() {
                    all.extend(d.tick(r as u64 * 100).out);
                }
            }
            let (g, t) = (grid(), Arc::new(Policy::default()));
            let mut a = DroneCore::new(cfg(8), Arc::clone(&g), Arc::clone(&t));
            let mut b = DroneCore::new(cfg(9), g, t);
            for m in &all {
                a.handle(m.clone(), 0).expect("valid");
            }
            let mut order = all.clone();
            let mut s = seed | 1;
            for i in (1..order.len()).rev() {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                order.swap(i, (s % (i as u64 + 1)) as usize);
            }
            for m in order {
                // Out of order, an older state is ignored rather than refused.
                b.handle(m, 0).expect("valid");
            }
            prop_assert_eq!(a.map(), b.map());
            prop_assert_eq!(a.claims(), b.claims());
            for cell in 0..100u32 {
                prop_assert_eq!(a.claims().winner(cell, |_| true), b.claims().winner(cell, |_| true));
            }
        }
    }
}

//! The simulator's radio: real `DroneCore`s over an in-memory network whose links follow range.
//!
//! With unlimited range the simulator's drones share knowledge perfectly, and `tests/lockstep.rs` proves
//! that `DroneCore`s over a perfect network fly exactly the simulator's episode. With a range `R` each
//! drone's map and claims must be its own, so [`RadioSwarm`] flies the cores themselves (one
//! implementation of each rule) and hands the [`World`] only their moves: the world keeps the truth
//! (what was searched, found and overlapped), the cores what each drone knows. After every round each
//! message a drone published reaches every drone within `R` cells of it (Euclidean, positions after the
//! round's moves), through the wire format; nothing is relayed by the network, so whatever crosses several
//! hops does so in the CRDT's digests and snapshots. Liveliness is the messages' lease: a drone out of
//! range stops renewing it, and its claims lapse there.
//!
//! An [`Interest`] rule (`eval --interest-radius`, `--tile-cells`) narrows what crosses a link further,
//! as the drones' tiled key expressions do: states and claims reach only the drones that hear their
//! sender under it, while searched deltas, digests and snapshots reach every drone in range.

use std::sync::Arc;

use coordinator_free::action::Action;
use coordinator_free::detection::Detection;
use coordinator_free::drone::{DroneConfig, DroneCore};
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::interest::Interest;
use coordinator_free::policy::Policy;
use coordinator_free::radio::in_range;

use crate::world::{RoundDriver, World};

/// The time one round stands for on the cores' clocks (ms).
pub const TICK_MS: u64 = 100;
/// A peer unheard for this many rounds is no longer live at a drone, and its claims lapse there.
pub const LEASE_ROUNDS: u64 = 10;
/// Every drone publishes a digest of its searched set every this many rounds, as `swarm-node` does.
pub const DIGEST_EVERY: u32 = 5;

/// One published message: its bytes, and whether its kind goes out under a tile (see `interest`).
struct Sent {
    spatial: bool,
    bytes: Vec<u8>,
}

impl Sent {
    fn of(m: &swarm_proto::Envelope) -> Self {
        Sent {
            spatial: swarm_proto::topics::goes_under_tile(&m.body),
            bytes: m.encode(),
        }
    }
}

/// What a mission's drones need to fly as cores.
#[derive(Clone, Copy, Debug)]
pub struct RadioMission {
    /// Drones, ids `0..agents`, all starting on `spawn`.
    pub agents: usize,
    /// The common spawn cell.
    pub spawn: Cell,
    /// The seed of every drone's tie-break generator (the mission fingerprint on a swarm).
    pub seed: u64,
    /// Round cap.
    pub cap_rounds: u32,
    /// Link range in cells (`f64::INFINITY`: unlimited).
    pub range: f64,
    /// Whose states and claims a drone hears (`None`: every drone in range).
    pub interest: Option<Interest>,
    /// The detection model the drones fly under.
    pub detection: Detection,
}

/// The drones of a mission as `DroneCore`s over a range-limited radio; a [`RoundDriver`] for the world.
pub struct RadioSwarm {
    cores: Vec<DroneCore>,
    range: f64,
    interest: Option<Interest>,
    /// The moves the cores made this round, by drone.
    moves: Vec<Option<Action>>,
    /// Drone-rounds in which a searching drone chased a target another searching drone also chased.
    duplicate_chases: u64,
    /// Links up after the previous round, for counting changes.
    links: Vec<bool>,
    link_changes: u64,
}

impl RadioSwarm {
    /// The swarm at its spawn; every drone hears every other there before the first move (the node's
    /// start barrier), as all stand on one cell.
    pub fn new(grid: &Grid, policy: Arc<Policy>, m: &RadioMission) -> Self {
        let grid = Arc::new(grid.clone());
        let mut cores: Vec<DroneCore> = (0..m.agents as u16)
            .map(|id| {
                let cfg = DroneConfig {
                    id,
                    incarnation: 1 + id as u64,
                    mission: m.seed,
                    spawn: m.spawn,
                    // The evaluation decides when an episode ends (from the truth); until then every
                    // drone searches on, as the simulator's drones do, whatever its own map shows.
                    target_found: f64::INFINITY,
                    cap_rounds: m.cap_rounds,
                    lease_ms: LEASE_ROUNDS * TICK_MS,
                    digest_every: DIGEST_EVERY,
                    battery: None,
                    agents: m.agents,
                };
                DroneCore::new(cfg, Arc::clone(&grid), Arc::clone(&policy))
                    .with_detection(m.detection)
            })
            .collect();
        let ready: Vec<Vec<Sent>> = cores
            .iter()
            .map(|d| vec![Sent::of(&d.waiting_state(true))])
            .collect();
        let mut swarm = RadioSwarm {
            moves: vec![None; m.agents],
            range: m.range,
            interest: m.interest,
            duplicate_chases: 0,
            links: Vec::new(),
            link_changes: 0,
            cores: Vec::new(),
        };
        swarm.links = swarm
            .pairs(&cores)
            .map(|(a, b)| swarm.hears(&cores, a, b))
            .collect();
        swarm.broadcast(&mut cores, &ready, 0);
        swarm.cores = cores;
        swarm
    }

    /// Every pair of drones, once.
    fn pairs(&self, cores: &[DroneCore]) -> impl Iterator<Item = (usize, usize)> + use<> {
        let n = cores.len();
        (0..n).flat_map(move |a| (a + 1..n).map(move |b| (a, b)))
    }

    fn hears(&self, cores: &[DroneCore], a: usize, b: usize) -> bool {
        in_range(cores[a].pos(), cores[b].pos(), self.range)
    }

    /// Delivers each drone's messages to every drone in range of it now, through the wire format; under
    /// an interest rule its states and claims only to the drones that hear it.
    fn broadcast(&self, cores: &mut [DroneCore], sent: &[Vec<Sent>], now: u64) {
        let pos: Vec<Cell> = cores.iter().map(DroneCore::pos).collect();
        for (from, msgs) in sent.iter().enumerate() {
            for (to, d) in cores.iter_mut().enumerate() {
                if to == from || !in_range(pos[from], pos[to], self.range) {
                    continue;
                }
                let interested = self.interest.is_none_or(|i| i.hears(pos[to], pos[from]));
                for m in msgs.iter().filter(|m| interested || !m.spatial) {
                    // An honest swarm's messages are all valid; a refusal is counted in the core.
                    let _ = d.handle_bytes(&m.bytes, now);
                }
            }
        }
    }

    /// The cores, for their maps, claims and what they dropped.
    pub fn cores(&self) -> &[DroneCore] {
        &self.cores
    }

    /// Drone-rounds in which a searching drone chased a target another searching drone also chased (the
    /// cost of two drones that cannot hear each other chasing one target).
    pub fn duplicate_chases(&self) -> u64 {
        self.duplicate_chases
    }

    /// Links raised or cut since the start.
    pub fn link_changes(&self) -> u64 {
        self.link_changes
    }

    /// Counts the drones whose target another searching drone also holds this round.
    fn count_duplicates(&mut self, targets: &[Option<Cell>]) {
        for (i, t) in targets.iter().enumerate() {
            if let Some(t) = t
                && targets
                    .iter()
                    .enumerate()
                    .any(|(j, u)| j != i && u.as_ref() == Some(t))
            {
                self.duplicate_chases += 1;
            }
        }
    }

    /// Counts links that came up or went down with this round's moves.
    fn count_link_changes(&mut self) {
        let now: Vec<bool> = self
            .pairs(&self.cores)
            .map(|(a, b)| self.hears(&self.cores, a, b))
            .collect();
        let changed = now.iter().zip(&self.links).filter(|(a, b)| a != b).count();
        self.link_changes += changed as u64;
        self.links = now;
    }
}

impl RoundDriver for RadioSwarm {
    /// Every core plays its round from its own knowledge; then its messages go out over the links.
    fn begin(&mut self, world: &World) {
        let now = (world.round as u64 + 1) * TICK_MS;
        let mut sent = Vec::with_capacity(self.cores.len());
        let mut targets = Vec::with_capacity(self.cores.len());
        for (id, d) in self.cores.iter_mut().enumerate() {
            let t = d.tick(now);
            self.moves[id] = t.action;
            targets.push(t.target);
            sent.push(t.out.iter().map(Sent::of).collect::<Vec<_>>());
        }
        self.count_duplicates(&targets);
        let mut cores = std::mem::take(&mut self.cores);
        self.broadcast(&mut cores, &sent, now);
        self.cores = cores;
        self.count_link_changes();
    }

    /// The move core `id` made; the world plays it (with no battery of its own to override it).
    fn propose(&mut self, _world: &World, id: usize) -> Option<Action> {
        self.moves[id]
    }
}

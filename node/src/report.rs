//! The JSON reports: one per drone (`run --report`) and the swarm summary (`launch --report`).

use coordinator_free::drone::Dropped;
use serde::{Deserialize, Serialize};

/// Dropped-input counters as they appear in a report: the core's, by reason, plus the node's own.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropCounts {
    /// Drops the core counted (undecodable, version, mission, off_grid, unknown_poi, conflict, stale).
    #[serde(flatten)]
    pub core: Dropped,
    /// Messages dropped because the local queue was full.
    pub overflow: u64,
}

impl DropCounts {
    /// From the core's counters plus the node's own.
    pub fn new(core: Dropped, overflow: u64) -> Self {
        DropCounts { core, overflow }
    }

    /// Total dropped.
    pub fn total(&self) -> u64 {
        self.core.total() + self.overflow
    }

    /// Adds another drone's counters.
    pub fn add(&mut self, o: &DropCounts) {
        self.core.add(&o.core);
        self.overflow += o.overflow;
    }
}

/// What one drone reports when it stops.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DroneReport {
    /// Drone id.
    pub id: u16,
    /// Incarnation.
    pub incarnation: u64,
    /// Mission fingerprint, hex.
    pub mission: String,
    /// Its merged map reached the target.
    pub success: bool,
    /// Found share of its merged map at the end.
    pub found: f64,
    /// Rounds played.
    pub rounds: u32,
    /// Its own round count when its merged map first showed the target (a restarted drone counts from
    /// its own start, a hung one skips the rounds it slept: the swarm figure uses the ticks below).
    pub rounds_to_target: Option<u32>,
    /// Its first mission tick on the swarm's clock: Unix ms / --tick-ms (drones tick in phase with it).
    #[serde(default)]
    pub first_tick: Option<u64>,
    /// The tick, on the same clock, at which its merged map first showed the target.
    #[serde(default)]
    pub reached_tick: Option<u64>,
    /// Moves made.
    pub moves: u32,
    /// Searched cells in its merged map.
    pub searched_cells: u32,
    /// Hash of its merged searched set.
    pub searched_hash: String,
    /// Hash of its whole merged map (searched set and every drone's counters).
    pub map_hash: String,
    /// Landings per drone in its merged map: (drone, sum of that drone's visit counters).
    pub landings: Vec<(u16, u32)>,
    /// Messages published.
    pub messages_sent: u64,
    /// Payload bytes published.
    pub bytes_sent: u64,
    /// Messages received.
    pub messages_received: u64,
    /// Payload bytes received.
    pub bytes_received: u64,
    /// Dropped inputs.
    pub dropped: DropCounts,
    /// It joined a mission already under way (and queried the others' snapshots).
    pub late_join: bool,
    /// Snapshot replies it received as a late joiner.
    pub snapshot_replies: u32,
    /// Times it found itself presumed dead (hung past the lease) and rejoined.
    #[serde(default)]
    pub rejoins: u32,
    /// Received messages dropped by injected chaos (loss, partition).
    #[serde(default)]
    pub chaos_dropped: u64,
    /// After an injected partition healed: ms until a digest or snapshot of every peer of the other side
    /// merged here.
    #[serde(default)]
    pub repair_ms: Option<u64>,
    /// Its final merged searched set, as the digest bitset in hex.
    #[serde(default)]
    pub searched_bits: String,
    /// Distinct peers seen.
    pub peers_seen: usize,
    /// Peers live when it stopped.
    pub peers_live_at_end: usize,
    /// Why it left: `synced` (every peer holds its map), `grace` (some peer only silent for 5 leases: its
    /// map unconfirmed), `cap` (done for the longest wait without either), `deadline` (--max-seconds);
    /// empty in older reports (whose `synced` also covered `grace`).
    #[serde(default)]
    pub stopped_by: String,
    /// Milliseconds spent waiting for the expected peers.
    pub wait_ms: u64,
    /// Milliseconds from the first tick to the end.
    pub mission_ms: u64,
    /// CPU time (user + system) of the whole process, ms, when the platform tells.
    pub cpu_ms: Option<u64>,
    /// Its searched deltas: (seq, wall-clock microseconds when published).
    pub sent_at: Vec<(u32, u64)>,
    /// Deltas merged from others: (sender, seq, wall-clock microseconds when merged).
    pub merged_at: Vec<(u16, u32, u64)>,
}

/// What `launch` prints and writes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Every drone reported and every merged map reached the target.
    pub success: bool,
    /// Lowest found share over the drones' merged maps at the end.
    pub found: f64,
    /// Mission rounds from the common start (the earliest first tick of any drone, on the shared wall
    /// clock) until the first drone's merged map showed the target. Restarts and hangs cannot lower it.
    /// Reports without tick numbers: the fastest own count among drones that ran the whole mission.
    pub rounds_to_target: Option<u32>,
    /// Same, until the last reporting drone's merged map showed the target.
    pub rounds_to_target_max: Option<u32>,
    /// Drones started.
    pub agents: usize,
    /// Drones that exited cleanly with a report.
    pub alive_at_end: usize,
    /// Every drone's final merged map (searched set and counters) was identical.
    pub maps_identical: bool,
    /// Every drone's final searched set was identical.
    pub searched_identical: bool,
    /// Messages published, all drones.
    pub messages: u64,
    /// Payload bytes published, all drones.
    pub bytes: u64,
    /// Payload bytes per drone per round.
    pub bytes_per_drone_per_tick: f64,
    /// Moves per drone, by id.
    pub moves: Vec<u32>,
    /// Dropped inputs, all drones.
    pub dropped: DropCounts,
    /// Propagation latency (published at one drone -> merged at every other), ms: p50.
    pub latency_p50_ms: Option<f64>,
    /// Same, p99.
    pub latency_p99_ms: Option<f64>,
    /// Mean CPU per drone, as a share of one core over the mission.
    pub cpu_per_drone: Option<f64>,
    /// Wall-clock seconds from start to the last exit.
    pub wall_s: f64,
    /// Faults injected by `launch --chaos` and what they cost (absent fields: no chaos).
    #[serde(flatten, default)]
    pub chaos: crate::chaos::ChaosSummary,
    /// The per-drone reports.
    pub drones: Vec<DroneReport>,
}

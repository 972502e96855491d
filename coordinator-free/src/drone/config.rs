//! What every drone of a mission shares, and the fingerprint that keeps missions apart.

use crate::battery::BatteryConfig;
use crate::grid::{Cell, Grid};
use swarm_proto::DroneId;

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
    /// Drones the mission has (ids `0..agents`). A message naming any other id is dropped, so made-up
    /// ids cannot make the merged map allocate counters without bound.
    pub agents: usize,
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

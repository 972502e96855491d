//! The decentralised planner of the default policy: which target each drone claims this round.
//!
//! Every drone runs this from its own merged map and the positions and claims it hears, in id order, so
//! wherever two drones' views agree they compute the same targets without any coordinator
//! (`trainer/tests/lockstep.rs` proves the simulator and the drones agree).

pub mod bundle;

pub use bundle::{BundleRule, Claimant, claim_bundles};

/// The default policy's bundles: a target and two more cells, each a step from the last. Measured best
/// of the lengths 1-40 and steps 1-3 tried on the held-out maps (docs/benchmarks.md, "Planner").
pub const DEFAULT_RULE: BundleRule = BundleRule {
    length: 3,
    reach: 1,
};

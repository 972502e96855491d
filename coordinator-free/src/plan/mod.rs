//! The decentralised planner of the default policy: which target each drone claims this round.
//!
//! Every drone runs this from its own merged map and the positions and claims it hears, so
//! wherever two drones' views agree they compute the same targets without any coordinator
//! (`trainer/tests/lockstep.rs` proves the simulator and the drones agree).

mod best_first;
pub mod bundle;
pub mod lookahead;

pub use bundle::{BundleRule, ClaimOrder, Claimant, claim_bundles};

/// The default policy's planner: a target and one more cell a step from it, claimed best score first
/// over every drone heard. Measured best of the lengths 1-20, steps 1-2 and both orders tried on the
/// held-out maps (docs/benchmarks.md, "The decentralised planner").
pub const DEFAULT_RULE: BundleRule = BundleRule {
    length: 2,
    reach: 1,
    order: ClaimOrder::BestFirst,
};

/// Moves of look-ahead the default policy's guidance steers by ([`lookahead::steer`]): 4 measured best
/// of 2, 4, 8 and 12 on the held-out maps (docs/benchmarks.md, "The decentralised planner (session 8)").
pub const LOOKAHEAD: usize = 4;

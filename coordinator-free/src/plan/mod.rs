//! The decentralised planner of the default policy: which target each drone claims this round.
//!
//! Every drone runs this from its own merged map and the positions and claims it hears, so
//! wherever two drones' views agree they compute the same targets without any coordinator
//! (`trainer/tests/lockstep.rs` proves the simulator and the drones agree).

mod best_first;
pub mod bundle;
pub mod lookahead;
pub mod reach;
mod sequence;
#[cfg(test)]
mod test_scene;

pub use bundle::{BundleRule, ClaimOrder, Claimant, claim_bundles};

/// The default policy's planner: a sequence of three targets per drone, built best first over every
/// drone heard (`plan/sequence.rs`); each drone claims the first of its own. Three measured within 1%
/// of 4-32 on the 22 held-out and generated maps at a fraction of their cost (docs/benchmarks.md, "The
/// decentralised planner (session 9, issue 19)"). `reach` is unused by the sequenced order.
pub const DEFAULT_RULE: BundleRule = BundleRule {
    length: 3,
    reach: 1,
    order: ClaimOrder::Sequenced,
};

/// Moves of look-ahead the default policy's guidance steers by ([`lookahead::steer`]): 4 measured best
/// of 2, 4, 8 and 12 on the held-out maps (docs/benchmarks.md, "The decentralised planner (session 8)").
pub const LOOKAHEAD: usize = 4;

//! The learned policy: each drone observes locally and takes the best move of the shared Q-table.

use coordinator_free::action::Action;
use coordinator_free::policy::{Lookup, Policy};
use coordinator_free::round;

use super::Planner;
use crate::SimRng;
use crate::world::World;

/// Greedy over a trained Q-table, guided by the nearest active POI (seed mode).
pub struct Learned<'q> {
    policy: &'q Policy,
    decisions: u64,
    unseen: u64,
}

impl<'q> Learned<'q> {
    /// A planner over `policy`.
    pub fn new(policy: &'q Policy) -> Self {
        Learned {
            policy,
            decisions: 0,
            unseen: 0,
        }
    }
}

impl Planner for Learned<'_> {
    fn name(&self) -> &'static str {
        "learned"
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        let d = &world.drones[id];
        let others = world.others(id);
        let (action, lookup) = round::propose(
            self.policy,
            world.grid,
            &world.values,
            |i| world.visits[i] > 0,
            d.pos,
            world.guide(id),
            others,
            rng,
        );
        self.decisions += 1;
        if lookup == Lookup::Unseen {
            // Never seen in training, even without the neighbours: every move ties, the choice is random.
            self.unseen += 1;
        }
        action
    }

    fn lookup_counts(&self) -> Option<(u64, u64)> {
        Some((self.unseen, self.decisions))
    }
}

//! The learned policy: each drone observes locally and takes the best move of the shared Q-table.

use coordinator_free::action::Action;
use coordinator_free::policy::best_action;
use coordinator_free::qtable::QTable;

use super::Planner;
use crate::SimRng;
use crate::world::World;

/// Greedy over a trained Q-table, guided by the nearest active POI (seed mode).
pub struct Learned<'q> {
    table: &'q QTable,
}

impl<'q> Learned<'q> {
    /// A planner over `table`.
    pub fn new(table: &'q QTable) -> Self {
        Learned { table }
    }
}

impl Planner for Learned<'_> {
    fn name(&self) -> &'static str {
        "learned"
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        best_action(
            &self.table.get(world.observe(id).key()),
            world.mask(id),
            rng,
        )
    }
}

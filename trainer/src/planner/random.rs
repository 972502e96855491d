//! A random walk: the floor every other planner should beat.

use coordinator_free::action::Action;
use rand::Rng;

use super::Planner;
use crate::SimRng;
use crate::world::World;

/// Each drone takes a uniformly random valid move.
pub struct RandomWalk;

/// A uniformly random move allowed by `mask`, or `None` when none is.
pub(crate) fn random_valid(mask: u8, rng: &mut SimRng) -> Option<Action> {
    let n = mask.count_ones();
    if n == 0 {
        return None;
    }
    let mut k = rng.random_range(0..n);
    (0..8u8).find(|&a| {
        if mask & (1 << a) == 0 {
            return false;
        }
        if k == 0 {
            return true;
        }
        k -= 1;
        false
    })
}

impl Planner for RandomWalk {
    fn name(&self) -> &'static str {
        "random"
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        random_valid(world.mask(id), rng)
    }
}

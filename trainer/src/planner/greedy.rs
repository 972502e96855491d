//! Greedy: each drone alone takes its best unsearched neighbour, else heads for the nearest unsearched
//! positive cell. No coordination, so drones that meet tend to cluster.

use coordinator_free::action::{Action, step};
use rand::Rng;

use super::{Planner, nearest_where, step_toward, toward_nearest_unvisited};
use crate::SimRng;
use crate::world::World;

/// The greedy baseline.
pub struct Greedy;

impl Planner for Greedy {
    fn name(&self) -> &'static str {
        "greedy"
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        let grid = world.grid;
        {
            let pos = world.drones[id].pos;
            let mask = world.mask(id);
            // Best unsearched positive neighbour; ties broken at random.
            let mut best: Option<(f32, Action)> = None;
            let mut ties = 0;
            for a in (0..8u8).filter(|a| mask & (1 << a) != 0) {
                let c = step(pos, a);
                let i = grid.index(c);
                if world.visits[i] > 0 || grid.weights()[i] <= 0.0 {
                    continue;
                }
                let w = grid.weights()[i];
                match best {
                    Some((bw, _)) if w < bw => {}
                    Some((bw, _)) if w == bw => {
                        ties += 1;
                        if rng.random_range(0..ties) == 0 {
                            best = Some((w, a));
                        }
                    }
                    _ => {
                        best = Some((w, a));
                        ties = 1;
                    }
                }
            }
            match best {
                Some((_, a)) => Some(a),
                None => match nearest_where(world, pos, |c| {
                    !world.is_visited(c) && grid.weight(c) > 0.0
                }) {
                    Some(t) => step_toward(world, pos, t),
                    None => toward_nearest_unvisited(world, id, rng),
                },
            }
        }
    }
}

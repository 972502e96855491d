//! Claim-greedy: a centralised reference planner with global knowledge.
//!
//! Each round, in id order, every drone takes as its target the unsearched cell with the best
//! weight / (distance + 1)^1.5 that no other drone has taken this round, and steps toward it.

use coordinator_free::action::Action;
use coordinator_free::grid::Cell;
use coordinator_free::guidance::TargetScorer;

use super::{Planner, step_toward, toward_nearest_unvisited};
use crate::SimRng;
use crate::world::World;

/// The claim-greedy reference.
#[derive(Default)]
pub struct ClaimGreedy {
    /// Unsearched cells with positive weight (the only ones worth targeting by score).
    candidates: Vec<u32>,
    scorer: Option<TargetScorer>,
    taken: Vec<Cell>,
}

impl Planner for ClaimGreedy {
    fn name(&self) -> &'static str {
        "claim-greedy"
    }

    fn reset(&mut self, world: &World, _rng: &mut SimRng) {
        let grid = world.grid;
        self.candidates = (0..grid.len() as u32)
            .filter(|&i| grid.weights()[i as usize] > 0.0)
            .collect();
        self.scorer = Some(TargetScorer::new(grid));
    }

    fn begin_round(&mut self, world: &World) {
        self.taken.clear();
        // Drop searched cells once per round so later scans stay short.
        // Below P = 1 a searched cell stays a candidate, scored by its remaining probability.
        if world.detection.is_certain() {
            self.candidates.retain(|&i| world.visits[i as usize] == 0);
        }
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        let pos = world.drones[id].pos;
        let (grid, cands, taken) = (world.grid, &self.candidates, &self.taken);
        let target = self.scorer.as_ref().and_then(|s| {
            if world.detection.is_certain() {
                s.best(grid, cands, pos, taken)
            } else {
                s.best_remaining(grid, world.remaining(), cands, pos, taken)
            }
        });
        match target {
            Some(t) => {
                self.taken.push(t);
                step_toward(world, pos, t)
            }
            None => toward_nearest_unvisited(world, id, rng),
        }
    }
}

//! Claim-greedy: a centralised reference planner with global knowledge.
//!
//! Each round, in id order, every drone takes as its target the unsearched cell with the best
//! weight / (distance + 1)^1.5 that no other drone has taken this round, and steps toward it.

use coordinator_free::action::Action;
use coordinator_free::grid::Cell;

use super::{Planner, step_toward, toward_nearest_unvisited};
use crate::SimRng;
use crate::world::World;

/// The claim-greedy reference.
#[derive(Default)]
pub struct ClaimGreedy {
    /// Cells with positive weight (the only ones worth targeting by score).
    positive: Vec<usize>,
    /// `(d + 1)^-1.5` for every Chebyshev distance d on the grid.
    falloff: Vec<f32>,
    taken: Vec<usize>,
}

impl ClaimGreedy {
    /// Best-scoring unsearched positive cell not in `taken`, from `pos`.
    fn best_target(&self, world: &World, pos: Cell) -> Option<Cell> {
        let grid = world.grid;
        let mut best: Option<(f32, usize)> = None;
        for &i in &self.positive {
            if world.visits[i] > 0 || self.taken.contains(&i) {
                continue;
            }
            let d = grid.cell(i).chebyshev(pos) as usize;
            let score = grid.weights()[i] * self.falloff[d];
            if best.is_none_or(|(bs, _)| score > bs) {
                best = Some((score, i));
            }
        }
        best.map(|(_, i)| grid.cell(i))
    }
}

impl Planner for ClaimGreedy {
    fn name(&self) -> &'static str {
        "claim-greedy"
    }

    fn reset(&mut self, world: &World, _rng: &mut SimRng) {
        let grid = world.grid;
        self.positive = (0..grid.len())
            .filter(|&i| grid.weights()[i] > 0.0)
            .collect();
        let span = grid.width().max(grid.height());
        self.falloff = (0..=span).map(|d| (d as f32 + 1.0).powf(-1.5)).collect();
    }

    fn begin_round(&mut self, world: &World) {
        self.taken.clear();
        // Drop searched cells once per round so later scans stay short.
        self.positive.retain(|&i| world.visits[i] == 0);
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        let pos = world.drones[id].pos;
        match self.best_target(world, pos) {
            Some(t) => {
                self.taken.push(world.grid.index(t));
                step_toward(world, pos, t)
            }
            None => toward_nearest_unvisited(world, id, rng),
        }
    }
}

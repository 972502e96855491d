//! A simulated survivor (docs/model.md "Detection"): placed on a cell drawn from the heatmap, detected by
//! each pass over that cell with probability P.
//!
//! It draws from its own generator, seeded from the episode, so adding it changes no draw the drones or
//! the spawns make: a P = 1 episode flies exactly as it did before there was a survivor.

use coordinator_free::detection::Detection;
use coordinator_free::grid::Grid;
use rand::{Rng, SeedableRng};

use crate::SimRng;
use crate::world::World;

/// The survivor of one episode and whether (and when) a drone detected them.
#[derive(Clone, Debug)]
pub struct Survivor {
    /// Index of the survivor's cell.
    pub cell: usize,
    detection: Detection,
    rng: SimRng,
    /// Passes over the cell already rolled for.
    passes_seen: u32,
    /// The round after which the survivor was detected (0 = at the spawn).
    pub found_at: Option<u32>,
}

impl Survivor {
    /// The survivor of episode `e` under base seed `seed`: a cell drawn with probability proportional to
    /// its weight.
    pub fn draw(grid: &Grid, detection: Detection, seed: u64, e: u32) -> Self {
        let base = seed ^ (e as u64 + 1).wrapping_mul(0xA24B_AED4_963E_E407);
        let mut rng = SimRng::seed_from_u64(base ^ 0x5851_F42D_4C95_7F2D);
        let mut left = rng.random::<f64>() * grid.total_weight();
        let weights = grid.weights();
        let last_positive = weights.iter().rposition(|&w| w > 0.0).unwrap_or(0);
        let cell = weights
            .iter()
            .position(|&w| {
                left -= w as f64;
                w > 0.0 && left < 0.0
            })
            .unwrap_or(last_positive);
        Survivor {
            cell,
            detection,
            rng,
            passes_seen: 0,
            found_at: None,
        }
    }

    /// Rolls detection for every pass over the survivor's cell since the last call.
    pub fn observe(&mut self, world: &World) {
        let passes = world.visits[self.cell];
        while self.passes_seen < passes {
            self.passes_seen += 1;
            let hit = self.rng.random::<f32>() < self.detection.pod();
            if hit && self.found_at.is_none() {
                self.found_at = Some(world.round);
            }
        }
    }

    /// Whether a drone has detected the survivor.
    pub fn is_found(&self) -> bool {
        self.found_at.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Rules;
    use coordinator_free::grid::Cell;

    #[test]
    fn the_survivor_lies_where_the_heatmap_puts_weight() {
        let g = Grid::new(4, 1, vec![0.0, 3.0, 0.0, 1.0]).unwrap();
        let mut counts = [0u32; 4];
        for e in 0..400 {
            counts[Survivor::draw(&g, Detection::CERTAIN, 1, e).cell] += 1;
        }
        assert_eq!(counts[0] + counts[2], 0, "never on a cell of no weight");
        // Three times as likely on the cell of weight 3.
        assert!((250..350).contains(&counts[1]), "{counts:?}");
    }

    #[test]
    fn each_pass_detects_with_the_pod() {
        let g = Grid::new(2, 1, vec![1.0, 0.0]).unwrap();
        let spawn = [Cell::new(1, 0)];
        // Certain detection: the first pass finds them.
        let mut w = World::new(&g, &spawn, &[], None, Rules::default());
        let mut s = Survivor::draw(&g, Detection::CERTAIN, 3, 0);
        assert_eq!(s.cell, 0);
        s.observe(&w);
        assert!(!s.is_found());
        w.move_drone(0, 2);
        w.round = 1;
        s.observe(&w);
        assert_eq!(s.found_at, Some(1));
        // POD 0.3: about 30% of first passes find them.
        let pod = Detection::new(0.3).unwrap();
        let found = (0..1000)
            .filter(|&e| {
                let mut w = World::with_detection(&g, &spawn, &[], None, Rules::default(), pod);
                let mut s = Survivor::draw(&g, pod, 3, e);
                w.move_drone(0, 2);
                s.observe(&w);
                s.is_found()
            })
            .count();
        assert!((240..360).contains(&found), "{found}");
    }
}

//! A simulated survivor (docs/model.md "Detection"): placed on a cell drawn from the heatmap, detected by
//! each pass over that cell with probability P.
//!
//! One draw serves the trainer's evaluation (episode `e` of a base seed) and `swarm-lab launch` (episode 0
//! of the mission seed), so a launched mission's survivor is the one eval would place. It draws from its
//! own generator, so adding it changes no draw the drones or the spawns make.

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::detection::Detection;
use crate::grid::Grid;

/// The survivor of one episode and whether (and when) a pass detected them.
#[derive(Clone, Debug)]
pub struct Survivor {
    /// Index of the survivor's cell.
    pub cell: usize,
    detection: Detection,
    rng: Xoshiro256PlusPlus,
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
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(base ^ 0x5851_F42D_4C95_7F2D);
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

    /// The cell has had `passes` passes in all by the end of round `round`: rolls detection for each
    /// pass since the last call (one draw per pass, in order, so the k-th pass always gets the k-th draw).
    pub fn observe_passes(&mut self, passes: u32, round: u32) {
        while self.passes_seen < passes {
            self.passes_seen += 1;
            let hit = self.rng.random::<f32>() < self.detection.pod();
            if hit && self.found_at.is_none() {
                self.found_at = Some(round);
            }
        }
    }

    /// Whether a pass has detected the survivor.
    pub fn is_found(&self) -> bool {
        self.found_at.is_some()
    }

    /// The round of the first detecting pass among passes at `rounds` (any order; several passes may
    /// share a round), rolled as [`Survivor::observe_passes`] would have as they happened.
    pub fn found_round(mut self, rounds: &[u32]) -> Option<u32> {
        let mut sorted = rounds.to_vec();
        sorted.sort_unstable();
        for (k, &r) in sorted.iter().enumerate() {
            self.observe_passes(k as u32 + 1, r);
        }
        self.found_at
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn passes_roll_in_order_whatever_way_they_are_told() {
        let g = Grid::new(2, 1, vec![1.0, 1.0]).unwrap();
        let pod = Detection::new(0.3).unwrap();
        let (mut found, mut later) = (0, 0);
        for e in 0..500 {
            let s = Survivor::draw(&g, pod, 7, e);
            // Passes after rounds 2, 5 and 5 again, then 9, told one round at a time.
            let mut step = s.clone();
            for (passes, round) in [(0, 1), (1, 2), (3, 5), (4, 9)] {
                step.observe_passes(passes, round);
            }
            let whole = s.found_round(&[9, 5, 2, 5]);
            assert_eq!(step.found_at, whole, "episode {e}");
            found += u32::from(whole.is_some());
            later += u32::from(whole.is_some_and(|r| r > 2));
        }
        // Four passes at POD 0.3 find 1 - 0.7^4 = 76% of survivors; a later pass finds some.
        assert!((330..430).contains(&found), "{found}");
        assert!(later > 0);
        // At P = 1 the first pass finds them.
        let s = Survivor::draw(&g, Detection::CERTAIN, 7, 0);
        assert_eq!(s.found_round(&[4, 3]), Some(3));
        let s = Survivor::draw(&g, Detection::CERTAIN, 7, 0);
        assert_eq!(s.found_round(&[]), None);
    }
}

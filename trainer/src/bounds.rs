//! Lower bounds on rounds to the target (docs/model.md, "Metrics"): the oracle and reach bounds.

use coordinator_free::grid::{Cell, Grid};

/// Fewest cells whose weights sum to at least `target` of the total (k80 for target 0.8).
pub fn cells_to_target(grid: &Grid, target: f64) -> usize {
    let mut w: Vec<f32> = grid.weights().to_vec();
    w.sort_unstable_by(|a, b| b.total_cmp(a));
    let need = target * grid.total_weight();
    let mut sum = 0.0f64;
    for (k, &v) in w.iter().enumerate() {
        sum += v as f64;
        if sum >= need - 1e-9 * grid.total_weight() {
            return k + 1;
        }
    }
    w.len()
}

/// Oracle bound: `ceil(k / n)` rounds; no swarm of `n` drones, one new cell per move each, does better.
pub fn oracle_rounds(grid: &Grid, target: f64, n: usize) -> u32 {
    cells_to_target(grid, target).div_ceil(n.max(1)) as u32
}

/// Reach bound for drones starting at `spawns`: the smallest r such that the heaviest `n*r + s` cells
/// within Chebyshev distance r of some spawn hold the target share, where `s` is the number of distinct
/// spawn cells (each already searched at round 0).
///
/// By round r each drone has searched at most r new cells, all within distance r of its spawn.
pub fn reach_rounds(grid: &Grid, target: f64, spawns: &[Cell]) -> u32 {
    let mut distinct: Vec<Cell> = spawns.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    let n = spawns.len();
    let need = target * grid.total_weight() - 1e-9 * grid.total_weight();
    // Past both the grid's span and len/n rounds the bound always holds.
    let max_r = grid
        .width()
        .max(grid.height())
        .max(grid.len().div_ceil(n.max(1))) as u32;
    let holds = |r: u32| -> bool {
        let mut within: Vec<f32> = (0..grid.len())
            .filter(|&i| {
                let c = grid.cell(i);
                distinct.iter().any(|s| s.chebyshev(c) as u32 <= r)
            })
            .map(|i| grid.weights()[i])
            .collect();
        let take = (n * r as usize + distinct.len()).min(within.len());
        if take < within.len() {
            within.select_nth_unstable_by(take, |a, b| b.total_cmp(a));
        }
        within[..take].iter().map(|&v| v as f64).sum::<f64>() >= need
    };
    // The predicate is monotone in r, so binary search.
    let (mut lo, mut hi) = (0u32, max_r);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if holds(mid) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oracle_counts_heaviest_cells() {
        // Weights 5, 3, 1, 1: 80% of 10 = 8 needs the 5 and the 3.
        let g = Grid::new(4, 1, vec![1.0, 5.0, 1.0, 3.0]).unwrap();
        assert_eq!(cells_to_target(&g, 0.8), 2);
        assert_eq!(oracle_rounds(&g, 0.8, 1), 2);
        assert_eq!(oracle_rounds(&g, 0.8, 4), 1);
        assert_eq!(cells_to_target(&g, 1.0), 4);
    }

    #[test]
    fn reach_bound_accounts_for_travel() {
        // All mass at the far east end of a 10x1 corridor; spawn at the west end.
        let mut w = vec![0.0; 10];
        w[9] = 1.0;
        let g = Grid::new(10, 1, w).unwrap();
        assert_eq!(oracle_rounds(&g, 0.8, 1), 1);
        assert_eq!(reach_rounds(&g, 0.8, &[Cell::new(0, 0)]), 9);
        // Two drones spawned together do not get there faster.
        assert_eq!(reach_rounds(&g, 0.8, &[Cell::new(0, 0); 2]), 9);
        // Spawned on the mass: 0 rounds.
        assert_eq!(reach_rounds(&g, 0.8, &[Cell::new(9, 0)]), 0);
    }

    #[test]
    fn reach_bound_is_at_least_the_oracle_for_spread_mass() {
        let g = Grid::new(5, 5, vec![1.0; 25]).unwrap();
        let spawn = [Cell::new(2, 2); 2];
        // 80% of 25 cells = 20 cells. Everything is within reach from r = 2, but by round r two drones
        // have searched at most 2r + 1 cells: 2r + 1 >= 20 needs r = 10.
        assert_eq!(reach_rounds(&g, 0.8, &spawn), 10);
        assert!(reach_rounds(&g, 0.8, &spawn) >= oracle_rounds(&g, 0.8, 2));
    }

    #[test]
    fn seed_default_matches_model() {
        let g = swarm_assets::heatmap(&coordinator_free::heatmap::GridSpec {
            round: true,
            ..Default::default()
        })
        .unwrap();
        assert_eq!(g.total_weight(), 691.0);
        assert_eq!(cells_to_target(&g, 0.8), 181);
        assert_eq!(oracle_rounds(&g, 0.8, 4), 46);
    }
}

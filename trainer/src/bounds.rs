//! Lower bounds on rounds to the target (docs/model.md, "Metrics"): the oracle, reach and timed reach
//! bounds.

use std::collections::BinaryHeap;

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
    first_round_holding(0, max_r, holds)
}

/// The smallest r in `lo..=hi` for which `holds(r)`, by binary search: `holds` must be monotone in r
/// and true at `hi`.
fn first_round_holding(mut lo: u32, mut hi: u32, holds: impl Fn(u32) -> bool) -> u32 {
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

/// Timed reach bound: the smallest r such that the spawn cells plus the heaviest cells a schedule of
/// `n` drones x r rounds can land on hold the target share, where the drone landing in round t takes
/// one cell within Chebyshev distance t of the nearest spawn. Never below [`reach_rounds`].
///
/// Validity: a move changes each coordinate by at most one, so in round t >= 1 a drone lands on one
/// cell (or stays) within distance t of its spawn, hence of the nearest spawn. Charging every newly
/// searched cell to the (drone, round) of its first landing maps the cells found by round r,
/// injectively, into n slots per round t <= r, each holding a cell at nearest-spawn distance <= t.
/// Such a set weighs at most the best schedule below, so a swarm that reaches the target by round r
/// makes `holds(r)` true (with one spawn cell this is exact up to paths; with several it relaxes
/// "own spawn" to "nearest spawn"). The schedule is exact: for t = 1..r, add the cells at distance t
/// to a pool and take its n heaviest. Exchange: an optimum's round-1 cells can be swapped for the n
/// heaviest at distance 1 (a displaced cell fits any later slot the swapped-in one held), and then
/// rounds 2..r are the same problem on what is left. `holds` is monotone in r (more slots, each
/// accepting a superset), so binary search from the reach bound, which it never undercuts: the
/// schedule's cells plus the spawns are `n r + s` cells within distance r.
pub fn timed_reach_rounds(grid: &Grid, target: f64, spawns: &[Cell]) -> u32 {
    let mut distinct: Vec<Cell> = spawns.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    let n = spawns.len().max(1);
    let need = target * grid.total_weight() - 1e-9 * grid.total_weight();
    let span = grid.width().max(grid.height());
    // Positive non-spawn weights by nearest-spawn distance; spawn cells are searched at round 0.
    let mut by_distance: Vec<Vec<u32>> = vec![Vec::new(); span + 1];
    let mut at_spawn = 0.0f64;
    for (i, &w) in grid.weights().iter().enumerate() {
        let c = grid.cell(i);
        let d = distinct.iter().map(|s| s.chebyshev(c)).min().unwrap_or(0) as usize;
        if d == 0 {
            at_spawn += w as f64;
        } else if w > 0.0 {
            // Weights are finite and >= 0, whose IEEE bit patterns order as the values do.
            by_distance[d].push(w.to_bits());
        }
    }
    let holds = |r: u32| -> bool {
        let mut pool = BinaryHeap::new();
        let mut sum = at_spawn;
        for t in 1..=r as usize {
            if let Some(cells) = by_distance.get(t) {
                pool.extend(cells.iter().copied());
            }
            for _ in 0..n {
                match pool.pop() {
                    Some(bits) => sum += f32::from_bits(bits) as f64,
                    None => break,
                }
            }
            if sum >= need {
                return true;
            }
        }
        sum >= need
    };
    // Every cell is within `span` of a spawn and n drones land on every one within len/n more rounds.
    first_round_holding(
        reach_rounds(grid, target, spawns),
        (span + grid.len().div_ceil(n)) as u32,
        holds,
    )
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

    /// The true fewest rounds to `target` by breadth-first search over every joint move sequence
    /// (eight moves or stay per drone per round), on states (positions, searched positive cells).
    fn exhaustive_rounds(grid: &Grid, target: f64, spawns: &[Cell]) -> u32 {
        use std::collections::HashSet;
        let need = target * grid.total_weight() - 1e-9 * grid.total_weight();
        let mut bit = vec![None; grid.len()];
        let mut weights = Vec::new();
        for (i, &w) in grid.weights().iter().enumerate() {
            if w > 0.0 {
                bit[i] = Some(weights.len());
                weights.push(w as f64);
            }
        }
        let found = |mask: u32| -> f64 {
            (0..weights.len())
                .filter(|b| mask >> b & 1 == 1)
                .map(|b| weights[b])
                .sum()
        };
        let land = |mask: u32, c: Cell| bit[grid.index(c)].map_or(mask, |b| mask | 1 << b);
        let start_mask = spawns.iter().fold(0, |m, &s| land(m, s));
        let mut level: HashSet<(Vec<Cell>, u32)> = HashSet::from([(spawns.to_vec(), start_mask)]);
        for round in 0.. {
            if level.iter().any(|(_, m)| found(*m) >= need) {
                return round;
            }
            let mut next = HashSet::new();
            for (pos, mask) in &level {
                // Every joint move: drone by drone, each staying or taking one of its on-grid steps.
                let mut partial = vec![(Vec::new(), *mask)];
                for &p in pos {
                    let steps: Vec<Cell> = std::iter::once(p)
                        .chain((0..8).map(|a| coordinator_free::action::step(p, a)))
                        .filter(|&c| grid.contains(c))
                        .collect();
                    partial = partial
                        .iter()
                        .flat_map(|(ps, m)| {
                            steps.iter().map(move |&c| {
                                let mut ps = ps.clone();
                                ps.push(c);
                                (ps, land(*m, c))
                            })
                        })
                        .collect();
                }
                next.extend(partial);
            }
            level = next;
        }
        unreachable!()
    }

    /// A small deterministic generator for the random tiny grids (no test dependency on a seed API).
    fn lcg(state: &mut u64) -> u64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        *state >> 33
    }

    #[test]
    fn timed_bound_is_below_every_swarm_and_above_reach() {
        let mut rng = 19u64;
        let mut tighter = 0;
        let shapes = [
            (3, 3, 1),
            (3, 3, 2),
            (4, 3, 2),
            (4, 4, 1),
            (4, 4, 2),
            (4, 5, 1),
            (5, 4, 1),
        ];
        for &(w, h, n) in &shapes {
            for _ in 0..12 {
                // Sparse weights: about 40% of the cells get 1..9, the rest 0.
                let weights: Vec<f32> = (0..w * h)
                    .map(|_| {
                        if lcg(&mut rng) % 10 < 4 {
                            (1 + lcg(&mut rng) % 9) as f32
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let Ok(g) = Grid::new(w, h, weights) else {
                    continue;
                };
                if g.total_weight() <= 0.0 {
                    continue;
                }
                let spawns: Vec<Cell> = (0..n)
                    .map(|_| g.cell(lcg(&mut rng) as usize % g.len()))
                    .collect();
                for target in [0.8, 1.0] {
                    let reach = reach_rounds(&g, target, &spawns);
                    let timed = timed_reach_rounds(&g, target, &spawns);
                    let best = exhaustive_rounds(&g, target, &spawns);
                    assert!(
                        reach <= timed && timed <= best,
                        "{w}x{h} {spawns:?} {target}: reach {reach}, timed {timed}, optimum {best}"
                    );
                    tighter += usize::from(timed > reach);
                }
            }
        }
        // The timing constraint must bind somewhere, or the check above says nothing new.
        assert!(tighter > 0, "the timed bound never beat the reach bound");
    }

    #[test]
    fn timed_bound_waits_for_far_cells() {
        // Weight 1 on the seven cells at distance 3 of the corner spawn of a 4x4 grid. 80% = 6 cells:
        // the reach bound counts r + 1 cells (the empty spawn among them), so 5 rounds, but a cell at
        // distance 3 can only be landed on in rounds 3..r, so one drone needs r - 2 >= 6, r = 8; walking
        // out and along the edge takes exactly 8.
        let weights: Vec<f32> = (0..16)
            .map(|i| if i % 4 == 3 || i / 4 == 3 { 1.0 } else { 0.0 })
            .collect();
        let g = Grid::new(4, 4, weights).unwrap();
        let spawn = [Cell::new(0, 0)];
        assert_eq!(reach_rounds(&g, 0.8, &spawn), 5);
        assert_eq!(timed_reach_rounds(&g, 0.8, &spawn), 8);
        assert_eq!(exhaustive_rounds(&g, 0.8, &spawn), 8);
        // Two drones: six cells at distance 3 need the two slots of each of rounds 3, 4 and 5.
        let two = [Cell::new(0, 0); 2];
        assert_eq!(reach_rounds(&g, 0.8, &two), 3);
        assert_eq!(timed_reach_rounds(&g, 0.8, &two), 5);
        assert_eq!(exhaustive_rounds(&g, 0.8, &two), 5);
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

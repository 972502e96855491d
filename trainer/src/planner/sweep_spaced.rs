//! The textbook baseline under imperfect detection: parallel sweeps whose tracks are spaced where the
//! probability is (docs/model.md "Detection", "The spaced sweep").
//!
//! Each drone owns the strip `sweep-split` gives it; its tracks are the strip's rows. For one sweep's
//! worth of effort (as many track passes as the strip has rows) it allocates passes to tracks by the
//! optimal-search rule: the next pass goes to the track whose pass detects the most, `P * M * (1 - P)^k`
//! for a track of remaining mass `M` already given `k` passes. Rows of no probability get no track,
//! rows of high probability get several: the track spacing narrows where the survivor is likely, more
//! so the lower the POD. It flies the passes as successive parallel sweeps (sweep `j` flies the tracks
//! given more than `j` passes), then plans again from what is left.

use coordinator_free::action::Action;
use coordinator_free::grid::Cell;

use super::sweep::strip;
use super::{Planner, step_toward, toward_nearest_unvisited};
use crate::SimRng;
use crate::world::World;

/// Parallel sweeps at the track spacing that maximises POS for one sweep's effort.
#[derive(Default)]
pub struct SweepSpaced {
    paths: Vec<Vec<Cell>>,
    next: Vec<usize>,
}

/// Passes per row of `mass` (each row's remaining probability) for `budget` passes under POD `pod`:
/// each pass to the row it detects most in (lowest row on ties).
pub fn allocate(mass: &[f64], pod: f64, budget: usize) -> Vec<u32> {
    let mut passes = vec![0u32; mass.len()];
    let mut left: Vec<f64> = mass.to_vec();
    for _ in 0..budget {
        let best = left.iter().enumerate().filter(|(_, m)| **m > 0.0).fold(
            None,
            |b: Option<(usize, f64)>, (r, &m)| match b {
                Some((_, bm)) if bm >= m => b,
                _ => Some((r, m)),
            },
        );
        let Some((r, _)) = best else { break };
        passes[r] += 1;
        left[r] *= 1.0 - pod;
    }
    passes
}

/// The waypoints of the sweeps that fly `passes` over the rows `y0..` of columns `x0..x1`, starting
/// from the end nearest to `from`.
fn sweeps(passes: &[u32], x0: i32, x1: i32, y0: i32, from: Cell) -> Vec<Cell> {
    let rows = passes.len() as i32;
    let mut north = (from.y - y0) * 2 > rows - 1;
    let mut east = (from.x - x0) * 2 > x1 - 1 - x0;
    let mut path = Vec::new();
    for j in 0..passes.iter().copied().max().unwrap_or(0) {
        let order: Vec<i32> = if north {
            (0..rows).rev().collect()
        } else {
            (0..rows).collect()
        };
        for r in order.into_iter().filter(|&r| passes[r as usize] > j) {
            let y = y0 + r;
            if east {
                path.extend((x0..x1).rev().map(|x| Cell::new(x, y)));
            } else {
                path.extend((x0..x1).map(|x| Cell::new(x, y)));
            }
            east = !east;
        }
        north = !north;
    }
    path
}

impl SweepSpaced {
    /// Plans drone `id`'s next sweeps from the probability left in its strip.
    fn plan(&mut self, world: &World, id: usize) {
        let (x0, x1, y0, y1) = strip(world, id);
        let grid = world.grid;
        let mass: Vec<f64> = (y0..y1)
            .map(|y| {
                (x0..x1)
                    .map(|x| world.remaining()[grid.index(Cell::new(x, y))] as f64)
                    .sum()
            })
            .collect();
        let pod = world.detection.pod() as f64;
        let passes = allocate(&mass, pod, mass.len());
        self.paths[id] = sweeps(&passes, x0, x1, y0, world.drones[id].pos);
        self.next[id] = 0;
    }
}

impl Planner for SweepSpaced {
    fn name(&self) -> &'static str {
        "sweep-spaced"
    }

    fn reset(&mut self, world: &World, _rng: &mut SimRng) {
        self.paths = vec![Vec::new(); world.drones.len()];
        self.next = vec![0; world.drones.len()];
        for id in 0..world.drones.len() {
            self.plan(world, id);
        }
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        let pos = world.drones[id].pos;
        for replanned in [false, true] {
            let (path, next) = (&self.paths[id], &mut self.next[id]);
            while *next < path.len() && path[*next] == pos {
                *next += 1;
            }
            if *next < path.len() {
                return step_toward(world, pos, path[*next]);
            }
            if !replanned {
                self.plan(world, id);
            }
        }
        toward_nearest_unvisited(world, id, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_go_where_a_pass_detects_most() {
        // Certain detection: one pass per row holding probability, none where there is none.
        assert_eq!(allocate(&[4.0, 0.0, 1.0], 1.0, 3), vec![1, 0, 1]);
        // POD 0.5: the heavy row's second pass (2) beats the light row's first (1.5), its third (1)
        // does not.
        assert_eq!(allocate(&[4.0, 0.0, 1.5], 0.5, 3), vec![2, 0, 1]);
        // A low POD spends more of the effort on the heavy row.
        assert_eq!(allocate(&[4.0, 0.0, 1.0], 0.2, 4), vec![4, 0, 0]);
    }

    #[test]
    fn sweeps_fly_every_allocated_pass_as_parallel_tracks() {
        let path = sweeps(&[2, 0, 1], 0, 3, 0, Cell::new(0, 0));
        let rows: Vec<i32> = path.chunks(3).map(|t| t[0].y).collect();
        // Sweep 1 northward over rows 0 and 2 (row 1 skipped), sweep 2 back over row 0.
        assert_eq!(rows, vec![0, 2, 0]);
        assert_eq!(path[0], Cell::new(0, 0));
        assert_eq!(path[3], Cell::new(2, 2), "tracks alternate direction");
        assert_eq!(path.len(), 9);
    }
}

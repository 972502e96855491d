//! Sweeps: boustrophedon (back-and-forth) paths that cover every cell, blind to the weights.

use coordinator_free::action::Action;
use coordinator_free::grid::Cell;

use super::{Planner, step_toward, toward_nearest_unvisited};
use crate::SimRng;
use crate::world::World;

/// Cells of a back-and-forth sweep over columns `x0..x1` and rows `y0..y1` (half-open), row by row,
/// starting at the corner nearest to `from`.
fn boustrophedon(x0: i32, x1: i32, y0: i32, y1: i32, from: Cell) -> Vec<Cell> {
    let start_east = (from.x - (x1 - 1)).abs() < (from.x - x0).abs();
    let start_north = (from.y - (y1 - 1)).abs() < (from.y - y0).abs();
    let rows: Vec<i32> = if start_north {
        (y0..y1).rev().collect()
    } else {
        (y0..y1).collect()
    };
    let mut path = Vec::with_capacity(((x1 - x0) * (y1 - y0)).max(0) as usize);
    for (k, &y) in rows.iter().enumerate() {
        let eastward = (k % 2 == 0) != start_east;
        if eastward {
            path.extend((x0..x1).map(|x| Cell::new(x, y)));
        } else {
            path.extend((x0..x1).rev().map(|x| Cell::new(x, y)));
        }
    }
    path
}

/// Each drone follows its own waypoint list, then mops up the nearest unsearched cells.
#[derive(Default)]
struct Paths {
    paths: Vec<Vec<Cell>>,
    next: Vec<usize>,
}

impl Paths {
    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        let pos = world.drones[id].pos;
        let path = &self.paths[id];
        let next = &mut self.next[id];
        while *next < path.len() && path[*next] == pos {
            *next += 1;
        }
        if *next >= path.len() && !world.detection.is_certain() && path.len() > 1 {
            // Below P = 1 a swept strip still holds probability: sweep it again, back the way it came.
            self.paths[id].reverse();
            self.next[id] = 0;
            return self.choose(world, id, rng);
        }
        if *next < path.len() {
            step_toward(world, pos, path[*next])
        } else {
            toward_nearest_unvisited(world, id, rng)
        }
    }
}

/// The thesis's brute-force sweep: every drone flies the same whole-grid path, from its north-west corner.
#[derive(Default)]
pub struct Sweep(Paths);

impl Planner for Sweep {
    fn name(&self) -> &'static str {
        "sweep"
    }

    fn reset(&mut self, world: &World, _rng: &mut SimRng) {
        let (w, h) = (world.grid.width() as i32, world.grid.height() as i32);
        let path = boustrophedon(0, w, 0, h, Cell::new(0, h - 1));
        self.0.paths = vec![path; world.drones.len()];
        self.0.next = vec![0; world.drones.len()];
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        self.0.choose(world, id, rng)
    }
}

/// Drone `id`'s strip as columns `x0..x1` and rows `y0..y1` (half-open): the area split into one strip
/// per drone along its longer side (with more drones than rows or columns, strips repeat).
pub(super) fn strip(world: &World, id: usize) -> (i32, i32, i32, i32) {
    let (w, h) = (world.grid.width() as i32, world.grid.height() as i32);
    let n = world.drones.len() as i32;
    let split_x = w >= h;
    let side = if split_x { w } else { h };
    let parts = n.min(side);
    let k = (id as i32) % parts;
    let (a, b) = (k * side / parts, (k + 1) * side / parts);
    if split_x { (a, b, 0, h) } else { (0, w, a, b) }
}

/// The area split into one strip per drone along its longer side; each drone sweeps its own strip,
/// starting from the strip corner nearest to it (travel included).
#[derive(Default)]
pub struct SweepSplit(Paths);

impl Planner for SweepSplit {
    fn name(&self) -> &'static str {
        "sweep-split"
    }

    fn reset(&mut self, world: &World, _rng: &mut SimRng) {
        self.0.paths = world
            .drones
            .iter()
            .enumerate()
            .map(|(id, d)| {
                let (x0, x1, y0, y1) = strip(world, id);
                boustrophedon(x0, x1, y0, y1, d.pos)
            })
            .collect();
        self.0.next = vec![0; world.drones.len()];
    }

    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action> {
        self.0.choose(world, id, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boustrophedon_covers_every_cell_with_unit_steps() {
        let path = boustrophedon(0, 4, 0, 3, Cell::new(3, 2));
        assert_eq!(path.len(), 12);
        assert_eq!(path[0], Cell::new(3, 2), "starts at the nearest corner");
        for pair in path.windows(2) {
            assert_eq!(pair[0].chebyshev(pair[1]), 1);
        }
        let mut sorted = path.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 12);
    }
}

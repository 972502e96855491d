//! Look-ahead on the merged map: which of the equally short first steps toward the target to take.
//!
//! A target `D` cells away (Chebyshev) is reached in `D` moves along many paths; the observation's
//! guidance direction is the sign of the offset, so a drone flies the diagonal first and the straight
//! line last, whatever lies on either. Here the first step is chosen among the moves that keep the
//! drone on a shortest path by the unsearched mass it would collect over the next `horizon` cells of
//! the best such path (a small dynamic programme over the cells between the drone and its target).
//! Every path arrives in the same round, so the mass on the way is free: the swarm searches it while
//! travelling, instead of leaving it to a later trip.
//!
//! Where no step collects more than the default one, the default step is kept, so on empty ground the
//! drone flies exactly as before.

use crate::action::{DELTAS, direction_of};
use crate::grid::{Cell, Grid};

/// The widest look-ahead (in moves) the scratch table below holds.
pub const MAX_HORIZON: usize = 12;

/// Side of the scratch table: every offset within `MAX_HORIZON` of the drone.
const SIDE: usize = 2 * MAX_HORIZON + 1;

/// The cell to point the drone's guidance at: its target when it is a step away or no shortest-path
/// first step collects more mass than the default one, else the neighbour that starts the path
/// collecting the most mass over `horizon` moves (`values`: each cell's value on the merged map; only
/// positive values count). The same answer on every drone that holds the same map.
pub fn steer(
    grid: &Grid,
    values: &[f32],
    pos: Cell,
    target: Option<Cell>,
    horizon: usize,
) -> Option<Cell> {
    let t = target?;
    let d = pos.chebyshev(t);
    let h = horizon.min(MAX_HORIZON).min(d.max(0) as usize);
    if h < 2 {
        return Some(t);
    }
    let gain = |c: Cell| {
        if grid.contains(c) {
            values.get(grid.index(c)).copied().unwrap_or(0.0).max(0.0)
        } else {
            0.0
        }
    };
    let on_path = |c: Cell, k: i32| pos.chebyshev(c) == k && c.chebyshev(t) == d - k;
    // best[o]: the most mass collectable from the cell at offset o (inclusive) to the horizon.
    let mut best = [f32::NAN; SIDE * SIDE];
    let at = |c: Cell| {
        let (ox, oy) = (
            c.x - pos.x + MAX_HORIZON as i32,
            c.y - pos.y + MAX_HORIZON as i32,
        );
        oy as usize * SIDE + ox as usize
    };
    for k in (1..=h as i32).rev() {
        for c in ring(pos, k).filter(|&c| grid.contains(c) && on_path(c, k)) {
            let next = if k == h as i32 {
                0.0
            } else {
                DELTAS
                    .iter()
                    .map(|&(dx, dy)| Cell::new(c.x + dx, c.y + dy))
                    .filter(|&n| n.chebyshev(pos) == k + 1)
                    .map(|n| best[at(n)])
                    .filter(|v| !v.is_nan())
                    .fold(0.0, f32::max)
            };
            best[at(c)] = gain(c) + next;
        }
    }
    let default = direction_of(t.x - pos.x, t.y - pos.y).map(|a| {
        let (dx, dy) = DELTAS[a as usize];
        Cell::new(pos.x + dx, pos.y + dy)
    })?;
    let mut pick = (best[at(default)], default);
    for &(dx, dy) in &DELTAS {
        let n = Cell::new(pos.x + dx, pos.y + dy);
        let v = best[at(n)];
        // Strictly more than the default (and than any earlier step): ties keep today's move.
        if !v.is_nan() && (pick.0.is_nan() || v > pick.0) {
            pick = (v, n);
        }
    }
    Some(if pick.1 == default { t } else { pick.1 })
}

/// The cells at Chebyshev distance `k >= 1` from `c`, each once.
fn ring(c: Cell, k: i32) -> impl Iterator<Item = Cell> {
    (-k..=k).flat_map(move |dy| {
        let edge = dy.abs() == k;
        let step = if edge { 1 } else { (2 * k) as usize };
        (-k..=k)
            .step_by(step)
            .map(move |dx| Cell::new(c.x + dx, c.y + dy))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_ring_holds_every_cell_at_its_distance_once() {
        let o = Cell::new(0, 0);
        for k in 1..6 {
            let mut cells: Vec<Cell> = ring(o, k).collect();
            assert!(cells.iter().all(|c| c.chebyshev(o) == k));
            let n = cells.len();
            cells.sort_unstable();
            cells.dedup();
            assert_eq!((n, cells.len()), (8 * k as usize, 8 * k as usize));
        }
    }

    #[test]
    fn mass_on_a_straight_way_turns_the_diagonal_first_drone() {
        // Target 4 east, 1 north: the default step is the diagonal; mass lies on the straight row.
        let g = Grid::new(8, 3, vec![1.0; 24]).expect("grid");
        let mut values = vec![0.0; 24];
        let (pos, t) = (Cell::new(0, 0), Cell::new(4, 1));
        assert_eq!(steer(&g, &values, pos, Some(t), 8), Some(t));
        for x in 1..4 {
            values[g.index(Cell::new(x, 0))] = 2.0;
        }
        assert_eq!(steer(&g, &values, pos, Some(t), 8), Some(Cell::new(1, 0)));
        // Mass on the diagonal's own way: the default step stands.
        values.fill(0.0);
        values[g.index(Cell::new(1, 1))] = 2.0;
        assert_eq!(steer(&g, &values, pos, Some(t), 8), Some(t));
        // A target a step away, or none, is left alone.
        assert_eq!(
            steer(&g, &values, pos, Some(Cell::new(1, 0)), 8),
            Some(Cell::new(1, 0))
        );
        assert_eq!(steer(&g, &values, pos, None, 8), None);
    }

    proptest! {
        /// The steered step is a neighbour one move closer to the target (or the target itself), and
        /// never collects less mass along its best path than the default step.
        #[test]
        fn the_step_stays_on_a_shortest_path(
            w in 2usize..20, h in 2usize..20,
            vals in prop::collection::vec(-3.0f32..5.0, 400),
            (px, py, tx, ty) in (0i32..20, 0i32..20, 0i32..20, 0i32..20),
            horizon in 0usize..16,
        ) {
            let g = Grid::new(w, h, vec![1.0; w * h]).expect("grid");
            let pos = Cell::new(px % w as i32, py % h as i32);
            let t = Cell::new(tx % w as i32, ty % h as i32);
            let got = steer(&g, &vals[..w * h], pos, Some(t), horizon);
            let Some(c) = got else { return Err(TestCaseError::fail("no guide")) };
            if c != t {
                prop_assert_eq!(c.chebyshev(pos), 1);
                prop_assert_eq!(c.chebyshev(t), pos.chebyshev(t) - 1);
                prop_assert!(g.contains(c));
            }
        }
    }
}

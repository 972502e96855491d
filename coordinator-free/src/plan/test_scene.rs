//! The random planning scenes the claim rules' property tests share: a grid, its open candidates and
//! drones' cells.

use proptest::prelude::*;

use crate::grid::{Cell, Grid};

/// A grid of 3-29 x 3-29 cells with random weights (cell 0 always positive), a random searched set
/// whose complement among positive cells is the candidates, and 1-11 drones on the grid.
pub(crate) fn scene() -> impl Strategy<Value = (Grid, Vec<u32>, Vec<Cell>)> {
    (3usize..30, 3usize..30).prop_flat_map(|(w, h)| {
        let weights =
            prop::collection::vec(prop_oneof![Just(0.0f32), 0.0f32..10.0, Just(5.0)], w * h);
        let searched = prop::collection::vec(any::<bool>(), w * h);
        let drones = prop::collection::vec((0..w as i32, 0..h as i32), 1..12);
        (weights, searched, drones).prop_filter_map("weight", move |(mut wt, sr, drones)| {
            wt[0] += 1.0;
            let g = Grid::new(w, h, wt).ok()?;
            let cands = (0..g.len() as u32)
                .filter(|&i| g.weights()[i as usize] > 0.0 && !sr[i as usize])
                .collect();
            let drones = drones.into_iter().map(|(x, y)| Cell::new(x, y)).collect();
            Some((g, cands, drones))
        })
    })
}

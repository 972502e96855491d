//! The eight moves of docs/model.md and the mask of moves that stay on the grid.

use crate::grid::{Cell, Grid};

/// Number of moves (and of directions in every observation part).
pub const NUM_ACTIONS: usize = 8;

/// Unit steps of the eight moves, in docs/model.md's order:
/// 0 right, 1 up, 2 left, 3 down, 4 up-right, 5 up-left, 6 down-left, 7 down-right.
pub const DELTAS: [(i32, i32); NUM_ACTIONS] = [
    (1, 0),
    (0, 1),
    (-1, 0),
    (0, -1),
    (1, 1),
    (-1, 1),
    (-1, -1),
    (1, -1),
];

/// Short names of the moves, for logs and plots.
pub const NAMES: [&str; NUM_ACTIONS] = [
    "right",
    "up",
    "left",
    "down",
    "up-right",
    "up-left",
    "down-left",
    "down-right",
];

/// One of the eight moves, `0..8`.
pub type Action = u8;

/// The cell one move away (possibly off the grid).
pub fn step(from: Cell, action: Action) -> Cell {
    let (dx, dy) = DELTAS[action as usize];
    Cell::new(from.x + dx, from.y + dy)
}

/// The direction index whose unit step has the signs of `(dx, dy)`, or `None` for `(0, 0)`.
///
/// Used by the POI and nearby-agent observations, which quantise a vector to one of eight directions.
pub fn direction_of(dx: i32, dy: i32) -> Option<Action> {
    // Indexed by (sign(dx) + 1) * 3 + (sign(dy) + 1).
    const TABLE: [Option<Action>; 9] = [
        Some(6), // (-1,-1) down-left
        Some(2), // (-1, 0) left
        Some(5), // (-1, 1) up-left
        Some(3), // ( 0,-1) down
        None,    // ( 0, 0)
        Some(1), // ( 0, 1) up
        Some(7), // ( 1,-1) down-right
        Some(0), // ( 1, 0) right
        Some(4), // ( 1, 1) up-right
    ];
    TABLE[((dx.signum() + 1) * 3 + (dy.signum() + 1)) as usize]
}

/// Bit `a` set when move `a` from `from` stays on the grid. Off-grid moves are masked, never clipped.
pub fn valid_mask(grid: &Grid, from: Cell) -> u8 {
    let mut mask = 0u8;
    for a in 0..NUM_ACTIONS as u8 {
        if grid.contains(step(from, a)) {
            mask |= 1 << a;
        }
    }
    mask
}

/// Moves that bring `from` one step closer to `to` in Chebyshev distance (empty when already there).
pub fn moves_toward(from: Cell, to: Cell) -> impl Iterator<Item = Action> {
    let d = from.chebyshev(to);
    (0..NUM_ACTIONS as u8).filter(move |&a| d > 0 && step(from, a).chebyshev(to) == d - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(w: usize, h: usize) -> Grid {
        Grid::new(w, h, vec![1.0; w * h]).unwrap()
    }

    #[test]
    fn deltas_match_model() {
        assert_eq!(step(Cell::new(5, 5), 0), Cell::new(6, 5));
        assert_eq!(step(Cell::new(5, 5), 1), Cell::new(5, 6));
        assert_eq!(step(Cell::new(5, 5), 2), Cell::new(4, 5));
        assert_eq!(step(Cell::new(5, 5), 3), Cell::new(5, 4));
        assert_eq!(step(Cell::new(5, 5), 4), Cell::new(6, 6));
        assert_eq!(step(Cell::new(5, 5), 5), Cell::new(4, 6));
        assert_eq!(step(Cell::new(5, 5), 6), Cell::new(4, 4));
        assert_eq!(step(Cell::new(5, 5), 7), Cell::new(6, 4));
    }

    #[test]
    fn direction_of_inverts_deltas() {
        for a in 0..8u8 {
            let (dx, dy) = DELTAS[a as usize];
            assert_eq!(direction_of(dx * 7, dy * 3), Some(a));
        }
        assert_eq!(direction_of(0, 0), None);
    }

    #[test]
    fn mask_in_interior_corners_and_edges() {
        let g = grid(3, 3);
        assert_eq!(valid_mask(&g, Cell::new(1, 1)), 0xFF);
        // South-west corner: only right, up, up-right.
        assert_eq!(valid_mask(&g, Cell::new(0, 0)), 0b0001_0011);
        // North-east corner: only left, down, down-left.
        assert_eq!(valid_mask(&g, Cell::new(2, 2)), 0b0100_1100);
        // North-west corner: right, down, down-right.
        assert_eq!(valid_mask(&g, Cell::new(0, 2)), 0b1000_1001);
        // South-east corner: up, left, up-left.
        assert_eq!(valid_mask(&g, Cell::new(2, 0)), 0b0010_0110);
        // Middle of the southern edge: everything but the three southward moves.
        assert_eq!(valid_mask(&g, Cell::new(1, 0)), 0b0011_0111);
        // A 1x1 grid allows no move at all.
        assert_eq!(valid_mask(&grid(1, 1), Cell::new(0, 0)), 0);
    }

    #[test]
    fn moves_toward_shrink_the_distance() {
        let from = Cell::new(2, 2);
        let to = Cell::new(5, 2);
        let moves: Vec<Action> = moves_toward(from, to).collect();
        assert_eq!(moves, vec![0, 4, 7]);
        assert_eq!(moves_toward(from, from).count(), 0);
    }
}

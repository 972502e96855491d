//! The search area: a W x H grid of cells, each with a likelihood weight.
//!
//! Coordinates follow docs/model.md: x grows east, y grows north, (0, 0) is the south-west corner.
//! Cells are stored row-major from the southern row up, so `index = y * width + x`.

use serde::{Deserialize, Serialize};

/// A cell position on the grid (may lie outside it while a move is being checked).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    /// Column, growing east.
    pub x: i32,
    /// Row, growing north.
    pub y: i32,
}

impl Cell {
    /// A cell at `(x, y)`.
    pub const fn new(x: i32, y: i32) -> Self {
        Cell { x, y }
    }

    /// Moves needed between two cells when diagonal steps cost one move.
    pub fn chebyshev(self, other: Cell) -> i32 {
        (self.x - other.x).abs().max((self.y - other.y).abs())
    }

    /// Manhattan distance, used by POI spacing.
    pub fn manhattan(self, other: Cell) -> i32 {
        (self.x - other.x).abs() + (self.y - other.y).abs()
    }

    /// Squared Euclidean distance (exact in integers, so comparisons never round).
    pub fn dist2(self, other: Cell) -> i32 {
        let dx = self.x - other.x;
        let dy = self.y - other.y;
        dx * dx + dy * dy
    }
}

impl std::str::FromStr for Cell {
    type Err = String;

    /// Parses `X,Y` (whole numbers, spaces allowed around them).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (x, y) = s
            .split_once(',')
            .ok_or_else(|| format!("a cell is X,Y (got {s:?})"))?;
        let p = |v: &str| {
            v.trim()
                .parse::<i32>()
                .map_err(|_| format!("cell {s:?}: {v:?} is not a whole number"))
        };
        Ok(Cell::new(p(x)?, p(y)?))
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}, {})", self.x, self.y)
    }
}

/// A grid of likelihood weights, all finite and >= 0.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    width: usize,
    height: usize,
    weights: Vec<f32>,
    total: f64,
}

/// Why a grid could not be built from the given weights.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GridError {
    /// Width or height is zero.
    #[error("grid is empty ({width}x{height})")]
    Empty {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
    /// The number of weights does not match width * height.
    #[error("expected {expected} weights for the grid, got {got}")]
    WrongLength {
        /// width * height.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A weight is negative, NaN or infinite.
    #[error("weight at {cell} is {value}: weights must be finite and >= 0")]
    BadWeight {
        /// Where.
        cell: Cell,
        /// The offending value.
        value: f32,
    },
    /// Every weight is zero, so there is nothing to find.
    #[error("every weight is zero: there is nothing to search for")]
    AllZero,
    /// The grid is too large for cell indices to fit the wire and table formats.
    #[error("grid {width}x{height} is too large (at most 4096 cells a side)")]
    TooLarge {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
}

/// Largest supported side: keeps every index and coordinate well inside u32/i32 and u16 on the wire.
pub const MAX_SIDE: usize = 4096;

impl Grid {
    /// Builds a grid from weights stored south row first (`index = y * width + x`).
    pub fn new(width: usize, height: usize, weights: Vec<f32>) -> Result<Self, GridError> {
        if width == 0 || height == 0 {
            return Err(GridError::Empty { width, height });
        }
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err(GridError::TooLarge { width, height });
        }
        if weights.len() != width * height {
            return Err(GridError::WrongLength {
                expected: width * height,
                got: weights.len(),
            });
        }
        for (i, &w) in weights.iter().enumerate() {
            if !w.is_finite() || w < 0.0 {
                let cell = Cell::new((i % width) as i32, (i / width) as i32);
                return Err(GridError::BadWeight { cell, value: w });
            }
        }
        let total: f64 = weights.iter().map(|&w| w as f64).sum();
        if total <= 0.0 {
            return Err(GridError::AllZero);
        }
        Ok(Grid {
            width,
            height,
            weights,
            total,
        })
    }

    /// Builds a grid from rows in file order (first row = northern edge), as heatmap files store them.
    pub fn from_rows_north_first(
        width: usize,
        height: usize,
        rows: &[f32],
    ) -> Result<Self, GridError> {
        if rows.len() != width * height {
            return Err(GridError::WrongLength {
                expected: width * height,
                got: rows.len(),
            });
        }
        let mut weights = Vec::with_capacity(rows.len());
        for y in 0..height {
            let file_row = height - 1 - y;
            weights.extend_from_slice(&rows[file_row * width..(file_row + 1) * width]);
        }
        Grid::new(width, height, weights)
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Always false: a grid has at least one cell.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// All weights, south row first.
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// Sum of all weights (> 0).
    pub fn total_weight(&self) -> f64 {
        self.total
    }

    /// Whether a cell lies on the grid.
    pub fn contains(&self, c: Cell) -> bool {
        c.x >= 0 && c.y >= 0 && (c.x as usize) < self.width && (c.y as usize) < self.height
    }

    /// Index of an on-grid cell.
    pub fn index(&self, c: Cell) -> usize {
        debug_assert!(self.contains(c));
        c.y as usize * self.width + c.x as usize
    }

    /// Cell at an index.
    pub fn cell(&self, index: usize) -> Cell {
        Cell::new((index % self.width) as i32, (index / self.width) as i32)
    }

    /// Weight of an on-grid cell.
    pub fn weight(&self, c: Cell) -> f32 {
        self.weights[self.index(c)]
    }

    /// Rows in file order (north first), for writing heatmaps back out.
    pub fn rows_north_first(&self) -> impl Iterator<Item = &[f32]> {
        (0..self.height)
            .rev()
            .map(move |y| &self.weights[y * self.width..(y + 1) * self.width])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_order_is_flipped_so_y_grows_north() {
        // File rows: north row [1, 2], south row [3, 4].
        let g = Grid::from_rows_north_first(2, 2, &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(g.weight(Cell::new(0, 0)), 3.0);
        assert_eq!(g.weight(Cell::new(1, 0)), 4.0);
        assert_eq!(g.weight(Cell::new(0, 1)), 1.0);
        let rows: Vec<&[f32]> = g.rows_north_first().collect();
        assert_eq!(rows, vec![&[1.0, 2.0][..], &[3.0, 4.0][..]]);
    }

    #[test]
    fn rejects_bad_weights() {
        assert_eq!(
            Grid::new(0, 3, vec![]),
            Err(GridError::Empty {
                width: 0,
                height: 3
            })
        );
        assert!(matches!(
            Grid::new(2, 1, vec![1.0]),
            Err(GridError::WrongLength { .. })
        ));
        assert!(matches!(
            Grid::new(2, 1, vec![1.0, -1.0]),
            Err(GridError::BadWeight {
                cell: Cell { x: 1, y: 0 },
                ..
            })
        ));
        assert!(matches!(
            Grid::new(1, 1, vec![f32::NAN]),
            Err(GridError::BadWeight { .. })
        ));
        assert_eq!(Grid::new(2, 1, vec![0.0, 0.0]), Err(GridError::AllZero));
    }

    #[test]
    fn cells_parse() {
        assert_eq!("3, -4".parse(), Ok(Cell::new(3, -4)));
        assert!("3".parse::<Cell>().is_err());
        assert!("a,1".parse::<Cell>().is_err());
    }

    #[test]
    fn distances() {
        let a = Cell::new(0, 0);
        let b = Cell::new(3, -2);
        assert_eq!(a.chebyshev(b), 3);
        assert_eq!(a.manhattan(b), 5);
        assert_eq!(a.dist2(b), 13);
    }
}

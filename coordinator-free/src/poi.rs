//! Points of interest: automatic placement (docs/model.md) and the choice of the one a drone heads for.

use crate::grid::{Cell, Grid};

/// The thesis code's number of POIs.
pub const DEFAULT_COUNT: usize = 6;
/// POIs closer than this Manhattan distance to an already chosen one are skipped.
pub const MIN_SPACING: i32 = 6;

/// Places up to `count` POIs on `weights` (indexed as `grid`).
///
/// Threshold = mean of the positive weights; candidates are interior cells whose 3x3 window mean reaches
/// it, taken by descending window mean (scan order breaks ties, so placement is deterministic) and skipped
/// when within Manhattan distance < 6 of one already taken.
pub fn place(grid: &Grid, weights: &[f32], count: usize) -> Vec<Cell> {
    let (w, h) = (grid.width() as i32, grid.height() as i32);
    let positive: Vec<f64> = weights
        .iter()
        .filter(|&&v| v > 0.0)
        .map(|&v| v as f64)
        .collect();
    if positive.is_empty() || count == 0 || w < 3 || h < 3 {
        return Vec::new();
    }
    let threshold = positive.iter().sum::<f64>() / positive.len() as f64;
    let mut candidates: Vec<(f64, Cell)> = Vec::new();
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let mut sum = 0.0;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    sum += weights[grid.index(Cell::new(x + dx, y + dy))] as f64;
                }
            }
            let mean = sum / 9.0;
            if mean >= threshold {
                candidates.push((mean, Cell::new(x, y)));
            }
        }
    }
    // Stable sort keeps scan order among equal means.
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut chosen: Vec<Cell> = Vec::with_capacity(count);
    for (_, c) in candidates {
        if chosen.len() == count {
            break;
        }
        if chosen.iter().all(|p| p.manhattan(c) >= MIN_SPACING) {
            chosen.push(c);
        }
    }
    chosen
}

/// The Euclidean-nearest cell among `candidates` (the first one on ties), or `None` when there is none.
pub fn nearest(from: Cell, candidates: impl IntoIterator<Item = Cell>) -> Option<Cell> {
    let mut best: Option<(i32, Cell)> = None;
    for c in candidates {
        let d = c.dist2(from);
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 12x8 map with three equally bright 3x3 blobs, two of them too close together.
    fn blobs() -> Grid {
        let (w, h) = (12usize, 8usize);
        let mut v = vec![0.0f32; w * h];
        let mut blob = |cx: i32, cy: i32, val: f32| {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    v[(cy + dy) as usize * w + (cx + dx) as usize] = val;
                }
            }
        };
        blob(2, 2, 10.0);
        blob(4, 5, 10.0); // Manhattan 5 from the first: too close
        blob(9, 4, 10.0);
        Grid::new(w, h, v).unwrap()
    }

    #[test]
    fn places_by_window_mean_with_spacing() {
        let g = blobs();
        let pois = place(&g, g.weights(), 6);
        // Equal window means keep scan order (south row first); (4, 5) is within 5 of (2, 2).
        assert_eq!(pois, vec![Cell::new(2, 2), Cell::new(9, 4)]);
        for (i, a) in pois.iter().enumerate() {
            for b in &pois[i + 1..] {
                assert!(a.manhattan(*b) >= MIN_SPACING);
            }
            assert!(
                a.x > 0 && a.y > 0 && a.x < 11 && a.y < 7,
                "POIs are interior"
            );
        }
    }

    #[test]
    fn count_limits_and_tiny_grids() {
        let g = blobs();
        assert_eq!(place(&g, g.weights(), 1), vec![Cell::new(2, 2)]);
        assert!(place(&g, g.weights(), 0).is_empty());
        let tiny = Grid::new(2, 2, vec![1.0; 4]).unwrap();
        assert!(place(&tiny, tiny.weights(), 6).is_empty());
    }

    #[test]
    fn nearest_is_euclidean_first_on_ties() {
        let from = Cell::new(0, 0);
        let cs = [Cell::new(3, 3), Cell::new(4, 0), Cell::new(0, 4)];
        // (3,3) has dist^2 18, (4,0) and (0,4) have 16: the first of those wins.
        assert_eq!(nearest(from, cs), Some(Cell::new(4, 0)));
        assert_eq!(nearest(from, []), None);
    }
}

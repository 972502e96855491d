//! Spatial interest: whose positions and claims a drone hears (docs/scale.md, "Spatial interest").
//!
//! A drone's observation needs the peers within distance 2 (`observation::NEARBY_RADIUS2`), and its
//! claim the picks of the lower-id drones that would take the cells it would pick (whose score falls
//! off as (distance + 1)^-2). Both are local, so under an interest rule a drone hears peers' states and
//! claims only from near it, while searched cells (deltas, digests, snapshots) still reach everyone and
//! keep every map whole. One rule for the simulator (`swarm-train eval --interest-radius`,
//! `--tile-cells`) and the drone's key expressions (`swarm-node run --tile-cells`).

use crate::grid::Cell;
use crate::radio::in_range;

/// How many tiles around its own a drone subscribes to on each side: 1, its own and the 8 around it.
pub const TILE_RING: i32 = 1;

/// Which peers' states and claims a drone hears.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Interest {
    /// Those within this many cells (Euclidean): the idealised rule.
    Radius(f64),
    /// Those in its own tile of this many cells a side or in the [`TILE_RING`] around it: what the
    /// drone's subscriptions do. Hears at least every peer within `side` cells (Chebyshev), at most
    /// `2 * side - 1` away.
    Tiles(u16),
}

impl Interest {
    /// Whether a drone at `listener` hears the states and claims of a drone at `speaker`.
    pub fn hears(self, listener: Cell, speaker: Cell) -> bool {
        match self {
            Interest::Radius(r) => in_range(listener, speaker, r),
            Interest::Tiles(side) => {
                let (a, b) = (tile_of(listener, side), tile_of(speaker, side));
                let d = |p: u16, q: u16| (i32::from(p) - i32::from(q)).abs();
                d(a.0, b.0).max(d(a.1, b.1)) <= TILE_RING
            }
        }
    }
}

impl std::fmt::Display for Interest {
    /// `radius R` or `tiles T` (as the summaries print it).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Interest::Radius(r) => write!(f, "radius {r}"),
            Interest::Tiles(t) => write!(f, "tiles {t}"),
        }
    }
}

/// The tile a cell lies in, tiles of `side` cells a side from the grid's origin (a side of 0 counts as 1;
/// cells off the grid's negative edge count in tile 0).
pub fn tile_of(c: Cell, side: u16) -> (u16, u16) {
    let side = i32::from(side.max(1));
    let t = |v: i32| u16::try_from(v.max(0) / side).unwrap_or(u16::MAX);
    (t(c.x), t(c.y))
}

/// The tiles a drone at `c` subscribes to on a `width` x `height` grid: its own and the ring around it,
/// those on the grid only, row by row.
pub fn tiles_near(c: Cell, side: u16, width: usize, height: usize) -> Vec<(u16, u16)> {
    let side_cells = usize::from(side.max(1));
    let (cols, rows) = (
        width.div_ceil(side_cells) as i32,
        height.div_ceil(side_cells) as i32,
    );
    let (tx, ty) = tile_of(c, side);
    let (tx, ty) = (i32::from(tx), i32::from(ty));
    let mut out = Vec::new();
    for y in (ty - TILE_RING).max(0)..=(ty + TILE_RING).min(rows - 1) {
        for x in (tx - TILE_RING).max(0)..=(tx + TILE_RING).min(cols - 1) {
            // Both fit: they are below `rows`/`cols`, which come from a u16 tile index at most.
            out.push((x as u16, y as u16));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_hear_their_ring_and_nothing_beyond() {
        let t = Interest::Tiles(8);
        let me = Cell::new(8, 8); // tile (1, 1)
        assert!(t.hears(me, Cell::new(0, 0)), "tile (0, 0) is in the ring");
        assert!(t.hears(me, Cell::new(23, 23)), "tile (2, 2) is in the ring");
        assert!(!t.hears(me, Cell::new(24, 8)), "tile (3, 1) is not");
        // At least `side` cells away in every direction, wherever the drone stands in its tile.
        for x in 8..16 {
            let me = Cell::new(x, 8);
            assert!(t.hears(me, Cell::new(x + 8, 8)) && t.hears(me, Cell::new(x - 8, 8)));
        }
        assert!(Interest::Radius(2.0).hears(me, Cell::new(10, 8)));
        assert!(!Interest::Radius(2.0).hears(me, Cell::new(10, 9)));
    }

    #[test]
    fn the_subscribed_tiles_are_the_ring_clipped_to_the_grid() {
        assert_eq!(tile_of(Cell::new(17, 3), 8), (2, 0));
        assert_eq!(tile_of(Cell::new(-1, 3), 8), (0, 0));
        // A corner of a 20 x 20 grid of 8-cell tiles (3 x 3 tiles): 4 tiles.
        assert_eq!(
            tiles_near(Cell::new(0, 0), 8, 20, 20),
            vec![(0, 0), (1, 0), (0, 1), (1, 1)]
        );
        assert_eq!(tiles_near(Cell::new(10, 10), 8, 20, 20).len(), 9);
        // Tiles as big as the grid: one tile, everyone hears everyone.
        assert_eq!(tiles_near(Cell::new(5, 5), 64, 20, 20), vec![(0, 0)]);
        for (x, y) in [(0, 0), (19, 19), (9, 17)] {
            let c = Cell::new(x, y);
            for t in tiles_near(c, 8, 20, 20) {
                let corner = Cell::new(i32::from(t.0) * 8, i32::from(t.1) * 8);
                assert!(Interest::Tiles(8).hears(c, corner), "{c:?} {t:?}");
            }
        }
    }
}

//! The operator's map-update layer: a versioned re-weighting of the mission's prior (docs/model.md,
//! "Operator updates").
//!
//! An update is either a whole new heatmap or clue disks that multiply the prior inside them. It is one
//! register of the merged map: the update of the greatest (version, content hash) wins, so every drone
//! that heard the same updates, in any order and however often, plans on the same prior.

use std::sync::Arc;

use swarm_proto::{Clue, Layer, MAX_CLUES, MapUpdate};

use crate::grid::{Grid, GridError};

/// Largest factor one clue may put on the prior (a wider range only risks overflowing the weights).
pub const MAX_CLUE_WEIGHT: f32 = 1.0e6;

/// Why an update cannot be a layer of a grid.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LayerError {
    /// Version 0 means "no update".
    #[error("update version 0 is reserved for no update")]
    VersionZero,
    /// A heatmap of another size than the mission's grid.
    #[error("the update's heatmap has {got} cells, the mission's grid {expected}")]
    WrongLength {
        /// Cells the update carries.
        got: usize,
        /// Cells of the grid.
        expected: usize,
    },
    /// More clues than [`MAX_CLUES`].
    #[error("{0} clues, at most {MAX_CLUES} per update")]
    TooManyClues(usize),
    /// A clue centred off the grid.
    #[error("clue at {x},{y} is off the {width}x{height} grid")]
    ClueOffGrid {
        /// Its column.
        x: u16,
        /// Its row.
        y: u16,
        /// The grid's width.
        width: usize,
        /// The grid's height.
        height: usize,
    },
    /// A clue weight outside [0, MAX_CLUE_WEIGHT].
    #[error("clue weight {0} is outside [0, {MAX_CLUE_WEIGHT}]")]
    ClueWeight(f32),
    /// The re-weighted prior is no valid map (a bad weight, or nothing left to search).
    #[error("the updated map is invalid: {0}")]
    Prior(#[from] GridError),
}

/// An accepted update and the prior it makes of the mission's grid.
#[derive(Clone, Debug)]
pub struct MapLayer {
    update: MapUpdate,
    rank: (u64, u64),
    prior: Arc<Grid>,
}

impl PartialEq for MapLayer {
    /// Two layers are the same when their ranks are (version and content hash).
    fn eq(&self, other: &Self) -> bool {
        self.rank == other.rank
    }
}

impl Eq for MapLayer {}

impl MapLayer {
    /// Checks `update` against `base` and computes the prior it makes.
    pub fn new(base: &Grid, update: MapUpdate) -> Result<Self, LayerError> {
        check(base, &update)?;
        let weights = match &update.layer {
            Layer::Heatmap(w) => w.clone(),
            Layer::Clues(clues) => weigh_clues(base, clues),
        };
        let prior = Grid::new(base.width(), base.height(), weights)?;
        Ok(MapLayer {
            rank: update.rank(),
            update,
            prior: Arc::new(prior),
        })
    }

    /// The update as it travels (in snapshots, to late joiners).
    pub fn update(&self) -> &MapUpdate {
        &self.update
    }

    /// The update's version.
    pub fn version(&self) -> u64 {
        self.update.version
    }

    /// (version, content hash): the greater layer wins a merge.
    pub fn rank(&self) -> (u64, u64) {
        self.rank
    }

    /// The mission's grid with the re-weighted prior: what every drone plans on.
    pub fn prior(&self) -> &Grid {
        &self.prior
    }
}

/// The structural checks of an update against the grid, cheap enough to run before any merge.
pub fn check(base: &Grid, update: &MapUpdate) -> Result<(), LayerError> {
    if update.version == 0 {
        return Err(LayerError::VersionZero);
    }
    match &update.layer {
        Layer::Heatmap(w) if w.len() != base.len() => Err(LayerError::WrongLength {
            got: w.len(),
            expected: base.len(),
        }),
        Layer::Heatmap(_) => Ok(()),
        Layer::Clues(c) if c.len() > MAX_CLUES => Err(LayerError::TooManyClues(c.len())),
        Layer::Clues(clues) => clues.iter().try_for_each(|c| check_clue(base, c)),
    }
}

fn check_clue(base: &Grid, c: &Clue) -> Result<(), LayerError> {
    if c.x as usize >= base.width() || c.y as usize >= base.height() {
        return Err(LayerError::ClueOffGrid {
            x: c.x,
            y: c.y,
            width: base.width(),
            height: base.height(),
        });
    }
    if !(0.0..=MAX_CLUE_WEIGHT).contains(&c.weight) {
        return Err(LayerError::ClueWeight(c.weight));
    }
    Ok(())
}

/// The prior with every cell inside each disk multiplied by the disk's weight (overlaps multiply).
fn weigh_clues(base: &Grid, clues: &[Clue]) -> Vec<f32> {
    let mut w = base.weights().to_vec();
    let (width, height) = (base.width() as i64, base.height() as i64);
    for c in clues {
        let (cx, cy, r) = (i64::from(c.x), i64::from(c.y), i64::from(c.radius));
        for y in (cy - r).max(0)..=(cy + r).min(height - 1) {
            for x in (cx - r).max(0)..=(cx + r).min(width - 1) {
                if (x - cx).pow(2) + (y - cy).pow(2) <= r * r {
                    w[(y * width + x) as usize] *= c.weight;
                }
            }
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clue(x: u16, y: u16, radius: u16, weight: f32) -> Clue {
        Clue {
            x,
            y,
            radius,
            weight,
        }
    }

    fn update(version: u64, layer: Layer) -> MapUpdate {
        MapUpdate {
            version,
            layer,
            signature: vec![],
        }
    }

    #[test]
    fn clues_multiply_the_prior_inside_their_disks() {
        let g = Grid::new(5, 5, vec![1.0; 25]).expect("grid");
        let l =
            MapLayer::new(&g, update(1, Layer::Clues(vec![clue(2, 2, 1, 4.0)]))).expect("layer");
        let w = l.prior().weights();
        // The centre and its four edge neighbours lie within radius 1; the diagonals do not.
        assert_eq!(w.iter().filter(|&&v| v == 4.0).count(), 5);
        assert_eq!(w[2 * 5 + 2], 4.0);
        assert_eq!(w[5 + 1], 1.0);
        // Overlapping disks multiply; a disk at the edge is clipped, never a panic.
        let two = vec![clue(0, 0, 2, 0.0), clue(0, 0, 0, 3.0)];
        let l = MapLayer::new(&g, update(2, Layer::Clues(two))).expect("layer");
        assert_eq!(l.prior().weights()[0], 0.0);
        assert_eq!(l.prior().weights()[24], 1.0);
    }

    #[test]
    fn bad_updates_are_refused_with_their_reason() {
        let g = Grid::new(3, 2, vec![1.0; 6]).expect("grid");
        let bad = |v, l| MapLayer::new(&g, update(v, l)).expect_err("refused");
        assert_eq!(
            bad(0, Layer::Heatmap(vec![1.0; 6])),
            LayerError::VersionZero
        );
        assert_eq!(
            bad(1, Layer::Heatmap(vec![1.0; 5])),
            LayerError::WrongLength {
                got: 5,
                expected: 6
            }
        );
        assert!(matches!(
            bad(1, Layer::Clues(vec![clue(3, 0, 1, 1.0)])),
            LayerError::ClueOffGrid { x: 3, .. }
        ));
        assert!(matches!(
            bad(1, Layer::Clues(vec![clue(0, 0, 1, -1.0)])),
            LayerError::ClueWeight(_)
        ));
        assert!(matches!(
            bad(1, Layer::Clues(vec![clue(0, 0, 1, f32::NAN)])),
            LayerError::ClueWeight(_)
        ));
        assert!(matches!(
            bad(1, Layer::Clues(vec![clue(0, 0, 9, 0.0)])),
            LayerError::Prior(GridError::AllZero)
        ));
        assert!(matches!(
            bad(
                1,
                Layer::Heatmap(vec![1.0, f32::INFINITY, 0.0, 0.0, 0.0, 0.0])
            ),
            LayerError::Prior(_)
        ));
        let many = vec![clue(0, 0, 0, 1.0); MAX_CLUES + 1];
        assert_eq!(
            bad(1, Layer::Clues(many)),
            LayerError::TooManyClues(MAX_CLUES + 1)
        );
    }
}

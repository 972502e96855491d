//! The six-coefficient affine transform from pixel (column, row) to CRS coordinates, in GDAL's order.

use serde::{Deserialize, Serialize};

/// `x = c0 + col * c1 + row * c2`, `y = c3 + col * c4 + row * c5`, where (col, row) are pixel-corner
/// coordinates: (0, 0) is the raster's top-left corner, (0.5, 0.5) the centre of its first pixel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Affine(pub [f64; 6]);

impl Affine {
    /// A north-up transform: top-left corner (x0, y0), pixels `dx` wide and `dy` high (`dy` > 0 goes
    /// south, as rasters store rows).
    pub fn north_up(x0: f64, y0: f64, dx: f64, dy: f64) -> Self {
        Affine([x0, dx, 0.0, y0, 0.0, -dy])
    }

    /// The CRS coordinates of a pixel-corner position.
    pub fn apply(&self, col: f64, row: f64) -> (f64, f64) {
        let c = &self.0;
        (
            c[0] + col * c[1] + row * c[2],
            c[3] + col * c[4] + row * c[5],
        )
    }

    /// The pixel-corner position of CRS coordinates; `None` for a degenerate (non-invertible) transform.
    pub fn invert(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let c = &self.0;
        let det = c[1] * c[5] - c[2] * c[4];
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let (dx, dy) = (x - c[0], y - c[3]);
        Some(((dx * c[5] - dy * c[2]) / det, (dy * c[1] - dx * c[4]) / det))
    }

    /// The same area cut into `sx` times as many columns and `sy` times as many rows (factors < 1 merge).
    pub fn scaled(&self, sx: f64, sy: f64) -> Self {
        let c = &self.0;
        Affine([c[0], c[1] / sx, c[2] / sy, c[3], c[4] / sx, c[5] / sy])
    }

    /// Whether it maps a pixel to a non-empty, finite area.
    pub fn is_usable(&self) -> bool {
        self.0.iter().all(|v| v.is_finite()) && self.invert(self.0[0], self.0[3]).is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn north_up_corners() {
        let a = Affine::north_up(500_000.0, 5_300_000.0, 30.0, 30.0);
        assert_eq!(a.apply(0.0, 0.0), (500_000.0, 5_300_000.0));
        assert_eq!(a.apply(2.0, 1.0), (500_060.0, 5_299_970.0));
        assert_eq!(a.scaled(2.0, 2.0).apply(2.0, 1.0), (500_030.0, 5_299_985.0));
        assert!(a.is_usable());
        assert!(!Affine([0.0; 6]).is_usable());
    }

    proptest! {
        #[test]
        fn invert_undoes_apply(col in -1e4f64..1e4, row in -1e4f64..1e4, rot in -0.5f64..0.5) {
            let a = Affine([10.0, 30.0, rot, 5e6, rot, -30.0]);
            let (x, y) = a.apply(col, row);
            let (c, r) = a.invert(x, y).expect("invertible");
            prop_assert!((c - col).abs() < 1e-6 && (r - row).abs() < 1e-6);
        }
    }
}

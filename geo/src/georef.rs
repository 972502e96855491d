//! Where a grid lies on the Earth: its CRS, the affine from cell corners to CRS coordinates, its size.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::affine::Affine;
use crate::crs::{Crs, CrsError};

/// A longitude and latitude, degrees, WGS84 (GeoJSON's and KML's order: lon first).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LonLat {
    /// Degrees east.
    pub lon: f64,
    /// Degrees north.
    pub lat: f64,
}

/// Metres per degree of latitude and, at the equator, of longitude, on the WGS84 ellipsoid's mean
/// radius: good to 0.5 % at any latitude, enough to size cells of a lon/lat raster.
const METRES_PER_DEGREE: f64 = 111_195.0;

/// A grid's place on the Earth. Cells are addressed as the search grid does: `x` east from the western
/// column, `y` north from the southern row (the raster's last row).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeoRef {
    /// The CRS of the transform's output.
    pub crs: Crs,
    /// Raster pixel corners (column, row from the top) to CRS coordinates.
    pub transform: Affine,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl GeoRef {
    /// CRS coordinates of a point given in grid cells (`x` east, `y` north, corner-based: (0, 0) is the
    /// south-west corner of the grid, (0.5, 0.5) the centre of cell (0, 0)).
    pub fn grid_to_crs(&self, x: f64, y: f64) -> (f64, f64) {
        self.transform.apply(x, self.height as f64 - y)
    }

    /// Longitude and latitude of a point in grid cells (as [`GeoRef::grid_to_crs`]).
    pub fn grid_to_lonlat(&self, x: f64, y: f64) -> Result<LonLat, CrsError> {
        let (cx, cy) = self.grid_to_crs(x, y);
        let (lon, lat) = self.crs.to_lonlat(cx, cy)?;
        Ok(LonLat { lon, lat })
    }

    /// Longitude and latitude of the centre of cell (x, y).
    pub fn cell_centre(&self, x: i32, y: i32) -> Result<LonLat, CrsError> {
        self.grid_to_lonlat(f64::from(x) + 0.5, f64::from(y) + 0.5)
    }

    /// The cell (x, y) holding a longitude and latitude, or `None` off the grid (or for a degenerate
    /// transform): the inverse of [`GeoRef::cell_centre`], for clues an operator gives as LAT,LON.
    pub fn cell_of(&self, p: LonLat) -> Option<(i32, i32)> {
        let (cx, cy) = self.crs.from_lonlat(p.lon, p.lat);
        let (col, row) = self.transform.invert(cx, cy)?;
        let (x, y) = (col.floor(), (self.height as f64 - row).floor());
        let inside =
            (0.0..self.width as f64).contains(&x) && (0.0..self.height as f64).contains(&y);
        inside.then_some((x as i32, y as i32))
    }

    /// The four corners of cell (x, y), counter-clockwise from its south-west corner, and that corner
    /// again (a closed ring, as GeoJSON and KML want).
    pub fn cell_ring(&self, x: i32, y: i32) -> Result<[LonLat; 5], CrsError> {
        let (x, y) = (f64::from(x), f64::from(y));
        self.rect_ring(x, y, x + 1.0, y + 1.0)
    }

    /// A closed counter-clockwise ring around the grid-cell rectangle from (x0, y0) to (x1, y1).
    pub fn rect_ring(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> Result<[LonLat; 5], CrsError> {
        let sw = self.grid_to_lonlat(x0, y0)?;
        Ok([
            sw,
            self.grid_to_lonlat(x1, y0)?,
            self.grid_to_lonlat(x1, y1)?,
            self.grid_to_lonlat(x0, y1)?,
            sw,
        ])
    }

    /// The smallest lon/lat box holding the whole grid: (west, south, east, north).
    pub fn bounds(&self) -> Result<(f64, f64, f64, f64), CrsError> {
        let (w, h) = (self.width as f64, self.height as f64);
        let mut b = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        // A UTM grid's edges bow slightly in lon/lat: sample them, not only the corners.
        let steps = 16;
        for i in 0..=steps {
            let t = f64::from(i) / f64::from(steps);
            for (x, y) in [(t * w, 0.0), (t * w, h), (0.0, t * h), (w, t * h)] {
                let p = self.grid_to_lonlat(x, y)?;
                b = (
                    b.0.min(p.lon),
                    b.1.min(p.lat),
                    b.2.max(p.lon),
                    b.3.max(p.lat),
                );
            }
        }
        Ok(b)
    }

    /// The bounds of the raster in its own CRS: (min x, min y, max x, max y).
    pub fn crs_bounds(&self) -> (f64, f64, f64, f64) {
        let (w, h) = (self.width as f64, self.height as f64);
        let corners =
            [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)].map(|(c, r)| self.transform.apply(c, r));
        corners.iter().fold(
            (
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ),
            |b, &(x, y)| (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y)),
        )
    }

    /// A cell's width and height on the ground, metres (at the grid's centre for a lon/lat raster).
    pub fn cell_size_m(&self) -> (f64, f64) {
        let t = &self.transform.0;
        let (across, down) = (t[1].hypot(t[4]), t[2].hypot(t[5]));
        match self.crs {
            Crs::Utm { .. } => (across, down),
            Crs::Wgs84 => {
                let (_, lat) = self.grid_to_crs(self.width as f64 / 2.0, self.height as f64 / 2.0);
                let cos = lat.to_radians().cos();
                (across * METRES_PER_DEGREE * cos, down * METRES_PER_DEGREE)
            }
        }
    }

    /// The same area on a grid of `width` x `height` cells.
    pub fn resized(&self, width: usize, height: usize) -> GeoRef {
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        GeoRef {
            crs: self.crs,
            transform: self.transform.scaled(sx, sy),
            width,
            height,
        }
    }

    /// The grid size whose cells are about `cell_m` metres a side over the same area (at least 1x1).
    pub fn size_for_cell(&self, cell_m: f64) -> (usize, usize) {
        let (cw, ch) = self.cell_size_m();
        let side = |n: usize, m: f64| ((n as f64 * m / cell_m).round() as usize).max(1);
        (side(self.width, cw), side(self.height, ch))
    }

    /// A stable text of every field, exact to the bit, for mission fingerprints.
    pub fn fingerprint_text(&self) -> String {
        let t: Vec<String> = self
            .transform
            .0
            .iter()
            .map(|v| format!("{:016x}", v.to_bits()))
            .collect();
        format!(
            "epsg={};gt={};size={}x{}",
            self.crs.epsg(),
            t.join(","),
            self.width,
            self.height
        )
    }
}

impl fmt::Display for GeoRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (cw, ch) = self.cell_size_m();
        write!(
            f,
            "{}, {}x{} cells of {cw:.1} x {ch:.1} m",
            self.crs, self.width, self.height
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn utm_grid() -> GeoRef {
        GeoRef {
            crs: Crs::from_epsg(32632).expect("32N"),
            transform: Affine::north_up(420_000.0, 5_300_000.0, 30.0, 30.0),
            width: 64,
            height: 48,
        }
    }

    #[test]
    fn cell_zero_is_the_south_west_cell() {
        let g = utm_grid();
        // Cell (0, 0) is the raster's last row, first column.
        assert_eq!(
            g.grid_to_crs(0.5, 0.5),
            (420_015.0, 5_300_000.0 - 48.0 * 30.0 + 15.0)
        );
        let sw = g.cell_centre(0, 0).expect("inside");
        let ne = g.cell_centre(63, 47).expect("inside");
        assert!(sw.lon < ne.lon && sw.lat < ne.lat, "{sw:?} {ne:?}");
        let (w, s, e, n) = g.bounds().expect("inside");
        assert!(w < sw.lon && s < sw.lat && e > ne.lon && n > ne.lat);
    }

    #[test]
    fn sizes_and_resampling_keep_the_area() {
        let g = utm_grid();
        assert_eq!(g.cell_size_m(), (30.0, 30.0));
        assert_eq!(g.size_for_cell(60.0), (32, 24));
        let half = g.resized(32, 24);
        assert_eq!(half.cell_size_m(), (60.0, 60.0));
        assert_eq!(half.crs_bounds(), g.crs_bounds());
        assert_ne!(half.fingerprint_text(), g.fingerprint_text());
    }

    #[test]
    fn lon_lat_cells_are_sized_in_metres() {
        let g = GeoRef {
            crs: Crs::Wgs84,
            transform: Affine::north_up(8.0, 48.0, 0.0005, 0.0005),
            width: 40,
            height: 40,
        };
        let (cw, ch) = g.cell_size_m();
        // 0.0005 degrees of latitude is 55.6 m; of longitude at 47.99 N, 37.2 m.
        assert!(
            (ch - 55.6).abs() < 0.1 && (cw - 37.2).abs() < 0.1,
            "{cw} {ch}"
        );
    }

    #[test]
    fn a_cells_centre_lies_in_that_cell_and_off_grid_points_in_none() {
        let g = utm_grid();
        for (x, y) in [(0, 0), (63, 47), (17, 30), (63, 0)] {
            let p = g.cell_centre(x, y).expect("inside");
            assert_eq!(g.cell_of(p), Some((x, y)));
        }
        let sw = g.cell_centre(0, 0).expect("inside");
        let west = LonLat {
            lon: sw.lon - 0.01,
            lat: sw.lat,
        };
        assert_eq!(g.cell_of(west), None);
    }
}

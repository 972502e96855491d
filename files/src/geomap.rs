//! A heatmap with its place on the Earth: a GeoTIFF's geo-reference carried to the grid, resampled to
//! `--cell-m` metre cells, and the cells outside a search-area polygon given zero likelihood.
//!
//! Masked cells weigh nothing, so the found share (and so the mission's target) never counts them: no
//! drone needs to search them, though a drone may cross them on its way (they are airspace, not
//! obstacles).

use std::path::Path;

use coordinator_free::grid::Grid;
use coordinator_free::heatmap::GridSpec;
use swarm_geo::GeoRef;

use crate::{FileError, area, geotiff, heatmap, whole_file};

/// A loaded map: the grid, where it lies (GeoTIFFs only), and how big a cell is on the ground.
#[derive(Clone, Debug)]
pub struct GeoMap {
    /// The search grid.
    pub grid: Grid,
    /// Where the grid lies, if the file said.
    pub geo: Option<GeoRef>,
    /// A cell's side, metres: the geo-reference's (the larger side), else the `--cell-m` given.
    pub cell_m: Option<f64>,
}

/// How to load a [`GeoMap`]: the heatmap's grid spec, and the geo options.
#[derive(Clone, Debug, Default)]
pub struct GeoOptions<'a> {
    /// Size, resampling and rounding; its `size` is replaced by `cell_m`'s for a GeoTIFF.
    pub spec: GridSpec,
    /// A polygon file (.geojson, .json, .kml): cells whose centre is outside get zero weight.
    pub area: Option<&'a Path>,
    /// Cells of this many metres: a GeoTIFF is resampled to it; other maps are taken to have it.
    pub cell_m: Option<f64>,
}

/// Whether a path names a GeoTIFF (.tif or .tiff).
pub fn is_geotiff(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("tif") || e.eq_ignore_ascii_case("tiff"))
}

/// Loads a heatmap as a grid with its geo-reference, mask and cell size.
pub fn load(path: &Path, o: &GeoOptions) -> Result<GeoMap, FileError> {
    let name = path.display().to_string();
    if !is_geotiff(path) {
        if let Some(a) = o.area {
            return Err(FileError::Invalid {
                path: a.display().to_string(),
                message: format!(
                    "--area needs a geo-referenced heatmap (a GeoTIFF, .tif): {name} has no place on the Earth"
                ),
            });
        }
        let grid = heatmap::load_grid(path, &o.spec)?;
        return Ok(GeoMap {
            grid,
            geo: None,
            cell_m: o.cell_m,
        });
    }
    let (raw, source_geo) = geotiff::parse(&name, &whole_file::read(path)?)?;
    let mut spec = o.spec.clone();
    if let Some(m) = o.cell_m {
        spec.size = Some(source_geo.size_for_cell(m));
    }
    let grid = raw.to_grid(&name, &spec)?;
    let geo = source_geo.resized(grid.width(), grid.height());
    let grid = match o.area {
        Some(a) => mask(&grid, &geo, a, &name)?,
        None => grid,
    };
    let (cw, ch) = geo.cell_size_m();
    Ok(GeoMap {
        grid,
        geo: Some(geo),
        cell_m: Some(cw.max(ch)),
    })
}

/// The grid with every cell whose centre lies outside the area's polygons set to zero.
fn mask(grid: &Grid, geo: &GeoRef, area_path: &Path, heatmap: &str) -> Result<Grid, FileError> {
    let area_name = area_path.display().to_string();
    let area = area::load(area_path)?;
    let geo_err = |e: swarm_geo::CrsError| FileError::Invalid {
        path: heatmap.to_string(),
        message: e.to_string(),
    };
    let mut weights = grid.weights().to_vec();
    for (i, w) in weights.iter_mut().enumerate() {
        let c = grid.cell(i);
        if !area.contains(geo.cell_centre(c.x, c.y).map_err(geo_err)?) {
            *w = 0.0;
        }
    }
    Grid::new(grid.width(), grid.height(), weights).map_err(|_| {
        let (w, s, e, n) = geo.bounds().unwrap_or_default();
        FileError::Invalid {
            path: area_name,
            message: format!(
                "the polygon covers no cell with weight of {heatmap} (its bounds: lon {w:.5}..{e:.5}, lat {s:.5}..{n:.5})"
            ),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geotiff::tests::{Georef, UTM32N, geotiff};

    /// A 4x4 UTM raster of 30 m cells and a polygon around its western half, both on disk.
    fn files(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
        let tie = Georef::Tiepoint {
            x0: 424_000.0,
            y0: 5_303_000.0,
            dx: 30.0,
            dy: 30.0,
        };
        // The minimum (rescaled to weight 0) sits in the eastern half, which the polygon masks anyway.
        let mut values: Vec<f32> = (1..=16).map(|v| v as f32).collect();
        values[3] = 0.0;
        let tif = dir.join("area.tif");
        std::fs::write(&tif, geotiff(4, 4, &values, tie, &UTM32N, None)).expect("write");
        let geo = GeoRef {
            crs: swarm_geo::Crs::from_epsg(32632).expect("32N"),
            transform: swarm_geo::Affine::north_up(424_000.0, 5_303_000.0, 30.0, 30.0),
            width: 4,
            height: 4,
        };
        let ring = geo.rect_ring(-0.1, -0.1, 2.0, 4.1).expect("inside");
        let coords: Vec<String> = ring
            .iter()
            .map(|p| format!("[{},{}]", p.lon, p.lat))
            .collect();
        let area = dir.join("west.geojson");
        let text = format!(
            r#"{{"type":"Polygon","coordinates":[[{}]]}}"#,
            coords.join(",")
        );
        std::fs::write(&area, text).expect("write");
        (tif, area)
    }

    #[test]
    fn the_area_masks_cells_and_cell_m_resamples() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (tif, area) = files(dir.path());
        let opts = GeoOptions {
            area: Some(&area),
            ..GeoOptions::default()
        };
        let m = load(&tif, &opts).expect("loads");
        assert_eq!(m.cell_m, Some(30.0));
        for (i, &w) in m.grid.weights().iter().enumerate() {
            let c = m.grid.cell(i);
            assert_eq!(w == 0.0, c.x >= 2, "cell {c}: weight {w}");
        }
        let opts = GeoOptions {
            cell_m: Some(60.0),
            ..GeoOptions::default()
        };
        let m = load(&tif, &opts).expect("loads");
        let geo = m.geo.expect("geo");
        assert_eq!((m.grid.width(), m.grid.height(), geo.width), (2, 2, 2));
        assert_eq!((geo.cell_size_m(), m.cell_m), ((60.0, 60.0), Some(60.0)));
        assert_eq!(
            geo.crs_bounds(),
            (424_000.0, 5_302_880.0, 424_120.0, 5_303_000.0)
        );
    }

    #[test]
    fn an_area_needs_a_geotiff_and_must_cover_a_cell() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (tif, area) = files(dir.path());
        let csv = dir.path().join("map.csv");
        std::fs::write(&csv, "1,2\n3,4\n").expect("write");
        let opts = GeoOptions {
            area: Some(&area),
            ..GeoOptions::default()
        };
        let e = format!(
            "{:#}",
            anyhow::Error::from(load(&csv, &opts).expect_err("no geo"))
        );
        assert!(e.contains("--area needs a geo-referenced heatmap"), "{e}");
        let far = dir.path().join("far.geojson");
        std::fs::write(
            &far,
            r#"{"type":"Polygon","coordinates":[[[0,0],[1,0],[1,1],[0,0]]]}"#,
        )
        .expect("write");
        let opts = GeoOptions {
            area: Some(&far),
            ..GeoOptions::default()
        };
        let e = format!(
            "{:#}",
            anyhow::Error::from(load(&tif, &opts).expect_err("misses"))
        );
        assert!(
            e.starts_with(&format!("{}: the polygon covers no cell", far.display())),
            "{e}"
        );
    }
}

//! A flown mission on the map: each drone's track and the searched area, in WGS84, as GeoJSON
//! (RFC 7946), GPX 1.1, KML 2.2 and one QGroundControl `.plan` per drone, so they open unchanged in
//! QGIS, Google Earth and QGroundControl, beside the grid the drones flew as CSV (`heatmap.csv`: the
//! weights after `--area` and `--cell-m`, so an observer's found share is the drones'). Every file is
//! written atomically.

mod geojson_out;
mod gpx_out;
mod kml_out;
mod plan_out;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use coordinator_free::grid::Grid;
use swarm_geo::{CrsError, GeoRef, LonLat, Vehicle};

use crate::{FileError, whole_file};

/// One drone's flown path in grid cells, in order, starting at its spawn.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Drone id.
    pub drone: u16,
    /// Cells (x east, y north) it stood on, one per move.
    pub cells: Vec<(i32, i32)>,
}

/// What to export: where the grid lies, the tracks, the searched cells and the vehicle.
#[derive(Clone, Debug)]
pub struct Flight<'a> {
    /// A name for the mission (file titles, plan names).
    pub name: &'a str,
    /// Where the grid lies.
    pub geo: &'a GeoRef,
    /// The grid the drones flew (its weights after the search area's mask and any resampling).
    pub grid: &'a Grid,
    /// The drones' tracks.
    pub tracks: &'a [Track],
    /// Searched cells (x, y).
    pub searched: &'a BTreeSet<(i32, i32)>,
    /// Speed and flight height.
    pub vehicle: Vehicle,
}

/// A searched row run: cells `x0..x1` (exclusive) of row `y`, one rectangle instead of many squares.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Run {
    y: i32,
    x0: i32,
    x1: i32,
}

/// The searched cells as row runs, south row first.
fn runs(searched: &BTreeSet<(i32, i32)>) -> Vec<Run> {
    let mut by_row: Vec<(i32, i32)> = searched.iter().map(|&(x, y)| (y, x)).collect();
    by_row.sort_unstable();
    let mut out: Vec<Run> = Vec::new();
    for (y, x) in by_row {
        match out.last_mut() {
            Some(r) if r.y == y && r.x1 == x => r.x1 = x + 1,
            _ => out.push(Run {
                y,
                x0: x,
                x1: x + 1,
            }),
        }
    }
    out
}

/// Lon/lat of every cell centre of a track.
fn track_points(geo: &GeoRef, t: &Track) -> Result<Vec<LonLat>, CrsError> {
    t.cells
        .iter()
        .map(|&(x, y)| geo.cell_centre(x, y))
        .collect()
}

/// The rings of the searched runs.
fn run_rings(geo: &GeoRef, searched: &BTreeSet<(i32, i32)>) -> Result<Vec<[LonLat; 5]>, CrsError> {
    runs(searched)
        .iter()
        .map(|r| {
            geo.rect_ring(
                f64::from(r.x0),
                f64::from(r.y),
                f64::from(r.x1),
                f64::from(r.y + 1),
            )
        })
        .collect()
}

/// The cells where a track turns (its first and last cell too): the waypoints an autopilot needs.
fn turns(cells: &[(i32, i32)]) -> Vec<(i32, i32)> {
    let mut out: Vec<(i32, i32)> = Vec::new();
    for (i, &c) in cells.iter().enumerate() {
        if out.last() == Some(&c) {
            continue;
        }
        let straight = match (out.len().checked_sub(1).map(|j| out[j]), cells.get(i + 1)) {
            (Some(p), Some(&n)) => (c.0 - p.0, c.1 - p.1) == (n.0 - c.0, n.1 - c.1),
            _ => false,
        };
        if !straight {
            out.push(c);
        }
    }
    out
}

/// Coordinates as text with 7 decimals (about 1 cm), enough for any cell.
fn deg(v: f64) -> String {
    format!("{v:.7}")
}

/// Writes `mission.geojson`, `mission.gpx`, `mission.kml`, `drone-<id>.plan`, `georef.json` and
/// `heatmap.csv` into `dir` (created if missing); returns the paths written.
pub fn write_all(dir: &Path, f: &Flight) -> Result<Vec<PathBuf>, FileError> {
    std::fs::create_dir_all(dir).map_err(|cause| FileError::Write {
        path: dir.display().to_string(),
        cause,
    })?;
    let geo_err = |e: CrsError| FileError::Invalid {
        path: dir.display().to_string(),
        message: format!("a track leaves the map's CRS: {e}"),
    };
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![
        (
            dir.join("mission.geojson"),
            geojson_out::mission(f).map_err(geo_err)?,
        ),
        (
            dir.join("mission.gpx"),
            gpx_out::mission(f).map_err(geo_err)?,
        ),
        (
            dir.join("mission.kml"),
            kml_out::mission(f).map_err(geo_err)?,
        ),
    ];
    for t in f.tracks {
        let plan = plan_out::plan(f, t).map_err(geo_err)?;
        files.push((dir.join(format!("drone-{}.plan", t.drone)), plan));
    }
    let georef = serde_json::to_vec_pretty(f.geo).unwrap_or_default();
    files.push((dir.join("georef.json"), georef));
    files.push((
        dir.join("heatmap.csv"),
        coordinator_free::heatmap::to_csv(f.grid).into_bytes(),
    ));
    for (p, bytes) in &files {
        whole_file::write(p, bytes)?;
    }
    Ok(files.into_iter().map(|(p, _)| p).collect())
}

#[cfg(test)]
mod tests;

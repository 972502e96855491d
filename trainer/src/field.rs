//! What a field team gets from `swarm-train eval`: rounds as minutes of flight, and `--export DIR`, one
//! episode's tracks and searched area on the map (`swarm_files::export`).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::policy::Policy;
use swarm_files::export::{self, Flight, Track};
use swarm_geo::{GeoRef, Vehicle};

use crate::eval::{EvalConfig, EvalSummary, run_episode};

/// The note that says why a summary has rounds but no minutes.
pub const NO_CELL_SIZE: &str = "no minutes: the map has no geo-reference, so a cell has no size (give --cell-m M, or a GeoTIFF --heatmap)";

/// Adds the minutes (or the note saying why there are none) and the geo-reference to a summary.
pub fn add_minutes(s: &mut EvalSummary, geo: Option<&GeoRef>, cell_m: Option<f64>, v: Vehicle) {
    s.georef = geo.copied();
    match cell_m {
        Some(m) => {
            let k = v.minutes_per_round(m);
            s.minutes_to_target = s.rounds_to_target.as_ref().map(|r| r.scaled(k));
        }
        None => s.minutes_note = Some(NO_CELL_SIZE.into()),
    }
}

/// Refuses `--export` for a map that has no place on the Earth, before anything runs.
pub fn check_exportable(geo: Option<&GeoRef>, heatmap: &str) -> Result<()> {
    if geo.is_none() {
        bail!(
            "--export needs a geo-referenced map: {heatmap} has none (give --heatmap a GeoTIFF .tif, in WGS84 or UTM)"
        );
    }
    Ok(())
}

/// One episode to export: which planner, on what, under which settings.
pub struct ExportEpisode<'a> {
    /// Planner name.
    pub planner: &'a str,
    /// Its table, for the learned planner.
    pub policy: Option<&'a Policy>,
    /// The map.
    pub grid: &'a Grid,
    /// Where it lies.
    pub geo: &'a GeoRef,
    /// Episode settings (episode 0 of this seed is exported).
    pub cfg: &'a EvalConfig,
    /// Speed and flight height.
    pub vehicle: Vehicle,
    /// The heatmap's name.
    pub heatmap: &'a str,
}

/// Replays episode 0 with its paths recorded and writes its tracks and searched cells into `dir`.
pub fn export_episode(dir: &Path, e: &ExportEpisode) -> Result<Vec<PathBuf>> {
    let pois = coordinator_free::poi::place(e.grid, e.grid.weights(), e.cfg.pois);
    let mut planner = crate::planner::by_name(e.planner, e.policy).map_err(anyhow::Error::msg)?;
    let result = run_episode(e.grid, &pois, planner.as_mut(), e.cfg, 0, true);
    let paths: Vec<Vec<Cell>> = result.paths.unwrap_or_default();
    let tracks: Vec<Track> = paths
        .iter()
        .enumerate()
        .map(|(i, p)| Track {
            drone: i as u16,
            cells: p.iter().map(|c| (c.x, c.y)).collect(),
        })
        .collect();
    let searched: BTreeSet<(i32, i32)> = tracks
        .iter()
        .flat_map(|t| t.cells.iter().copied())
        .collect();
    let name = format!(
        "swarm-train eval episode 0 ({}) on {}",
        e.planner, e.heatmap
    );
    let flight = Flight {
        name: &name,
        geo: e.geo,
        grid: e.grid,
        tracks: &tracks,
        searched: &searched,
        vehicle: e.vehicle,
    };
    Ok(export::write_all(dir, &flight)?)
}

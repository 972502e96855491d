//! What a field team gets from a launch: rounds as minutes of flight, and `--export DIR`, each drone's
//! track and the searched area on the map (`swarm_files::export`).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use node::drone::DroneReport;
use node::mission::Mission;
use serde::{Deserialize, Serialize};
use swarm_files::export::{self, Flight, Track};

/// The vehicle model's view of a launch (absent fields: not known).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct FieldSummary {
    /// `rounds_to_target` in minutes of flight (a round is one diagonal cell at `--speed-mps`).
    #[serde(default)]
    pub minutes_to_target: Option<f64>,
    /// `rounds_to_target_max` in minutes.
    #[serde(default)]
    pub minutes_to_target_max: Option<f64>,
    /// Minutes per round.
    #[serde(default)]
    pub minutes_per_round: Option<f64>,
    /// A cell's side, metres (from the geo-reference, or `--cell-m`).
    #[serde(default)]
    pub cell_m: Option<f64>,
    /// Why minutes are missing, if they are.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minutes_note: Option<String>,
    /// Files `--export` wrote.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub exported: Vec<String>,
}

/// The note that says why a report has rounds but no minutes.
pub const NO_CELL_SIZE: &str = "no minutes: the map has no geo-reference, so a cell has no size (give --cell-m M, or a GeoTIFF --heatmap)";

impl FieldSummary {
    /// The minutes of a launch's rounds to target.
    pub fn of(mission: &Mission, rounds: Option<u32>, rounds_max: Option<u32>) -> Self {
        let minutes = |r: Option<u32>| r.and_then(|r| mission.minutes(f64::from(r)));
        FieldSummary {
            minutes_to_target: minutes(rounds),
            minutes_to_target_max: minutes(rounds_max),
            minutes_per_round: mission.minutes(1.0),
            cell_m: mission.cell_m,
            minutes_note: mission.cell_m.is_none().then(|| NO_CELL_SIZE.to_string()),
            exported: Vec::new(),
        }
    }
}

/// Refuses `--export` for a map that has no place on the Earth, before any drone flies.
pub fn check_exportable(mission: &Mission) -> Result<()> {
    if mission.geo.is_none() {
        bail!(
            "--export needs a geo-referenced map: {} has none (give --heatmap a GeoTIFF .tif, in WGS84 or UTM)",
            mission.heatmap_name
        );
    }
    Ok(())
}

/// The union of the drones' final searched sets (cells x, y).
fn searched(mission: &Mission, reports: &[DroneReport]) -> BTreeSet<(i32, i32)> {
    let grid = &mission.grid;
    let mut out = BTreeSet::new();
    for r in reports {
        let bytes = (0..r.searched_bits.len() / 2)
            .filter_map(|i| u8::from_str_radix(r.searched_bits.get(2 * i..2 * i + 2)?, 16).ok());
        for (i, b) in bytes.enumerate() {
            for bit in (0..8).filter(|bit| b & (1 << bit) != 0) {
                let index = i * 8 + bit;
                if index < grid.len() {
                    let c = grid.cell(index);
                    out.insert((c.x, c.y));
                }
            }
        }
        // Its own path is searched too, even if its map was not reported in full.
        out.extend(r.path.iter().copied());
    }
    out
}

/// Writes each drone's track and the searched area into `dir`; returns the files written.
pub fn export(dir: &Path, mission: &Mission, reports: &[DroneReport]) -> Result<Vec<PathBuf>> {
    check_exportable(mission)?;
    let Some(geo) = &mission.geo else {
        return Ok(Vec::new());
    };
    let tracks: Vec<Track> = reports
        .iter()
        .map(|r| Track {
            drone: r.id,
            cells: r.path.clone(),
        })
        .collect();
    let searched = searched(mission, reports);
    let name = format!(
        "swarm mission {:016x} on {}",
        mission.fingerprint, mission.heatmap_name
    );
    let flight = Flight {
        name: &name,
        geo,
        grid: &mission.grid,
        tracks: &tracks,
        searched: &searched,
        vehicle: mission.vehicle,
    };
    Ok(export::write_all(dir, &flight)?)
}

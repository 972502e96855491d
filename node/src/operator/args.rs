//! The options of `swarm-node operator` and the map update they describe, checked before any network.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::heatmap::GridSpec;
use coordinator_free::map_layer::{MAX_CLUE_WEIGHT, MapLayer};
use swarm_proto::{Clue, Layer, MAX_CLUES, MapUpdate};

use crate::drone::args::bounded;
use crate::mission::MissionArgs;

/// Options of `swarm-node operator`. The mission's own options are the drones' (`--heatmap` of the
/// mission is spelt `--mission-heatmap` here, since `--heatmap` is the update's).
#[derive(Args, Clone, Debug)]
#[command(mut_arg("heatmap", |a| a.long("mission-heatmap")))]
pub struct OperatorArgs {
    /// A drone (or router) to connect to, e.g. tcp/127.0.0.1:7500 (comma-separated or repeated).
    #[arg(long, value_delimiter = ',', required = true)]
    pub connect: Vec<String>,
    /// The mission, exactly as its drones were given it.
    #[command(flatten)]
    pub mission: MissionArgs,
    /// A clue's centre cell X,Y (x east, y north); repeatable, one disk per clue.
    #[arg(long = "clue-cell", value_name = "X,Y")]
    pub clue_cells: Vec<Cell>,
    /// Radius of the clue disks in cells: once for every clue, or once per clue.
    #[arg(long = "radius-cells", value_name = "R", value_parser = radius)]
    pub radius_cells: Vec<u16>,
    /// Factor on the prior inside the clue disks (0 rules out, above 1 raises): once, or per clue.
    #[arg(long, value_name = "W", value_parser = weight)]
    pub weight: Vec<f32>,
    /// A clue at latitude,longitude (needs a geo-referenced map; this build has none).
    #[arg(long, value_name = "LAT,LON")]
    pub clue: Vec<String>,
    /// Radius of the --clue disks in metres (with --clue).
    #[arg(long, value_name = "M")]
    pub radius_m: Option<f64>,
    /// A whole new heatmap for the mission (csv, npy or png, the mission's grid size).
    #[arg(long = "heatmap", value_name = "FILE", conflicts_with_all = ["clue_cells", "clue"])]
    pub update_heatmap: Option<PathBuf>,
    /// The update's version (the highest wins); default: now in Unix ms, or one more than the highest
    /// version heard from the drones if that is greater.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub version: Option<u64>,
    /// Give up when not every live drone has acknowledged the update after this many seconds.
    #[arg(long, default_value_t = 30, value_parser = timeout)]
    pub timeout_s: u64,
    /// Publish the update every this many ms until acknowledged.
    #[arg(long, default_value_t = 500, value_parser = repeat)]
    pub repeat_ms: u64,
    /// Wait until some drone reports this round before publishing (scripted demos and tests, e.g.
    /// `swarm-lab launch --operator-at`); the wait counts against --timeout-s.
    #[arg(long, value_name = "ROUND")]
    pub at_round: Option<u32>,
    /// Secure mode: the mission's credentials directory (uses its `operator` credential, TLS only).
    #[arg(long, value_name = "DIR")]
    pub secure: Option<PathBuf>,
}

fn radius(s: &str) -> Result<u16, String> {
    bounded(s, 0, 4096, "cells").map(|r| r as u16)
}

fn timeout(s: &str) -> Result<u64, String> {
    bounded(s, 1, 3600, "seconds")
}

fn repeat(s: &str) -> Result<u64, String> {
    bounded(s, 10, 60_000, "milliseconds")
}

fn weight(s: &str) -> Result<f32, String> {
    let w: f32 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if !(0.0..=MAX_CLUE_WEIGHT).contains(&w) {
        return Err(format!("{w} is outside 0..={MAX_CLUE_WEIGHT}"));
    }
    Ok(w)
}

/// `vals` for `n` clues: one value for all, or one per clue.
fn per_clue<T: Copy>(vals: &[T], n: usize, flag: &str) -> Result<Vec<T>> {
    match vals.len() {
        1 => Ok(vec![vals[0]; n]),
        k if k == n => Ok(vals.to_vec()),
        0 => Err(anyhow!("{flag} is required with --clue-cell")),
        k => Err(anyhow!(
            "{flag} given {k} times for {n} clues: give it once or once per clue"
        )),
    }
}

impl OperatorArgs {
    /// The layer these options describe (without its version), checked against the mission's grid.
    pub fn layer(&self, grid: &Grid) -> Result<Layer> {
        if !self.clue.is_empty() || self.radius_m.is_some() {
            bail!(
                "--clue LAT,LON (and --radius-m) needs a geo-referenced map, and the mission's map has \
                 none: give --clue-cell X,Y --radius-cells R instead"
            );
        }
        if let Some(p) = &self.update_heatmap {
            let g = swarm_files::heatmap::load_grid(p, &GridSpec::default())?;
            if (g.width(), g.height()) != (grid.width(), grid.height()) {
                bail!(
                    "{}: a {}x{} map, but the mission's map is {}x{}",
                    p.display(),
                    g.width(),
                    g.height(),
                    grid.width(),
                    grid.height()
                );
            }
            return Ok(Layer::Heatmap(g.weights().to_vec()));
        }
        let n = self.clue_cells.len();
        if n == 0 {
            bail!("give --clue-cell X,Y (with --radius-cells and --weight) or --heatmap FILE");
        }
        if n > MAX_CLUES {
            bail!(format!("{n} clues: at most {MAX_CLUES} per update"));
        }
        let radii = per_clue(&self.radius_cells, n, "--radius-cells")?;
        let weights = per_clue(&self.weight, n, "--weight")?;
        let mut clues = Vec::with_capacity(n);
        for ((c, r), w) in self.clue_cells.iter().zip(radii).zip(weights) {
            if !grid.contains(*c) {
                bail!(format!(
                    "--clue-cell {},{} is off the mission's {}x{} grid",
                    c.x,
                    c.y,
                    grid.width(),
                    grid.height()
                ));
            }
            clues.push(Clue {
                x: c.x as u16,
                y: c.y as u16,
                radius: r,
                weight: w,
            });
        }
        Ok(Layer::Clues(clues))
    }

    /// The update of `layer` at `version`, checked as a drone checks it, and its encoded size.
    pub fn update(grid: &Grid, layer: Layer, version: u64) -> Result<MapUpdate> {
        let u = MapUpdate { version, layer };
        MapLayer::new(grid, u.clone())
            .context("the update is no valid layer of the mission's map")?;
        Ok(u)
    }
}

/// What an update does, in a few words.
pub fn describe(u: &MapUpdate) -> String {
    match &u.layer {
        Layer::Heatmap(w) => format!("v{}: a new heatmap of {} cells", u.version, w.len()),
        Layer::Clues(c) => {
            let each: Vec<String> = c
                .iter()
                .map(|c| format!("{},{} r{} x{}", c.x, c.y, c.radius, c.weight))
                .collect();
            format!("v{}: clues {}", u.version, each.join("; "))
        }
    }
}

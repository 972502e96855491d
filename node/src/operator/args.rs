//! The options of `swarm-node operator` and the map update they describe, checked before any network.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::heatmap::GridSpec;
use coordinator_free::map_layer::{MAX_CLUE_WEIGHT, MapLayer};
use swarm_proto::{Clue, Layer, MAX_CLUES, MapUpdate};

use crate::drone::args::bounded;
use crate::mission::{Mission, MissionArgs};
use swarm_geo::LonLat;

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
    /// A clue at latitude,longitude, WGS84 degrees (a geo-referenced mission map only); repeatable.
    #[arg(long, value_name = "LAT,LON", conflicts_with = "clue_cells", value_parser = lat_lon)]
    pub clue: Vec<LonLat>,
    /// Radius of the --clue disks in metres: once for every clue, or once per clue.
    #[arg(long, value_name = "M", value_parser = radius_m)]
    pub radius_m: Vec<f64>,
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

fn radius_m(s: &str) -> Result<f64, String> {
    crate::mission::number_within(s, 0.0, 100_000.0, "metres")
}

/// `LAT,LON` in degrees (latitude first, as people say it and GPS units show it).
fn lat_lon(s: &str) -> Result<LonLat, String> {
    let (lat, lon) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?} is not LAT,LON"))?;
    let deg = |v: &str, lim: f64, what: &str| -> Result<f64, String> {
        match v.trim().parse::<f64>() {
            Ok(d) if d.is_finite() && d.abs() <= lim => Ok(d),
            _ => Err(format!(
                "{what} {v:?} is not a number of degrees in [-{lim}, {lim}]"
            )),
        }
    };
    Ok(LonLat {
        lat: deg(lat, 90.0, "latitude")?,
        lon: deg(lon, 180.0, "longitude")?,
    })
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
        0 => Err(anyhow!("{flag} is required with each clue")),
        k => Err(anyhow!(
            "{flag} given {k} times for {n} clues: give it once or once per clue"
        )),
    }
}

impl OperatorArgs {
    /// The layer these options describe (without its version), checked against the mission's grid.
    pub fn layer(&self, mission: &Mission) -> Result<Layer> {
        let grid = &mission.grid;
        if !self.clue.is_empty() || !self.radius_m.is_empty() {
            return self.lat_lon_clues(mission);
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
        let radii = per_clue(&self.radius_cells, n, "--radius-cells")?;
        clue_disks(grid, &self.clue_cells, &radii, &self.weight)
    }

    /// `--clue LAT,LON --radius-m M`: the clue disks on the mission's geo-referenced grid, each radius
    /// rounded up to whole cells (a clue is never narrower than asked).
    fn lat_lon_clues(&self, mission: &Mission) -> Result<Layer> {
        let Some(geo) = &mission.geo else {
            bail!(
                "--clue LAT,LON needs a geo-referenced map (a GeoTIFF --mission-heatmap), and the \
                 mission's has none: give --clue-cell X,Y --radius-cells R instead"
            );
        };
        let cell_m = mission.cell_m.unwrap_or_else(|| geo.cell_size_m().0);
        let n = self.clue.len();
        if n == 0 {
            bail!("--radius-m is given without --clue LAT,LON");
        }
        let mut cells = Vec::with_capacity(n);
        for p in &self.clue {
            let (x, y) = geo.cell_of(*p).ok_or_else(|| {
                anyhow!(
                    "--clue {},{} lies outside the mission's map ({geo})",
                    p.lat,
                    p.lon
                )
            })?;
            cells.push(Cell::new(x, y));
        }
        let metres = per_clue(&self.radius_m, n, "--radius-m")?;
        let radii: Vec<u16> = metres
            .iter()
            .map(|m| (m / cell_m).ceil().min(4096.0) as u16)
            .collect();
        clue_disks(&mission.grid, &cells, &radii, &self.weight)
    }

    /// The update of `layer` at `version`, checked as a drone checks it, and its encoded size.
    pub fn update(grid: &Grid, layer: Layer, version: u64) -> Result<MapUpdate> {
        let u = MapUpdate {
            version,
            layer,
            signature: vec![],
        };
        MapLayer::new(grid, u.clone())
            .context("the update is no valid layer of the mission's map")?;
        Ok(u)
    }
}

/// The clue disks at `cells` with `radii`, and `weights` once or once per clue, each on the grid.
fn clue_disks(grid: &Grid, cells: &[Cell], radii: &[u16], weights: &[f32]) -> Result<Layer> {
    let n = cells.len();
    if n > MAX_CLUES {
        bail!(format!("{n} clues: at most {MAX_CLUES} per update"));
    }
    let weights = per_clue(weights, n, "--weight")?;
    let mut clues = Vec::with_capacity(cells.len());
    for ((c, r), w) in cells.iter().zip(radii).zip(weights) {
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
            radius: *r,
            weight: w,
        });
    }
    Ok(Layer::Clues(clues))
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        op: OperatorArgs,
    }

    fn layer_of(extra: &[&str]) -> (Mission, Result<Layer>) {
        let tif = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../benchmarks/field/feldberg-trail-64.tif"
        );
        let mut argv = vec![
            "op",
            "--connect",
            "tcp/127.0.0.1:1",
            "--mission-heatmap",
            tif,
        ];
        argv.extend_from_slice(extra);
        let cli = Cli::try_parse_from(argv).expect("valid options");
        let mission = cli.op.mission.load().expect("the bundled field map loads");
        let layer = cli.op.layer(&mission);
        (mission, layer)
    }

    #[test]
    fn a_lat_lon_clue_lands_on_the_cell_holding_it_with_its_radius_rounded_up() {
        let (mission, _) =
            layer_of(&["--clue-cell", "0,0", "--radius-cells", "1", "--weight", "2"]);
        let geo = mission.geo.expect("a GeoTIFF has a geo-reference");
        let cell_m = mission.cell_m.expect("and a cell size");
        let p = geo.cell_centre(20, 11).expect("on the grid");
        let at = format!("{},{}", p.lat, p.lon);
        let radius = format!("{}", 2.5 * cell_m);
        let (_, layer) = layer_of(&["--clue", &at, "--radius-m", &radius, "--weight", "5"]);
        match layer.expect("a clue on the map") {
            Layer::Clues(c) => {
                assert_eq!(c.len(), 1);
                assert_eq!((c[0].x, c[0].y, c[0].radius, c[0].weight), (20, 11, 3, 5.0));
            }
            other => panic!("clues expected, got {other:?}"),
        }
        let (_, off) = layer_of(&["--clue", "0,0", "--radius-m", "100", "--weight", "5"]);
        let err = off
            .expect_err("the equator is not in the Black Forest")
            .to_string();
        assert!(err.contains("outside the mission's map"), "{err}");
    }
}

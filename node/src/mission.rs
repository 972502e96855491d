//! What every drone of one mission must agree on: map, policy, parameters, and the fingerprint over them.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Result, bail};
use clap::Args;
use coordinator_free::battery::{BatteryConfig, ReturnRule};
use coordinator_free::detection::Detection;
use coordinator_free::drone::mission_fingerprint;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::heatmap::GridSpec;
use coordinator_free::policy::Policy;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use swarm_assets as bundled;
use swarm_files::geomap::{self, GeoOptions};
use swarm_geo::{GeoRef, Vehicle};

/// Mission options shared by `swarm-node run` and the lab's `launch`, `bench` and `inject`; every drone of a mission must get the same.
#[derive(Args, Clone, Debug)]
pub struct MissionArgs {
    /// Heatmap file (csv, npy, png, or a single-band GeoTIFF .tif in WGS84 or UTM); default: the bundled
    /// thesis map.
    #[arg(long, env = "SWARM_HEATMAP")]
    pub heatmap: Option<PathBuf>,
    /// Search-area polygon (.geojson or .kml, WGS84): cells outside it get zero likelihood, so no drone
    /// needs to search them (they may still be crossed). Needs a GeoTIFF --heatmap.
    #[arg(long, value_name = "FILE", env = "SWARM_AREA")]
    pub area: Option<PathBuf>,
    /// Cell side in metres (a sensor's footprint): a GeoTIFF is resampled to it; any other map is taken
    /// to have cells this big (for minutes in reports). 0.1 ..= 10000.
    #[arg(long, value_name = "M", value_parser = cell_metres, env = "SWARM_CELL_M")]
    pub cell_m: Option<f64>,
    /// Vehicle cruise speed, m/s (turns rounds into minutes), 0.1 ..= 100.
    #[arg(long, default_value_t = DEFAULT_SPEED_MPS, value_parser = speed, env = "SWARM_SPEED_MPS")]
    pub speed_mps: f64,
    /// Flight height above the take-off point, m (flight plans and exports), 1 ..= 10000.
    #[arg(long, default_value_t = DEFAULT_ALT_M, value_parser = altitude, env = "SWARM_ALT_M")]
    pub alt_m: f64,
    /// Q-table policy file; default: the bundled policy.
    #[arg(long, env = "SWARM_POLICY")]
    pub policy: Option<PathBuf>,
    /// Mission name: drones of different missions never mix.
    #[arg(long, default_value = "default", env = "SWARM_MISSION")]
    pub mission: String,
    /// Seed of the mission: picks the common spawn cell unless --spawn is given.
    #[arg(long, default_value_t = 1, env = "SWARM_SEED")]
    pub seed: u64,
    /// Common spawn cell X,Y (x east, y north); default: drawn from --seed.
    #[arg(long, value_name = "X,Y", env = "SWARM_SPAWN")]
    pub spawn: Option<Cell>,
    /// Found share that ends the mission.
    #[arg(long, default_value_t = 0.8, env = "SWARM_TARGET")]
    pub target: f64,
    /// Round cap; default: W*H rounds.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..), env = "SWARM_CAP_ROUNDS")]
    pub cap_rounds: Option<u32>,
    /// Battery capacity in moves; absent: no battery model.
    #[arg(long, value_name = "MOVES", value_parser = clap::value_parser!(u32).range(1..), env = "SWARM_BATTERY")]
    pub battery: Option<u32>,
    /// Rounds spent at home to recharge (with --battery).
    #[arg(
        long,
        value_name = "R",
        default_value_t = 10,
        requires = "battery",
        env = "SWARM_RECHARGE_ROUNDS"
    )]
    pub recharge_rounds: u32,
    /// When a drone heads home (with --battery): `threshold:PERCENT` or `safe[:MARGIN]`.
    #[arg(long, value_name = "RULE", default_value = "safe", value_parser = parse_rule, requires = "battery", env = "SWARM_RETURN_RULE")]
    pub return_rule: ReturnRule,
    /// Probability that one pass detects a survivor, in (0, 1]; below 1 searched cells keep their
    /// remaining probability and --target counts POS (docs/model.md section 13).
    #[arg(long, default_value = "1", env = "SWARM_POD")]
    pub pod: Detection,
    /// Spatial interest: each drone publishes its state and claims under its tile of T x T cells and
    /// hears those of its own tile and the 8 around it only; searched cells, digests and snapshots
    /// still reach every drone (docs/scale.md, "Spatial interest"). Absent: every drone hears all.
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u16).range(1..), env = "SWARM_TILE_CELLS")]
    pub tile_cells: Option<u16>,
}

fn parse_rule(s: &str) -> Result<ReturnRule, String> {
    s.parse()
}

/// Default `--speed-mps`: a survey multirotor's cruise.
pub const DEFAULT_SPEED_MPS: f64 = 10.0;
/// Default `--alt-m`: below the 120 m most rules allow, high enough to clear trees.
pub const DEFAULT_ALT_M: f64 = 60.0;

/// A finite number within `lo..=hi` (`unit` names it in the message).
pub fn number_within(s: &str, lo: f64, hi: f64, unit: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (lo..=hi).contains(&v) => Ok(v),
        _ => Err(format!(
            "{s:?} is not a number of {unit} within {lo}..={hi}"
        )),
    }
}

fn cell_metres(s: &str) -> Result<f64, String> {
    number_within(s, 0.1, 10_000.0, "metres")
}

fn speed(s: &str) -> Result<f64, String> {
    number_within(s, 0.1, 100.0, "metres per second")
}

fn altitude(s: &str) -> Result<f64, String> {
    number_within(s, 1.0, 10_000.0, "metres")
}

/// A loaded mission.
#[derive(Clone, Debug)]
pub struct Mission {
    /// The map.
    pub grid: Arc<Grid>,
    /// The policy (Q-table and its observation encoding).
    pub policy: Arc<Policy>,
    /// The fingerprint every message carries.
    pub fingerprint: u64,
    /// Where every drone starts.
    pub spawn: Cell,
    /// Round cap.
    pub cap_rounds: u32,
    /// Found share that ends the mission.
    pub target: f64,
    /// Battery, if modelled.
    pub battery: Option<BatteryConfig>,
    /// The probability that one pass detects a survivor.
    pub detection: Detection,
    /// The side of the tiles states and claims go out under, if the mission has tiles.
    pub tile_cells: Option<u16>,
    /// Where the map came from.
    pub heatmap_name: String,
    /// Where the policy came from.
    pub policy_name: String,
    /// Where the grid lies on the Earth (GeoTIFF maps).
    pub geo: Option<GeoRef>,
    /// A cell's side, metres, if known (from the geo-reference or --cell-m).
    pub cell_m: Option<f64>,
    /// Speed and flight height.
    pub vehicle: Vehicle,
}

impl Mission {
    /// Where a cell's centre is, as `lon,lat` (WGS84 degrees), or `-` for a map without a geo-reference.
    pub fn place(&self, c: Cell) -> String {
        match self.geo.as_ref().map(|g| g.cell_centre(c.x, c.y)) {
            Some(Ok(p)) => format!("{:.6},{:.6}", p.lon, p.lat),
            _ => "-".into(),
        }
    }

    /// Minutes `rounds` take, if a cell's size is known (a geo-referenced map or --cell-m).
    pub fn minutes(&self, rounds: f64) -> Option<f64> {
        self.cell_m.map(|m| self.vehicle.minutes(rounds, m))
    }
}

impl MissionArgs {
    /// Loads map and policy, checks the parameters, and computes the fingerprint.
    pub fn load(&self) -> Result<Mission> {
        let options = GeoOptions {
            spec: GridSpec::default(),
            area: self.area.as_deref(),
            cell_m: self.cell_m,
        };
        let (heatmap_name, map) = match &self.heatmap {
            Some(p) => (p.display().to_string(), geomap::load(p, &options)?),
            None if self.area.is_some() => bail!("--area needs a GeoTIFF --heatmap"),
            None => (
                bundled::HEATMAP_NAME.to_string(),
                geomap::GeoMap {
                    grid: bundled::heatmap(&GridSpec::default())?,
                    geo: None,
                    cell_m: self.cell_m,
                },
            ),
        };
        let grid = map.grid;
        let (policy_name, bytes) = match &self.policy {
            Some(p) => (p.display().to_string(), swarm_files::read(p)?),
            None => (
                bundled::POLICY_NAME.to_string(),
                bundled::POLICY_BYTES.to_vec(),
            ),
        };
        let (policy, meta) = Policy::from_bytes(&policy_name, &bytes)?;
        // A drone observes with claim guidance; a table trained on another guidance would see nonsense.
        if meta.training.guidance != coordinator_free::guidance::Guidance::Claims.name() {
            bail!(
                "{policy_name}: trained with {:?} guidance, but drones observe with claims guidance \
                 (train with `swarm-train train`, whose default rules are claims, or use the bundled policy)",
                meta.training.guidance
            );
        }
        if !(self.target > 0.0 && self.target <= 1.0) {
            bail!("--target must be within (0, 1] (got {})", self.target);
        }
        if grid.total_weight() <= 0.0 {
            bail!("{heatmap_name}: the map has no positive weight to search");
        }
        let spawn = match self.spawn {
            Some(c) if grid.contains(c) => c,
            Some(c) => bail!(
                "--spawn {},{} is off the {}x{} grid",
                c.x,
                c.y,
                grid.width(),
                grid.height()
            ),
            None => {
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.seed);
                grid.cell(rng.random_range(0..grid.len()))
            }
        };
        let cap = self.cap_rounds.unwrap_or(grid.len() as u32);
        let battery = self.battery_config();
        let mut params = format!(
            "mission={};spawn={},{};target={};cap={cap};battery={:?}",
            self.mission, spawn.x, spawn.y, self.target, battery
        );
        // Drones of different POD never mix; at P = 1 the fingerprint is what it always was.
        if !self.pod.is_certain() {
            params.push_str(&format!(";pod={}", self.pod));
        }
        // Drones with different geo-references never mix; without one the fingerprint is unchanged.
        if let Some(g) = &map.geo {
            params.push_str(&format!(";geo={}", g.fingerprint_text()));
        }
        // A tiled drone and a flat one would not hear each other's states: never one mission.
        if let Some(t) = self.tile_cells {
            params.push_str(&format!(";tiles={t}"));
        }
        let fingerprint = mission_fingerprint(&grid, &bytes, &params);
        Ok(Mission {
            grid: Arc::new(grid),
            policy: Arc::new(policy),
            fingerprint,
            spawn,
            cap_rounds: cap,
            target: self.target,
            battery,
            detection: self.pod,
            tile_cells: self.tile_cells,
            heatmap_name,
            policy_name,
            geo: map.geo,
            cell_m: map.cell_m,
            vehicle: self.vehicle(),
        })
    }

    /// The same options as command-line arguments, to hand to child processes.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = vec![
            "--mission".into(),
            self.mission.clone(),
            "--seed".into(),
            self.seed.to_string(),
            "--target".into(),
            self.target.to_string(),
        ];
        if let Some(h) = &self.heatmap {
            a.extend(["--heatmap".into(), h.display().to_string()]);
        }
        if let Some(p) = &self.area {
            a.extend(["--area".into(), p.display().to_string()]);
        }
        if let Some(m) = self.cell_m {
            a.extend(["--cell-m".into(), m.to_string()]);
        }
        // Only when set, so the drones' command lines stay as they were.
        if self.speed_mps != DEFAULT_SPEED_MPS {
            a.extend(["--speed-mps".into(), self.speed_mps.to_string()]);
        }
        if self.alt_m != DEFAULT_ALT_M {
            a.extend(["--alt-m".into(), self.alt_m.to_string()]);
        }
        if let Some(p) = &self.policy {
            a.extend(["--policy".into(), p.display().to_string()]);
        }
        if let Some(c) = self.spawn {
            a.extend(["--spawn".into(), format!("{},{}", c.x, c.y)]);
        }
        if let Some(c) = self.cap_rounds {
            a.extend(["--cap-rounds".into(), c.to_string()]);
        }
        if let Some(b) = self.battery {
            a.extend([
                "--battery".into(),
                b.to_string(),
                "--recharge-rounds".into(),
                self.recharge_rounds.to_string(),
                "--return-rule".into(),
                self.return_rule.to_string(),
            ]);
        }
        if !self.pod.is_certain() {
            a.extend(["--pod".into(), self.pod.to_string()]);
        }
        if let Some(t) = self.tile_cells {
            a.extend(["--tile-cells".into(), t.to_string()]);
        }
        a
    }

    /// The vehicle `--speed-mps` and `--alt-m` describe.
    pub fn vehicle(&self) -> Vehicle {
        Vehicle {
            speed_mps: self.speed_mps,
            alt_m: self.alt_m,
        }
    }

    /// The battery model the three battery options describe, if any.
    pub fn battery_config(&self) -> Option<BatteryConfig> {
        self.battery.map(|capacity| BatteryConfig {
            capacity,
            recharge_rounds: self.recharge_rounds,
            rule: self.return_rule,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        mission: MissionArgs,
    }

    fn mission(flags: &[&str]) -> MissionArgs {
        Cli::parse_from(std::iter::once("swarm-node").chain(flags.iter().copied())).mission
    }

    #[test]
    fn the_pod_keeps_missions_apart_and_p1_keeps_the_old_fingerprint() {
        let certain = mission(&[]).load().expect("bundled mission");
        let half_args = mission(&["--pod", "0.5"]);
        let half = half_args.load().expect("bundled mission");
        assert_ne!(certain.fingerprint, half.fingerprint);
        assert_eq!(half.detection.pod(), 0.5);
        // P = 1 hashes the parameters exactly as before there was a POD.
        let params = format!(
            "mission=default;spawn={},{};target=0.8;cap={};battery=None",
            certain.spawn.x, certain.spawn.y, certain.cap_rounds
        );
        let fp = mission_fingerprint(&certain.grid, bundled::POLICY_BYTES, &params);
        assert_eq!(certain.fingerprint, fp);
        // Child processes get the same POD.
        let args = half_args.to_args();
        let again: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_eq!(
            mission(&again).load().expect("again").fingerprint,
            half.fingerprint
        );
        assert!(!mission(&[]).to_args().contains(&"--pod".to_string()));
    }

    #[test]
    fn tiles_keep_missions_apart_and_reach_child_processes() {
        let flat = mission(&[]).load().expect("bundled mission");
        let tiled_args = mission(&["--tile-cells", "8"]);
        let tiled = tiled_args.load().expect("bundled mission");
        assert_ne!(flat.fingerprint, tiled.fingerprint);
        assert_eq!((flat.tile_cells, tiled.tile_cells), (None, Some(8)));
        let args = tiled_args.to_args();
        let again: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_eq!(
            mission(&again).load().expect("again").fingerprint,
            tiled.fingerprint
        );
        assert!(!mission(&[]).to_args().contains(&"--tile-cells".to_string()));
    }

    #[test]
    fn the_geo_reference_is_part_of_the_fingerprint() {
        let field = concat!(env!("CARGO_MANIFEST_DIR"), "/../benchmarks/field");
        let tif = format!("{field}/feldberg-trail-64.tif");
        let area = format!("{field}/sector.kml");
        let m = mission(&["--heatmap", &tif, "--area", &area])
            .load()
            .expect("the field map");
        let geo = m.geo.expect("a GeoTIFF has a geo-reference");
        assert_eq!(
            (geo.crs.epsg(), geo.width, m.cell_m),
            (32632, 64, Some(30.0))
        );
        let params = format!(
            "mission=default;spawn={},{};target=0.8;cap={};battery=None",
            m.spawn.x, m.spawn.y, m.cap_rounds
        );
        let without = mission_fingerprint(&m.grid, bundled::POLICY_BYTES, &params);
        let with = format!("{params};geo={}", geo.fingerprint_text());
        assert_eq!(
            m.fingerprint,
            mission_fingerprint(&m.grid, bundled::POLICY_BYTES, &with)
        );
        assert_ne!(
            m.fingerprint, without,
            "the same grid elsewhere is another mission"
        );
        // Resampled to 60 m cells: another grid and another reference.
        let coarse = mission(&["--heatmap", &tif, "--cell-m", "60"])
            .load()
            .expect("60 m");
        assert_eq!((coarse.grid.width(), coarse.cell_m), (32, Some(60.0)));
        assert_ne!(coarse.fingerprint, m.fingerprint);
        // Minutes: one diagonal of a 30 m cell at 10 m/s a round.
        assert!(
            (m.minutes(100.0).expect("a cell size") - 100.0 * 30.0 * 2f64.sqrt() / 600.0).abs()
                < 1e-9
        );
        assert!(mission(&[]).load().expect("bundled").minutes(1.0).is_none());
        // Children get the same geo options.
        let args = mission(&["--heatmap", &tif, "--area", &area, "--alt-m", "80"]).to_args();
        assert!(args.windows(2).any(|w| w == ["--area", area.as_str()]));
        assert!(args.windows(2).any(|w| w == ["--alt-m", "80"]));
        assert!(!mission(&[]).to_args().contains(&"--speed-mps".to_string()));
    }
}

//! `swarm-train`: train, evaluate and benchmark the drone swarm's Q-learning policy.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand, ValueEnum};
use coordinator_free::battery::{BatteryConfig, ReturnRule};
use coordinator_free::detection::Detection;
use coordinator_free::grid::Grid;
use coordinator_free::heatmap::{GridSpec, HeatmapError, Resample};
use coordinator_free::interest::Interest;
use coordinator_free::observation::Encoding;
use coordinator_free::policy::{Policy, PolicyError};
use coordinator_free::qtable::{QTableError, QTableMeta};
use swarm_assets as bundled;
use swarm_files::{FileError, heatmap};
use trainer::world::{Rules, Spawn};
use trainer::{bench, commands};

/// Train, evaluate and benchmark the drone swarm's shared Q-learning policy.
#[derive(Parser)]
#[command(
    name = "swarm-train",
    version,
    about = "Train, evaluate and benchmark the drone swarm's shared Q-learning policy",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a Q-table on one or more heatmaps and write it with a training-curve PNG and a JSON summary.
    Train(TrainArgs),
    /// Evaluate a planner (or all of them) over seeded episodes; prints a Markdown table.
    Eval(EvalArgs),
    /// Train then evaluate every planner on the bundled default heatmap (the thesis setting).
    Reproduce(ReproduceArgs),
    /// Measure training throughput and decision latency; prints JSON with --json.
    Bench(BenchArgs),
    /// Generate a procedural heatmap (ring, trail, river, peaks or mixed) as CSV.
    Generate(GenerateArgs),
    /// Every planner on every heatmap in a folder: a Markdown table, one PNG per map, JSON.
    Suite(SuiteArgs),
}

#[derive(Args)]
struct GenerateArgs {
    /// Kind of map: ring, trail, river, peaks or mixed.
    #[arg(long)]
    kind: trainer::generate::MapKind,
    /// Side of the square map in cells (4 up to the largest grid side).
    #[arg(long, default_value_t = 64, value_parser = map_side)]
    size: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output CSV.
    #[arg(long)]
    out: PathBuf,
    /// Also draw the map to this PNG.
    #[arg(long)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
struct SuiteArgs {
    /// Folder of heatmaps (.csv, .npy, .png), evaluated in name order.
    #[arg(long)]
    maps: PathBuf,
    /// Q-table for the learned planner (default: the bundled policy).
    #[arg(long)]
    policy: Option<PathBuf>,
    /// Drones per map, or auto (4 up to 32 cells a side, 8 up to 64, 16 beyond).
    #[arg(long, default_value = "auto")]
    agents: SuiteDrones,
    /// Episodes per planner and map.
    #[arg(long, default_value_t = 100, value_parser = at_least_one::<u32>)]
    episodes: u32,
    /// Random seed (docs/benchmarks.md's suite table used --seed 7).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/suite")]
    out: PathBuf,
    /// Probability that one pass detects a survivor, in (0, 1] (docs/model.md "Detection").
    #[arg(long, default_value = "1")]
    pod: Detection,
    /// Found share (POS under --pod) that counts as success, in (0, 1].
    #[arg(long, default_value_t = 0.8, value_parser = share)]
    target: f64,
    /// Round cap (default W*H rounds).
    #[arg(long, value_name = "N", value_parser = at_least_one::<u32>)]
    cap_rounds: Option<u32>,
    #[command(flatten)]
    map: MapArgs,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

/// `--agents` of the suite: a fixed swarm, or one sized to each map.
#[derive(Clone, Copy)]
enum SuiteDrones {
    Auto,
    Count(usize),
}

impl std::str::FromStr for SuiteDrones {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "auto" {
            return Ok(SuiteDrones::Auto);
        }
        at_least_one::<usize>(s)
            .map(SuiteDrones::Count)
            .map_err(|e| format!("{e}, or auto"))
    }
}

/// How heatmaps become grids.
#[derive(Args, Clone)]
struct MapArgs {
    /// Resize every heatmap to WxH cells (e.g. 30x30); default: keep the file's size.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    grid: Option<(usize, usize)>,
    /// Round weights to integers after rescaling to [0, 10] (seed mode, as the thesis).
    #[arg(long)]
    round: bool,
    /// Resampling used by --grid: bilinear (the thesis), area averaging, or auto (area when shrinking >= 2x).
    #[arg(long, value_enum, default_value_t = ResampleArg::Auto)]
    resample: ResampleArg,
}

/// The map on the Earth, the vehicle, and the exports (eval only).
#[derive(Args, Clone)]
struct FieldArgs {
    /// Search-area polygon (.geojson or .kml, WGS84): cells outside get zero likelihood, so no drone needs
    /// to search them. Needs a GeoTIFF --heatmap.
    #[arg(long, value_name = "FILE")]
    area: Option<PathBuf>,
    /// Cell side in metres: a GeoTIFF is resampled to it (instead of --grid); any other map is taken to
    /// have cells this big (for minutes). 0.1 ..= 10000.
    #[arg(long, value_name = "M", conflicts_with = "grid", value_parser = cell_metres)]
    cell_m: Option<f64>,
    /// Vehicle cruise speed, m/s (rounds become minutes), 0.1 ..= 100.
    #[arg(long, default_value_t = 10.0, value_parser = speed)]
    speed_mps: f64,
    /// Flight height above the take-off point, m (exports and flight plans), 1 ..= 10000.
    #[arg(long, default_value_t = 60.0, value_parser = altitude)]
    alt_m: f64,
    /// Write episode 0 of the first planner here, in WGS84: mission.geojson, mission.gpx, mission.kml,
    /// drone-<id>.plan (QGroundControl), georef.json and heatmap.csv (the grid flown, for the observer's
    /// --heatmap). Needs a GeoTIFF --heatmap.
    #[arg(long, value_name = "DIR")]
    export: Option<PathBuf>,
}

impl FieldArgs {
    fn vehicle(&self) -> swarm_geo::Vehicle {
        swarm_geo::Vehicle {
            speed_mps: self.speed_mps,
            alt_m: self.alt_m,
        }
    }
}

/// A finite number in `lo..=hi`.
fn within(s: &str, lo: f64, hi: f64) -> Result<f64, String> {
    number_in(
        s,
        |v| (lo..=hi).contains(&v),
        &format!("a number from {lo} to {hi}"),
    )
}

fn cell_metres(s: &str) -> Result<f64, String> {
    within(s, 0.1, 10_000.0)
}

fn speed(s: &str) -> Result<f64, String> {
    within(s, 0.1, 100.0)
}

fn altitude(s: &str) -> Result<f64, String> {
    within(s, 1.0, 10_000.0)
}

#[derive(Clone, Copy, ValueEnum)]
enum ResampleArg {
    Bilinear,
    Area,
    Auto,
}

impl MapArgs {
    fn spec(&self) -> GridSpec {
        GridSpec {
            size: self.grid,
            resample: match self.resample {
                ResampleArg::Bilinear => Resample::Bilinear,
                ResampleArg::Area => Resample::Area,
                ResampleArg::Auto => Resample::Auto,
            },
            round: self.round,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum Preset {
    /// The project's general policy: claim guidance, shaped reward, trained on generated maps.
    General,
}

#[derive(Args)]
struct TrainArgs {
    /// Use a preset (overrides the map, rules and learning flags): `general` is the shipped default policy.
    #[arg(long, value_enum)]
    preset: Option<Preset>,
    /// Heatmap to train on (.csv, .npy or .png); repeat to train across several. Default: the bundled map.
    #[arg(long, value_name = "FILE")]
    heatmap: Vec<PathBuf>,
    #[command(flatten)]
    map: MapArgs,
    /// Drones per episode.
    #[arg(long, default_value_t = 4, value_parser = at_least_one::<usize>)]
    agents: usize,
    /// Training episodes [default: 5000, or the preset's].
    #[arg(long, value_parser = at_least_one::<u64>)]
    episodes: Option<u64>,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Learning rate, in (0, 1].
    #[arg(long, default_value_t = 0.1, value_parser = unit_open_closed)]
    alpha: f32,
    /// Discount factor, in [0, 1] [default: 0 under claims (the shipped policy's), 0.9 under model and
    /// thesis-code (the thesis's)].
    #[arg(long, value_parser = unit_closed)]
    gamma: Option<f32>,
    /// Boltzmann inverse temperature, >= 0 [default: 1 under claims, 0.6 under model and thesis-code].
    #[arg(long, value_parser = non_negative)]
    beta: Option<f32>,
    /// POIs placed per map.
    #[arg(long, default_value_t = 6)]
    pois: usize,
    /// Spawn: together (all on one random cell), random (each its own), or X,Y.
    #[arg(long, default_value = "together")]
    spawn: Spawn,
    /// Moves per episode summed over the swarm (default W*H, the thesis code's 900 on 30x30).
    #[arg(long, value_name = "MOVES", value_parser = at_least_one::<u64>)]
    cap_moves: Option<u64>,
    /// Rules: claims (docs/model.md's round, claim guidance: what swarm-node flies), model (docs/model.md's
    /// round, seed-POI guidance) or thesis-code (seed mode: sequential turns, POIs never removed).
    #[arg(long, default_value = "claims")]
    rules: Rules,
    /// Observation encoding: seed-v1 (the thesis) or sym-v1 (folded onto one of the eight orientations)
    /// [default: sym-v1 under claims, seed-v1 under model and thesis-code; or the preset's].
    #[arg(long)]
    encoding: Option<Encoding>,
    /// Reward shaping: bonus per step toward the guidance point, >= 0 [default: 50 under claims, 0 (the
    /// thesis's reward) under model and thesis-code; or the preset's].
    #[arg(long, value_parser = non_negative)]
    shaping: Option<f32>,
    /// Probability that one pass detects a survivor, in (0, 1]: below 1 a searched cell keeps its
    /// remaining probability as its value and reward (docs/model.md "Detection").
    #[arg(long, default_value = "1")]
    pod: Detection,
    /// Output Q-table.
    #[arg(long, default_value = "policy.qtable")]
    out: PathBuf,
    /// Training-curve PNG (default: next to --out, .training.png).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// JSON summary (default: next to --out, .training.json).
    #[arg(long)]
    json: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

impl TrainArgs {
    /// The learning settings: the rules' defaults (or the preset's), then every flag given.
    fn config(&self) -> trainer::train::TrainConfig {
        let mut cfg = match self.preset {
            Some(Preset::General) => commands::general_preset(self.seed),
            None => trainer::train::TrainConfig {
                agents: self.agents,
                alpha: self.alpha,
                pois: self.pois,
                spawn: self.spawn,
                cap_moves: self.cap_moves,
                ..commands::rules_defaults(self.rules, self.seed)
            },
        };
        if self.preset.is_none() {
            cfg.gamma = self.gamma.unwrap_or(cfg.gamma);
            cfg.beta = self.beta.unwrap_or(cfg.beta);
        }
        cfg.episodes = self.episodes.unwrap_or(cfg.episodes);
        cfg.encoding = self.encoding.unwrap_or(cfg.encoding);
        cfg.shaping = self.shaping.unwrap_or(cfg.shaping);
        cfg.detection = self.pod;
        cfg
    }
}

#[derive(Args)]
struct EvalArgs {
    /// Q-table for the learned planner (default: the bundled policy).
    #[arg(long, value_name = "FILE")]
    policy: Option<PathBuf>,
    /// Heatmap to evaluate on (.csv, .npy, .png, or a single-band GeoTIFF .tif in WGS84 or UTM; default:
    /// the bundled map).
    #[arg(long, value_name = "FILE")]
    heatmap: Option<PathBuf>,
    #[command(flatten)]
    map: MapArgs,
    #[command(flatten)]
    field: FieldArgs,
    #[command(flatten)]
    episode: EpisodeArgs,
    /// Planner: learned, sweep, sweep-split, greedy, claim-greedy, random, sweep-spaced, or all (which
    /// adds sweep-spaced only below --pod 1).
    #[arg(long, default_value = "learned")]
    planner: String,
    /// Radio range in cells (Euclidean), 0 to 10000; 0 = unlimited. Above 0 the learned drones fly as
    /// DroneCores whose messages reach only drones within this range, so each drone's map and claims
    /// are its own (learned planner, claims rules, drones spawned together, no battery).
    #[arg(long, value_name = "R", default_value_t = 0.0, value_parser = radio_range)]
    radio_range: f64,
    /// Spatial interest: a drone hears the states and claims of peers within R cells (Euclidean) only,
    /// while searched cells still reach every drone; 0 = every peer's (full knowledge). Above 0 the
    /// learned drones fly as DroneCores, as under --radio-range (docs/scale.md, "Spatial interest").
    #[arg(long, value_name = "R", default_value_t = 0.0, value_parser = radio_range, conflicts_with = "tile_cells")]
    interest_radius: f64,
    /// Spatial interest as the drones' key expressions do it (`swarm-node run --tile-cells`): a drone
    /// hears the states and claims of peers in its own tile of T x T cells and the 8 tiles around it
    /// only; searched cells still reach every drone. Absent: every peer's.
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u16).range(1..))]
    tile_cells: Option<u16>,
    /// Write the summary JSON here (an array with --planner all).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the found-per-round and trajectory figure here.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// How evaluation episodes are played: the swarm, the spawn, the target, the cap and the battery.
#[derive(Args, Clone)]
struct EpisodeArgs {
    /// Drones.
    #[arg(long, default_value_t = 4, value_parser = at_least_one::<usize>)]
    agents: usize,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 100, value_parser = at_least_one::<u32>)]
    episodes: u32,
    /// Random seed (episode e of every planner starts from the same spawn).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Found share that counts as mission success, in (0, 1].
    #[arg(long, default_value_t = 0.8, value_parser = share)]
    target: f64,
    /// Round cap (default W*H rounds).
    #[arg(long, value_name = "N", value_parser = at_least_one::<u32>)]
    cap_rounds: Option<u32>,
    /// Spawn: together, random, or X,Y.
    #[arg(long, default_value = "together")]
    spawn: Spawn,
    /// POIs placed.
    #[arg(long, default_value_t = 6)]
    pois: usize,
    /// Battery capacity in moves (default: no battery model).
    #[arg(long, value_name = "MOVES", value_parser = at_least_one::<u32>)]
    battery: Option<u32>,
    /// Rounds spent recharging at home.
    #[arg(long, value_name = "R", default_value_t = 10)]
    recharge_rounds: u32,
    /// When to fly home: threshold:PERCENT (the thesis: threshold:15) or safe[:MARGIN].
    #[arg(long, default_value = "safe")]
    return_rule: ReturnRule,
    /// Rules: claims (docs/model.md's round, claim guidance), model (docs/model.md's round, seed-POI
    /// guidance) or thesis-code (seed mode: sequential turns, POIs never removed). Default: the rules the
    /// policy was trained under.
    #[arg(long)]
    rules: Option<Rules>,
    /// Probability that one pass over the survivor's cell detects them, in (0, 1]; 1 is the original
    /// model, where the target and rounds to target count found weight (docs/model.md "Detection").
    #[arg(long, default_value = "1")]
    pod: Detection,
}

impl EpisodeArgs {
    fn config(&self) -> trainer::eval::EvalConfig {
        trainer::eval::EvalConfig {
            agents: self.agents,
            episodes: self.episodes,
            seed: self.seed,
            target: self.target,
            cap_rounds: self.cap_rounds,
            spawn: self.spawn,
            pois: self.pois,
            battery: self.battery.map(|capacity| BatteryConfig {
                capacity,
                recharge_rounds: self.recharge_rounds,
                rule: self.return_rule,
            }),
            rules: self.rules.unwrap_or_default(),
            detection: self.pod,
            radio_range: None,
            interest: None,
        }
    }
}

#[derive(Args)]
struct ReproduceArgs {
    /// Folder for the policy, plots and JSON.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Training episodes.
    #[arg(long, default_value_t = 5000, value_parser = at_least_one::<u64>)]
    episodes: u64,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 100, value_parser = at_least_one::<u32>)]
    eval_episodes: u32,
    /// Seed of both training and evaluation [default: training seed 1 and evaluation seed 7, the
    /// thesis table of docs/benchmarks.md].
    #[arg(long)]
    seed: Option<u64>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct BenchArgs {
    /// Print machine-readable JSON.
    #[arg(long)]
    json: bool,
    /// Training episodes to time.
    #[arg(long, default_value_t = 2000, value_parser = at_least_one::<u64>)]
    episodes: u64,
    /// Decisions to time.
    #[arg(long, default_value_t = 2_000_000, value_parser = at_least_one::<u64>)]
    decisions: u64,
    /// Probability of detection the timed training runs under, in (0, 1].
    #[arg(long, default_value = "1")]
    pod: Detection,
}

/// A whole number of at least 1 (drones, episodes, caps, batteries).
fn at_least_one<T>(s: &str) -> Result<T, String>
where
    T: std::str::FromStr + PartialOrd + From<u8>,
{
    match s.trim().parse::<T>() {
        Ok(n) if n >= T::from(1) => Ok(n),
        _ => Err("must be a whole number of at least 1".into()),
    }
}

/// A finite number parsed from `s` that `ok` accepts, or `what` as the complaint.
fn number_in<T>(s: &str, ok: impl Fn(f64) -> bool, what: &str) -> Result<T, String>
where
    T: std::str::FromStr + Into<f64> + Copy,
{
    match s.trim().parse::<T>() {
        Ok(v) if v.into().is_finite() && ok(v.into()) => Ok(v),
        _ => Err(format!("must be {what}")),
    }
}

/// A radio range in cells, in [0, 10000] (0: unlimited).
fn radio_range(s: &str) -> Result<f64, String> {
    number_in(
        s,
        |v| (0.0..=10_000.0).contains(&v),
        "a number of cells in [0, 10000] (0: unlimited)",
    )
}

/// A share of the map in (0, 1].
fn share(s: &str) -> Result<f64, String> {
    number_in(s, |v| v > 0.0 && v <= 1.0, "a number in (0, 1], e.g. 0.8")
}

/// A learning rate in (0, 1].
fn unit_open_closed(s: &str) -> Result<f32, String> {
    number_in(s, |v| v > 0.0 && v <= 1.0, "a number in (0, 1]")
}

/// A discount factor in [0, 1].
fn unit_closed(s: &str) -> Result<f32, String> {
    number_in(s, |v| (0.0..=1.0).contains(&v), "a number in [0, 1]")
}

/// A finite number >= 0.
fn non_negative(s: &str) -> Result<f32, String> {
    number_in(s, |v| v >= 0.0, "a finite number >= 0")
}

/// A generated map's side: big enough for every kind's features, small enough for a grid.
fn map_side(s: &str) -> Result<usize, String> {
    let max = coordinator_free::grid::MAX_SIDE;
    match s.trim().parse::<usize>() {
        Ok(n) if (4..=max).contains(&n) => Ok(n),
        _ => Err(format!("must be a whole number from 4 to {max}")),
    }
}

fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("grid size must be WxH, e.g. 30x30 (got {s:?})"))?;
    let side = |v: &str| match v.trim().parse::<usize>() {
        Ok(n) if (1..=coordinator_free::grid::MAX_SIDE).contains(&n) => Ok(n),
        _ => Err(format!(
            "grid side {v:?} must be a whole number from 1 to {}",
            coordinator_free::grid::MAX_SIDE
        )),
    };
    Ok((side(w)?, side(h)?))
}

/// Loads a heatmap (or the bundled one) as a grid.
fn load_map(path: Option<&Path>, map: &MapArgs) -> Result<(String, Grid), FileError> {
    match path {
        Some(p) => Ok((p.display().to_string(), heatmap::load_grid(p, &map.spec())?)),
        None => Ok((bundled::HEATMAP_NAME.into(), bundled::heatmap(&map.spec())?)),
    }
}

/// One line per planner with its rounds to target in minutes of flight, or the note why there are none.
fn minutes_lines(summaries: &[trainer::eval::EvalSummary]) -> String {
    if let Some(note) = summaries.first().and_then(|s| s.minutes_note.as_ref()) {
        return format!("\n{note}\n");
    }
    let mut out = String::from("\n");
    for s in summaries {
        match &s.minutes_to_target {
            Some(m) => out.push_str(&format!(
                "{}: minutes to target median {:.1}, mean {:.1}, p90 {:.1}\n",
                s.planner, m.median, m.mean, m.p90
            )),
            None => out.push_str(&format!("{}: minutes to target -\n", s.planner)),
        }
    }
    out
}

/// Loads a heatmap (or the bundled one) with its geo-reference, area mask and cell size.
fn load_geo_map(
    path: Option<&Path>,
    map: &MapArgs,
    field: &FieldArgs,
) -> Result<(String, swarm_files::geomap::GeoMap)> {
    let options = swarm_files::geomap::GeoOptions {
        spec: map.spec(),
        area: field.area.as_deref(),
        cell_m: field.cell_m,
    };
    match path {
        Some(p) => Ok((
            p.display().to_string(),
            swarm_files::geomap::load(p, &options)?,
        )),
        None if field.area.is_some() => {
            Err(UsageError("--area needs a GeoTIFF --heatmap".into()).into())
        }
        None => Ok((
            bundled::HEATMAP_NAME.into(),
            swarm_files::geomap::GeoMap {
                grid: bundled::heatmap(&map.spec())?,
                geo: None,
                cell_m: field.cell_m,
            },
        )),
    }
}

/// Loads a policy file, or the bundled one, checking it observes the way this build does.
fn load_policy(path: Option<&Path>) -> Result<(Policy, QTableMeta)> {
    Ok(match path {
        Some(p) => swarm_files::qtable::load_policy(p)?,
        None => bundled::policy()?,
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            // Bad input (a file the user gave) exits 2, like a usage error; anything else 1.
            let bad_input = e.chain().any(|c| {
                c.is::<FileError>()
                    || c.is::<HeatmapError>()
                    || c.is::<QTableError>()
                    || c.is::<PolicyError>()
                    || c.is::<UsageError>()
            });
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}

/// A command-line value that parses but makes no sense (reported with exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct UsageError(String);

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Train(a) => run_train(a)?,
        Command::Eval(a) => run_eval(a)?,
        Command::Reproduce(a) => run_reproduce(a)?,
        Command::Generate(a) => run_generate(a)?,
        Command::Suite(a) => run_suite(a)?,
        Command::Bench(a) => {
            let grid = bundled::heatmap(&GridSpec::default())?;
            let report = bench::run(&grid, a.episodes, a.decisions, a.pod);
            if a.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!("{report}");
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn run_train(a: TrainArgs) -> Result<()> {
    let named = if a.heatmap.is_empty() {
        vec![load_map(None, &a.map)?]
    } else {
        a.heatmap
            .iter()
            .map(|p| load_map(Some(p), &a.map))
            .collect::<Result<Vec<_>, _>>()?
    };
    check_spawn(&a.spawn, named.iter().map(|(n, g)| (n.as_str(), g)))?;
    let cfg = a.config();
    let maps = match a.preset {
        Some(Preset::General) => commands::general_training_maps(cfg.pois)?,
        None => named
            .into_iter()
            .map(|(name, grid)| trainer::train::TrainingMap::new(name, grid, cfg.pois))
            .collect(),
    };
    let outputs = commands::TrainOutputs {
        plot: a
            .plot
            .unwrap_or_else(|| with_suffix(&a.out, "training.png")),
        json: a
            .json
            .unwrap_or_else(|| with_suffix(&a.out, "training.json")),
        policy: a.out,
    };
    commands::train(maps, &cfg, &outputs, !a.quiet)?;
    let policy = outputs.policy.display();
    let fly = match cfg.rules.guidance {
        coordinator_free::guidance::Guidance::Claims => {
            format!(", fly it: swarm-lab launch --policy {policy}")
        }
        // swarm-node refuses seed-guided tables, so saying how to fly one would mislead.
        coordinator_free::guidance::Guidance::SeedPois => String::new(),
    };
    if !a.quiet {
        eprintln!("evaluate it: swarm-train eval --policy {policy}{fly}");
    }
    Ok(())
}

fn run_eval(a: EvalArgs) -> Result<()> {
    let mut cfg = a.episode.config();
    let (name, map) = load_geo_map(a.heatmap.as_deref(), &a.map, &a.field)?;
    if a.field.export.is_some() {
        trainer::field::check_exportable(map.geo.as_ref(), &name)
            .map_err(|e| UsageError(e.to_string()))?;
    }
    let grid = map.grid;
    check_spawn(&cfg.spawn, [(name.as_str(), &grid)])?;
    let names = planner_names(&a.planner, cfg.detection)?;
    cfg.radio_range = (a.radio_range > 0.0).then_some(a.radio_range);
    cfg.interest = match a.tile_cells {
        Some(t) => Some(Interest::Tiles(t)),
        None => (a.interest_radius > 0.0).then_some(Interest::Radius(a.interest_radius)),
    };
    let policy = if names.contains(&"learned") || a.policy.is_some() {
        let (table, meta) = load_policy(a.policy.as_deref())?;
        if a.episode.rules.is_none() {
            cfg.rules = commands::policy_rules(&meta);
        }
        let label = match &a.policy {
            Some(p) => file_name(p),
            None => bundled::POLICY_NAME.to_string(),
        };
        Some((table, label))
    } else {
        None
    };
    check_radio(&cfg, &names)?;
    let run = commands::EvalRun {
        heatmap: &name,
        grid: &grid,
        cfg: &cfg,
        planners: &names,
        policy: policy.as_ref().map(|(t, l)| (t, l.as_str())),
    };
    for path in a.json.iter().chain(&a.plot) {
        commands::create_parent(path)?;
    }
    let bar = commands::eval_bar(&run, !a.quiet);
    let mut summaries = commands::eval(&run, a.plot.as_deref(), &commands::Ticker::episodes(&bar))?;
    bar.finish_and_clear();
    for s in &mut summaries {
        trainer::field::add_minutes(s, map.geo.as_ref(), map.cell_m, a.field.vehicle());
    }
    if let (Some(dir), Some(geo)) = (&a.field.export, &map.geo) {
        let episode = trainer::field::ExportEpisode {
            planner: names[0],
            policy: run.policy.map(|(t, _)| t),
            grid: &grid,
            geo,
            cfg: &cfg,
            vehicle: a.field.vehicle(),
            heatmap: &name,
        };
        let written = trainer::field::export_episode(dir, &episode)?;
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        eprintln!("exported {}", names.join(", "));
    }
    print!("{}", commands::markdown_table(&summaries));
    print!("{}", minutes_lines(&summaries));
    if !cfg.detection.is_certain() {
        print!("\n{}", commands::pos_table(&summaries));
    }
    for s in &summaries {
        let range = s.radio_range.map(|r| format!("radio range {r} cells"));
        let limits: Vec<String> = range.into_iter().chain(s.interest.clone()).collect();
        if let Some(chases) = s.duplicate_chases_mean.filter(|_| !limits.is_empty()) {
            println!(
                "\n{}: {chases:.1} drone-rounds per episode spent chasing a target another drone \
                 also chased",
                limits.join(", interest ")
            );
        }
    }
    if let Some(path) = &a.json {
        if a.planner == "all" {
            commands::write_json(path, &summaries)?;
        } else {
            commands::write_json(path, &summaries[0])?;
        }
    }
    Ok(())
}

fn run_reproduce(a: ReproduceArgs) -> Result<()> {
    let map = MapArgs {
        grid: None,
        round: true,
        resample: ResampleArg::Auto,
    };
    let (name, grid) = load_map(None, &map)?;
    let seeds = match a.seed {
        Some(s) => (s, s),
        None => commands::REPRODUCE_SEEDS,
    };
    let run = commands::Reproduction {
        heatmap: &name,
        episodes: a.episodes,
        eval_episodes: a.eval_episodes,
        seeds,
    };
    commands::reproduce(&run, grid, &a.out, !a.quiet)
}

fn run_generate(a: GenerateArgs) -> Result<()> {
    let grid = trainer::generate::generate(a.kind, a.size, a.seed)?;
    commands::create_parent(&a.out)?;
    heatmap::write_csv(&grid, &a.out)?;
    let mut wrote = a.out.display().to_string();
    if let Some(plot) = &a.plot {
        let pois = coordinator_free::poi::place(
            &grid,
            grid.weights(),
            coordinator_free::poi::DEFAULT_COUNT,
        );
        let title = format!(
            "generated {} map, {}x{}, seed {} ({} POIs marked)",
            a.kind.name(),
            a.size,
            a.size,
            a.seed,
            pois.len()
        );
        trainer::plot::heatmap_figure(plot, &title, &grid, &pois)?;
        wrote = format!("{wrote} and {}", plot.display());
    }
    eprintln!("wrote {wrote}");
    Ok(())
}

fn run_suite(a: SuiteArgs) -> Result<()> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(&a.maps)
        .map_err(|e| UsageError(format!("{}: {e}", a.maps.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|x| x.to_str())
                .is_some_and(|x| ["csv", "npy", "png"].contains(&x.to_ascii_lowercase().as_str()))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(UsageError(format!(
            "{}: no .csv, .npy or .png heatmaps",
            a.maps.display()
        ))
        .into());
    }
    let maps = files
        .iter()
        .map(|p| load_map(Some(p), &a.map))
        .collect::<Result<Vec<_>, _>>()?;
    let (table, meta) = load_policy(a.policy.as_deref())?;
    let label = match &a.policy {
        Some(p) => file_name(p),
        None => bundled::POLICY_NAME.to_string(),
    };
    let base = trainer::eval::EvalConfig {
        episodes: a.episodes,
        seed: a.seed,
        rules: commands::policy_rules(&meta),
        detection: a.pod,
        target: a.target,
        cap_rounds: a.cap_rounds,
        ..Default::default()
    };
    let agents = match a.agents {
        SuiteDrones::Auto => None,
        SuiteDrones::Count(n) => Some(n),
    };
    let suite = commands::Suite {
        maps: &maps,
        agents,
        base: &base,
        policy: Some((&table, label.as_str())),
    };
    commands::suite(&suite, &a.out, !a.quiet)?;
    Ok(())
}

/// The last component of a path, for titles.
fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

fn planner_names(arg: &str, detection: Detection) -> Result<Vec<&'static str>> {
    if arg == "all" {
        return Ok(trainer::planner::all_names(detection));
    }
    match trainer::planner::known_name(arg) {
        Some(n) => Ok(vec![n]),
        None => Err(UsageError(format!(
            "unknown planner {arg:?}: use one of {}, {} or all",
            trainer::planner::NAMES.join(", "),
            trainer::planner::SPACED
        ))
        .into()),
    }
}

/// `--radio-range` models the learned drones as cores: refuses what they cannot fly yet.
fn check_radio(cfg: &trainer::eval::EvalConfig, planners: &[&str]) -> Result<()> {
    for name in planners {
        trainer::eval::check_radio(name, cfg).map_err(UsageError)?;
    }
    Ok(())
}

fn check_spawn<'a>(
    spawn: &Spawn,
    maps: impl IntoIterator<Item = (&'a str, &'a Grid)>,
) -> Result<()> {
    if let Spawn::At(c) = spawn {
        for (name, g) in maps {
            if !g.contains(*c) {
                return Err(UsageError(format!(
                    "--spawn {},{} is off the {}x{} grid of {name}",
                    c.x,
                    c.y,
                    g.width(),
                    g.height()
                ))
                .into());
            }
        }
    }
    Ok(())
}

/// `policy.qtable` + `training.png` -> `policy.training.png`.
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "policy".into());
    path.with_file_name(format!("{stem}.{suffix}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("30x20"), Ok((30, 20)));
        assert!(parse_size("30").is_err());
        assert!(parse_size("0x5").is_err());
        assert!(parse_size("ax5").is_err());
    }

    #[test]
    fn bundled_heatmap_is_the_thesis_default() {
        let (_, g) = load_map(
            None,
            &MapArgs {
                grid: None,
                round: true,
                resample: ResampleArg::Auto,
            },
        )
        .unwrap();
        assert_eq!(g.total_weight(), 691.0);
    }

    fn train_args(flags: &[&str]) -> TrainArgs {
        let argv = ["swarm-train", "train"]
            .into_iter()
            .chain(flags.iter().copied());
        match Cli::try_parse_from(argv).expect("flags parse").command {
            Command::Train(a) => a,
            _ => unreachable!("parsed a train command"),
        }
    }

    #[test]
    fn thesis_rules_keep_the_thesis_learning_settings() {
        for rules in ["thesis-code", "model"] {
            let cfg = train_args(&["--rules", rules]).config();
            let thesis = trainer::train::TrainConfig::default();
            assert_eq!(cfg.rules, rules.parse::<Rules>().expect("rules"));
            assert_eq!(
                (
                    cfg.episodes,
                    cfg.alpha,
                    cfg.gamma,
                    cfg.beta,
                    cfg.shaping,
                    cfg.encoding
                ),
                (
                    thesis.episodes,
                    thesis.alpha,
                    thesis.gamma,
                    thesis.beta,
                    thesis.shaping,
                    thesis.encoding
                ),
                "{rules}"
            );
        }
        // A flag still wins over the rules' default.
        assert_eq!(train_args(&["--gamma", "0.5"]).config().gamma, 0.5);
    }

    /// The first run of a new user: `swarm-train train` with no flag. A full 5000-episode run takes a
    /// few seconds in a release build but far longer in a debug one, so this trains 300 episodes with
    /// the same settings (which, measured, already evaluate at 100%), then checks what the drones
    /// check and what `eval` measures.
    #[test]
    fn no_flag_training_gives_a_policy_the_drones_fly() {
        let a = train_args(&[]);
        let mut cfg = a.config();
        assert_eq!(cfg.rules, Rules::CLAIMS);
        assert_eq!(cfg.encoding, Encoding::Symmetric);
        cfg.episodes = 300;
        let (name, grid) = load_map(None, &a.map).expect("bundled map");
        let maps = vec![trainer::train::TrainingMap::new(
            name.clone(),
            grid.clone(),
            cfg.pois,
        )];
        let dir = tempfile::tempdir().expect("temp dir");
        let outputs = commands::TrainOutputs {
            policy: dir.path().join("p.qtable"),
            plot: dir.path().join("p.png"),
            json: dir.path().join("p.json"),
        };
        commands::train(maps, &cfg, &outputs, false).expect("trained");
        let bytes = std::fs::read(&outputs.policy).expect("written");
        let (policy, meta) = Policy::from_bytes("p.qtable", &bytes).expect("loads");
        // swarm-node refuses any table not trained with the guidance its drones observe with.
        assert_eq!(
            meta.training.guidance,
            coordinator_free::guidance::Guidance::Claims.name()
        );
        let eval = match Cli::try_parse_from(["swarm-train", "eval", "--episodes", "40"])
            .expect("eval parses")
            .command
        {
            Command::Eval(e) => e,
            _ => unreachable!("parsed an eval command"),
        };
        let eval_cfg = trainer::eval::EvalConfig {
            rules: commands::policy_rules(&meta),
            ..eval.episode.config()
        };
        let run = commands::EvalRun {
            heatmap: &name,
            grid: &grid,
            cfg: &eval_cfg,
            planners: &["learned"],
            policy: Some((&policy, "p.qtable")),
        };
        let bar = indicatif::ProgressBar::hidden();
        let summary =
            commands::eval(&run, None, &commands::Ticker::episodes(&bar)).expect("evaluated");
        assert!(
            summary[0].success_rate >= 0.95,
            "success {}",
            summary[0].success_rate
        );
    }
}

//! `swarm-train`: train, evaluate and benchmark the drone swarm's Q-learning policy.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand, ValueEnum};
use coordinator_free::battery::{BatteryConfig, ReturnRule};
use coordinator_free::grid::Grid;
use coordinator_free::heatmap::{GridSpec, HeatmapError, Resample};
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
    /// Side of the square map in cells.
    #[arg(long, default_value_t = 64)]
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
    agents: String,
    /// Episodes per planner and map.
    #[arg(long, default_value_t = 100)]
    episodes: u32,
    /// Random seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/suite")]
    out: PathBuf,
    #[command(flatten)]
    map: MapArgs,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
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
    #[arg(long, default_value_t = 4)]
    agents: usize,
    /// Training episodes [default: 5000, or the preset's].
    #[arg(long)]
    episodes: Option<u64>,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Learning rate.
    #[arg(long, default_value_t = 0.1)]
    alpha: f32,
    /// Discount factor.
    #[arg(long, default_value_t = 0.9)]
    gamma: f32,
    /// Boltzmann inverse temperature.
    #[arg(long, default_value_t = 0.6)]
    beta: f32,
    /// POIs placed per map.
    #[arg(long, default_value_t = 6)]
    pois: usize,
    /// Spawn: together (all on one random cell), random (each its own), or X,Y.
    #[arg(long, default_value = "together")]
    spawn: Spawn,
    /// Moves per episode summed over the swarm (default W*H, the thesis code's 900 on 30x30).
    #[arg(long)]
    cap_moves: Option<u64>,
    /// Rules: model (MODEL.md), thesis-code (seed mode: sequential turns, POIs never removed) or claims
    /// (MODEL.md's round, claim guidance).
    #[arg(long, default_value = "model")]
    rules: Rules,
    /// Observation encoding: seed-v1 (the thesis) or sym-v1 (folded onto one of the eight orientations)
    /// [default: seed-v1, or the preset's].
    #[arg(long)]
    encoding: Option<Encoding>,
    /// Reward shaping: bonus per step toward the guidance point [default: 0 (the thesis's reward), or
    /// the preset's].
    #[arg(long)]
    shaping: Option<f32>,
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

#[derive(Args)]
struct EvalArgs {
    /// Q-table for the learned planner (default: the bundled policy).
    #[arg(long, value_name = "FILE")]
    policy: Option<PathBuf>,
    /// Heatmap to evaluate on (default: the bundled map).
    #[arg(long, value_name = "FILE")]
    heatmap: Option<PathBuf>,
    #[command(flatten)]
    map: MapArgs,
    #[command(flatten)]
    mission: MissionArgs,
    /// Planner: learned, sweep, sweep-split, greedy, claim-greedy, random, or all.
    #[arg(long, default_value = "learned")]
    planner: String,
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

/// Mission parameters shared by evaluation commands.
#[derive(Args, Clone)]
struct MissionArgs {
    /// Drones.
    #[arg(long, default_value_t = 4)]
    agents: usize,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 100)]
    episodes: u32,
    /// Random seed (episode e of every planner starts from the same spawn).
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Found share that counts as mission success.
    #[arg(long, default_value_t = 0.8)]
    target: f64,
    /// Round cap (default W*H rounds).
    #[arg(long)]
    cap_rounds: Option<u32>,
    /// Spawn: together, random, or X,Y.
    #[arg(long, default_value = "together")]
    spawn: Spawn,
    /// POIs placed.
    #[arg(long, default_value_t = 6)]
    pois: usize,
    /// Battery capacity in moves (default: no battery model).
    #[arg(long, value_name = "MOVES")]
    battery: Option<u32>,
    /// Rounds spent recharging at home.
    #[arg(long, default_value_t = 10)]
    recharge_rounds: u32,
    /// When to fly home: threshold:PERCENT (the thesis: threshold:15) or safe[:MARGIN].
    #[arg(long, default_value = "safe")]
    return_rule: ReturnRule,
    /// Rules: model (MODEL.md), thesis-code (seed mode: sequential turns, POIs never removed) or claims
    /// (MODEL.md's round, claim guidance). Default: the rules the policy was trained under.
    #[arg(long)]
    rules: Option<Rules>,
}

impl MissionArgs {
    fn config(&self) -> Result<trainer::eval::EvalConfig> {
        anyhow::ensure!(self.agents >= 1, "--agents must be at least 1");
        anyhow::ensure!(self.episodes >= 1, "--episodes must be at least 1");
        anyhow::ensure!(
            self.target > 0.0 && self.target <= 1.0,
            "--target must be in (0, 1]"
        );
        Ok(trainer::eval::EvalConfig {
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
        })
    }
}

#[derive(Args)]
struct ReproduceArgs {
    /// Folder for the policy, plots and JSON.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Training episodes.
    #[arg(long, default_value_t = 5000)]
    episodes: u64,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 100)]
    eval_episodes: u32,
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
    #[arg(long, default_value_t = 2000)]
    episodes: u64,
    /// Decisions to time.
    #[arg(long, default_value_t = 2_000_000)]
    decisions: u64,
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
        Command::Train(a) => {
            if a.agents == 0 || a.episodes == Some(0) {
                return Err(UsageError("--agents and --episodes must be at least 1".into()).into());
            }
            let named = if a.heatmap.is_empty() {
                vec![load_map(None, &a.map)?]
            } else {
                a.heatmap
                    .iter()
                    .map(|p| load_map(Some(p), &a.map))
                    .collect::<Result<Vec<_>, _>>()?
            };
            check_spawn(&a.spawn, named.iter().map(|(n, g)| (n.as_str(), g)))?;
            let mut cfg = trainer::train::TrainConfig {
                episodes: a.episodes.unwrap_or(5000),
                agents: a.agents,
                alpha: a.alpha,
                gamma: a.gamma,
                beta: a.beta,
                pois: a.pois,
                spawn: a.spawn,
                seed: a.seed,
                cap_moves: a.cap_moves,
                rules: a.rules,
                shaping: a.shaping.unwrap_or(0.0),
                encoding: a.encoding.unwrap_or_default(),
            };
            let maps = match a.preset {
                Some(Preset::General) => {
                    cfg = commands::general_preset(a.seed);
                    cfg.episodes = a.episodes.unwrap_or(cfg.episodes);
                    cfg.encoding = a.encoding.unwrap_or(cfg.encoding);
                    cfg.shaping = a.shaping.unwrap_or(cfg.shaping);
                    commands::general_training_maps(cfg.pois)?
                }
                None => named
                    .into_iter()
                    .map(|(name, grid)| trainer::train::TrainingMap::new(name, grid, cfg.pois))
                    .collect(),
            };
            let plot = a
                .plot
                .unwrap_or_else(|| with_suffix(&a.out, "training.png"));
            let json = a
                .json
                .unwrap_or_else(|| with_suffix(&a.out, "training.json"));
            commands::train(maps, &cfg, &a.out, &plot, &json, !a.quiet)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Eval(a) => {
            let cfg = a.mission.config().map_err(|e| UsageError(e.to_string()))?;
            let (name, grid) = load_map(a.heatmap.as_deref(), &a.map)?;
            check_spawn(&cfg.spawn, [(name.as_str(), &grid)])?;
            let names = planner_names(&a.planner)?;
            let mut cfg = cfg;
            let table = if names.contains(&"learned") || a.policy.is_some() {
                let (table, meta) = load_policy(a.policy.as_deref())?;
                if a.mission.rules.is_none() {
                    cfg.rules = commands::policy_rules(&meta);
                }
                Some(table)
            } else {
                None
            };
            let summaries = commands::eval(
                &name,
                &grid,
                &cfg,
                &names,
                table.as_ref(),
                a.plot.as_deref(),
                !a.quiet,
            )?;
            print!("{}", commands::markdown_table(&summaries));
            if let Some(path) = &a.json {
                if a.planner == "all" {
                    commands::write_json(path, &summaries)?;
                } else {
                    commands::write_json(path, &summaries[0])?;
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Reproduce(a) => {
            let map = MapArgs {
                grid: None,
                round: true,
                resample: ResampleArg::Auto,
            };
            let (name, grid) = load_map(None, &map)?;
            commands::reproduce(&name, grid, &a.out, a.episodes, a.eval_episodes, !a.quiet)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Generate(a) => {
            if !(4..=coordinator_free::grid::MAX_SIDE).contains(&a.size) {
                return Err(UsageError(format!(
                    "--size must be 4..={}",
                    coordinator_free::grid::MAX_SIDE
                ))
                .into());
            }
            let grid = trainer::generate::generate(a.kind, a.size, a.seed)?;
            if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)?;
            }
            heatmap::write_csv(&grid, &a.out)?;
            if let Some(plot) = &a.plot {
                let pois = coordinator_free::poi::place(
                    &grid,
                    grid.weights(),
                    coordinator_free::poi::DEFAULT_COUNT,
                );
                let title = format!("{} {}x{} seed {}", a.kind.name(), a.size, a.size, a.seed);
                trainer::plot::heatmap_figure(plot, &title, &grid, &pois)?;
            }
            eprintln!("wrote {}", a.out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Suite(a) => {
            if a.episodes == 0 {
                return Err(UsageError("--episodes must be at least 1".into()).into());
            }
            let agents = match a.agents.as_str() {
                "auto" => None,
                n => match n.parse::<usize>() {
                    Ok(k) if k >= 1 => Some(k),
                    _ => {
                        return Err(UsageError(format!(
                            "--agents must be a whole number >= 1 or auto (got {n:?})"
                        ))
                        .into());
                    }
                },
            };
            let mut files: Vec<PathBuf> = std::fs::read_dir(&a.maps)
                .map_err(|e| UsageError(format!("{}: {e}", a.maps.display())))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.extension().and_then(|x| x.to_str()).is_some_and(|x| {
                        ["csv", "npy", "png"].contains(&x.to_ascii_lowercase().as_str())
                    })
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
            let base = trainer::eval::EvalConfig {
                episodes: a.episodes,
                seed: a.seed,
                rules: commands::policy_rules(&meta),
                ..Default::default()
            };
            commands::suite(&maps, agents, &base, Some(&table), &a.out, !a.quiet)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(a) => {
            let grid = bundled::heatmap(&GridSpec::default())?;
            let report = bench::run(&grid, a.episodes, a.decisions);
            if a.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!("{report}");
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn planner_names(arg: &str) -> Result<Vec<&'static str>> {
    if arg == "all" {
        return Ok(trainer::planner::NAMES.to_vec());
    }
    match trainer::planner::NAMES.iter().find(|&&n| n == arg) {
        Some(&n) => Ok(vec![n]),
        None => Err(UsageError(format!(
            "unknown planner {arg:?}: use one of {} or all",
            trainer::planner::NAMES.join(", ")
        ))
        .into()),
    }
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
}

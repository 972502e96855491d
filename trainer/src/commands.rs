//! The work behind each `swarm-train` subcommand, kept out of `main.rs` so it can be tested.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use coordinator_free::grid::Grid;
use coordinator_free::observation::Encoding;
use coordinator_free::poi;
use coordinator_free::policy::Policy;
use coordinator_free::qtable::{Hyperparameters, QTable, QTableMeta, TrainingInfo};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::eval::{self, EvalConfig, EvalSummary};
use crate::planner;
use crate::plot::{self, FoundCurve, TrajectoryView};
use crate::train::{self, EpisodeStats, TrainConfig, TrainingMap};
use crate::world::Rules;

/// A progress bar on stderr, hidden when `show` is false or stderr is not a terminal.
fn progress(len: u64, show: bool, template: &str) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    write_atomic(path, text.as_bytes())
}

/// Writes a file through a temp file + rename, so a failure never leaves half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    swarm_files::atomic_file::write(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// The JSON summary written next to a trained table.
#[derive(Serialize)]
struct TrainingSummary<'a> {
    policy: String,
    heatmaps: Vec<&'a str>,
    episodes: u64,
    agents: usize,
    seed: u64,
    alpha: f32,
    gamma: f32,
    beta: f32,
    pois: usize,
    spawn: String,
    rules: String,
    observations_seen: usize,
    seconds: f64,
    episodes_per_second: f64,
    moves_per_second: f64,
    found_last_100_mean: f64,
    reward_last_100_mean: f64,
}

/// Trains a table on `maps` and writes it, its training curve and its JSON summary.
pub fn train(
    maps: Vec<TrainingMap>,
    cfg: &TrainConfig,
    out: &Path,
    plot_path: &Path,
    json_path: &Path,
    show_progress: bool,
) -> Result<Policy> {
    let names: Vec<String> = maps.iter().map(|m| m.name.clone()).collect();
    let bar = progress(
        cfg.episodes,
        show_progress,
        "training {bar:40} {pos}/{len} episodes  {per_sec}  eta {eta}  {msg}",
    );
    let mut table = QTable::new();
    let started = Instant::now();
    let mut recent = 0.0f64;
    let history = train::train(&maps, cfg, &mut table, |e, s: &EpisodeStats| {
        recent = if e == 0 {
            s.found
        } else {
            recent * 0.98 + s.found * 0.02
        };
        if e % 64 == 0 || e + 1 == cfg.episodes {
            bar.set_position(e + 1);
            bar.set_message(format!("found {:.1}% (moving avg)", recent * 100.0));
        }
    });
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let moves: u64 = history.iter().map(|s| s.moves).sum();
    let meta = QTableMeta {
        encoding: cfg.encoding.name().into(),
        hyperparameters: Hyperparameters {
            alpha: cfg.alpha as f64,
            gamma: cfg.gamma as f64,
            beta: cfg.beta as f64,
        },
        training: TrainingInfo {
            episodes: cfg.episodes,
            agents: cfg.agents,
            seed: cfg.seed,
            heatmaps: names.clone(),
            guidance: cfg.rules.guidance.to_string(),
            spawn: cfg.spawn.to_string(),
            writer: format!("swarm-train {}", env!("CARGO_PKG_VERSION")),
            notes: serde_json::json!({
                "pois": cfg.pois,
                "cap_moves": cfg.cap_moves,
                "rules": cfg.rules.to_string(),
                "shaping": cfg.shaping,
            }),
        },
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    swarm_files::qtable::save(&table, &meta, out)?;
    let found: Vec<f64> = history.iter().map(|s| s.found).collect();
    let reward: Vec<f64> = history.iter().map(|s| s.reward).collect();
    let tail = |v: &[f64]| {
        let t = &v[v.len().saturating_sub(100)..];
        t.iter().sum::<f64>() / t.len().max(1) as f64
    };
    let summary = TrainingSummary {
        policy: out.display().to_string(),
        heatmaps: names.iter().map(String::as_str).collect(),
        episodes: cfg.episodes,
        agents: cfg.agents,
        seed: cfg.seed,
        alpha: cfg.alpha,
        gamma: cfg.gamma,
        beta: cfg.beta,
        pois: cfg.pois,
        spawn: cfg.spawn.to_string(),
        rules: cfg.rules.to_string(),
        observations_seen: table.len(),
        seconds,
        episodes_per_second: cfg.episodes as f64 / seconds,
        moves_per_second: moves as f64 / seconds,
        found_last_100_mean: tail(&found),
        reward_last_100_mean: tail(&reward),
    };
    write_json(json_path, &summary)?;
    let title = format!(
        "Q-learning, {} agents, {} episodes",
        cfg.agents, cfg.episodes
    );
    let window = (cfg.episodes as usize / 50).clamp(1, 200);
    plot::training_figure(plot_path, &title, &found, &reward, window)?;
    eprintln!(
        "trained {} episodes in {:.1} s ({:.0} episodes/s, {:.0} moves/s), {} observations; wrote {}, {}, {}",
        cfg.episodes,
        seconds,
        summary.episodes_per_second,
        summary.moves_per_second,
        table.len(),
        out.display(),
        plot_path.display(),
        json_path.display()
    );
    Ok(Policy {
        table,
        encoding: cfg.encoding,
    })
}

/// Evaluates each named planner on the same episodes; writes the figure when asked.
pub fn eval(
    heatmap: &str,
    grid: &Grid,
    cfg: &EvalConfig,
    names: &[&str],
    table: Option<&Policy>,
    plot_path: Option<&Path>,
    show_progress: bool,
) -> Result<Vec<EvalSummary>> {
    let pois = poi::place(grid, grid.weights(), cfg.pois);
    let bar = progress(
        cfg.episodes as u64 * names.len() as u64,
        show_progress,
        "evaluating {bar:40} {pos}/{len} episodes  {msg}",
    );
    let mut summaries = Vec::with_capacity(names.len());
    let mut curves = Vec::with_capacity(names.len());
    let mut first_paths: Option<(String, Vec<Vec<coordinator_free::grid::Cell>>)> = None;
    for &name in names {
        bar.set_message(name.to_string());
        let results = eval::run_episodes(grid, &pois, name, table, cfg, &|| bar.inc(1))
            .map_err(anyhow::Error::msg)?;
        let (median, low, high) = eval::found_bands(&results);
        curves.push(FoundCurve {
            label: name.to_string(),
            median,
            low,
            high,
        });
        if first_paths.is_none()
            && let Some(paths) = results.first().and_then(|r| r.paths.clone())
        {
            first_paths = Some((name.to_string(), paths));
        }
        summaries.push(eval::summarize(name, heatmap, grid, cfg, &results));
    }
    bar.finish_and_clear();
    if let Some(path) = plot_path {
        let (who, paths) = first_paths.unwrap_or_default();
        let view = TrajectoryView {
            grid,
            paths,
            // Static POIs only guide under seed guidance; under claims they would mislead.
            pois: match cfg.rules.guidance {
                coordinator_free::guidance::Guidance::SeedPois => pois.clone(),
                coordinator_free::guidance::Guidance::Claims => Vec::new(),
            },
            title: format!("episode 0 trajectories ({who})"),
        };
        let title = format!(
            "{heatmap}: {} drones, {} episodes, spawn {}",
            cfg.agents, cfg.episodes, cfg.spawn
        );
        plot::eval_figure(path, &title, &curves, cfg.target, &view)?;
    }
    Ok(summaries)
}

/// Formats an optional number with `digits` decimals, "-" when absent.
fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

/// A Markdown table of evaluation summaries.
pub fn markdown_table(summaries: &[EvalSummary]) -> String {
    let mut s = String::from(
        "| planner | success | median rounds | mean | p90 | oracle | x oracle | reach bound | x reach | found at end | revisits | overlap | battery deaths |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for e in summaries {
        let r = e.rounds_to_target.as_ref();
        s.push_str(&format!(
            "| {} | {:.0}% | {} | {} | {} | {} | {} | {} | {} | {:.1}% | {:.1} | {:.1} | {} |\n",
            e.planner,
            e.success_rate * 100.0,
            opt(r.map(|r| r.median), 1),
            opt(r.map(|r| r.mean), 1),
            opt(r.map(|r| r.p90), 0),
            e.oracle_rounds,
            opt(e.median_over_oracle, 2),
            e.reach_bound_rounds,
            opt(e.median_over_reach_bound, 2),
            e.found_at_cap_mean * 100.0,
            e.revisits_mean,
            e.overlap_mean,
            e.battery_deaths
        ));
    }
    s
}

/// The thesis experiment on the bundled map, under the thesis code's rules (seed mode) and MODEL.md's:
/// train the learned policy, then evaluate it and every baseline on the same episodes.
pub fn reproduce(
    heatmap: &str,
    grid: Grid,
    out: &Path,
    episodes: u64,
    eval_episodes: u32,
    show_progress: bool,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut all = Vec::new();
    for (tag, rules) in [("seed", Rules::THESIS_CODE), ("model", Rules::default())] {
        let cfg = TrainConfig {
            episodes,
            rules,
            ..TrainConfig::default()
        };
        let policy = out.join(format!("{tag}.qtable"));
        let table = train(
            vec![TrainingMap::new(
                heatmap.to_string(),
                grid.clone(),
                cfg.pois,
            )],
            &cfg,
            &policy,
            &out.join(format!("{tag}.training.png")),
            &out.join(format!("{tag}.training.json")),
            show_progress,
        )?;
        let eval_cfg = EvalConfig {
            episodes: eval_episodes,
            rules,
            ..EvalConfig::default()
        };
        let plot_path = out.join(format!("{tag}.eval.png"));
        let summaries = eval(
            heatmap,
            &grid,
            &eval_cfg,
            &planner::NAMES,
            Some(&table),
            Some(&plot_path),
            show_progress,
        )?;
        println!(
            "\n{heatmap}, rules {rules}, {} drones spawned together, {episodes} training episodes, {eval_episodes} evaluation episodes\n",
            eval_cfg.agents
        );
        print!("{}", markdown_table(&summaries));
        all.extend(summaries);
    }
    let json_path = out.join("eval.json");
    write_json(&json_path, &all)?;
    println!(
        "\nthesis (its own code, measured): learned 73% success, median 113 rounds; oracle bound 46"
    );
    println!(
        "wrote {} (policies, training curves, eval figures, {})",
        out.display(),
        json_path.display()
    );
    Ok(())
}

/// The rules a table was trained under (recorded in its header), so evaluation plays by the same ones.
pub fn policy_rules(meta: &QTableMeta) -> Rules {
    meta.training
        .notes
        .get("rules")
        .and_then(|r| r.as_str())
        .and_then(|r| r.parse().ok())
        .unwrap_or_default()
}

/// Drones for a map in the suite: 4 up to 32 cells a side, 8 up to 64, then 16.
pub fn auto_agents(grid: &Grid) -> usize {
    match grid.width().max(grid.height()) {
        0..=32 => 4,
        33..=64 => 8,
        _ => 16,
    }
}

/// One row of the suite table.
#[derive(Serialize)]
pub struct SuiteRow {
    /// Map file name.
    pub map: String,
    /// Its evaluation summary.
    #[serde(flatten)]
    pub summary: EvalSummary,
    /// Median rounds over claim-greedy's median on the same episodes.
    pub median_over_claim_greedy: Option<f64>,
}

/// Every planner on every map of a folder: prints and writes a Markdown table, one PNG per map and JSON.
pub fn suite(
    maps: &[(String, Grid)],
    agents: Option<usize>,
    base: &EvalConfig,
    table: Option<&Policy>,
    out: &Path,
    show_progress: bool,
) -> Result<Vec<SuiteRow>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let names: Vec<&str> = planner::NAMES
        .iter()
        .copied()
        .filter(|&n| n != "learned" || table.is_some())
        .collect();
    let mut rows = Vec::new();
    for (name, grid) in maps {
        let cfg = EvalConfig {
            agents: agents.unwrap_or_else(|| auto_agents(grid)),
            ..base.clone()
        };
        let stem = Path::new(name)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| name.clone());
        let plot_path = out.join(format!("{stem}.png"));
        if show_progress {
            eprintln!(
                "{name}: {}x{}, {} drones",
                grid.width(),
                grid.height(),
                cfg.agents
            );
        }
        let summaries = eval(
            name,
            grid,
            &cfg,
            &names,
            table,
            Some(&plot_path),
            show_progress,
        )?;
        let reference = summaries
            .iter()
            .find(|s| s.planner == "claim-greedy")
            .and_then(|s| s.rounds_to_target.as_ref().map(|r| r.median));
        for s in summaries {
            let ratio = s
                .rounds_to_target
                .as_ref()
                .zip(reference)
                .map(|(r, c)| r.median / c);
            rows.push(SuiteRow {
                map: stem.clone(),
                summary: s,
                median_over_claim_greedy: ratio,
            });
        }
    }
    let md = suite_table(&rows);
    print!("{md}");
    write_atomic(&out.join("suite.md"), md.as_bytes())?;
    write_json(&out.join("suite.json"), &rows)?;
    Ok(rows)
}

/// The suite's Markdown table.
pub fn suite_table(rows: &[SuiteRow]) -> String {
    let mut s = String::from(
        "| map | size | drones | planner | success | median rounds | x oracle | x reach bound | x claim-greedy | revisits |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in rows {
        let e = &r.summary;
        s.push_str(&format!(
            "| {} | {}x{} | {} | {} | {:.0}% | {} | {} | {} | {} | {:.1} |\n",
            r.map,
            e.grid[0],
            e.grid[1],
            e.agents,
            e.planner,
            e.success_rate * 100.0,
            opt(e.rounds_to_target.as_ref().map(|r| r.median), 1),
            opt(e.median_over_oracle, 2),
            opt(e.median_over_reach_bound, 2),
            opt(r.median_over_claim_greedy, 2),
            e.revisits_mean
        ));
    }
    s
}

/// Learning settings of `--preset general`: claim guidance, a shaped reward and a short horizon, which
/// measured best (docs/benchmarks.md).
pub fn general_preset(seed: u64) -> TrainConfig {
    TrainConfig {
        episodes: 150_000,
        agents: 4,
        gamma: 0.0,
        beta: 1.0,
        shaping: 50.0,
        rules: Rules::CLAIMS,
        encoding: Encoding::Symmetric,
        seed,
        ..TrainConfig::default()
    }
}

/// Seeds of the maps `--preset general` trains on; held-out evaluation maps use seeds below this.
pub const TRAINING_SEED_BASE: u64 = 10_000;

/// The generated maps `--preset general` trains on: every kind at five sizes, several seeds each, half
/// of them rounded to integer weights (plateaus like the thesis's maps), with swarms growing with the map.
pub fn general_training_maps(pois: usize) -> Result<Vec<TrainingMap>> {
    let mut maps = Vec::new();
    for (i, kind) in crate::generate::KINDS.into_iter().enumerate() {
        for (size, agents) in [(16usize, 3usize), (24, 4), (30, 4), (40, 6), (64, 8)] {
            for k in 0..6u64 {
                let seed = TRAINING_SEED_BASE + 1000 * i as u64 + 10 * size as u64 + k;
                let mut grid = crate::generate::generate(kind, size, seed)?;
                if k % 2 == 1 {
                    let rounded: Vec<f32> =
                        grid.weights().iter().map(|w| w.round_ties_even()).collect();
                    grid = Grid::new(size, size, rounded)?;
                }
                let name = format!(
                    "generated:{}-{size}-{seed}{}",
                    kind.name(),
                    if k % 2 == 1 { "-rounded" } else { "" }
                );
                let mut map = TrainingMap::new(name, grid, pois);
                map.agents = Some(agents);
                maps.push(map);
            }
        }
    }
    Ok(maps)
}

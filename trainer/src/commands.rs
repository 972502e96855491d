//! The work behind each `swarm-train` subcommand, kept out of `main.rs` so it can be tested.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use coordinator_free::grid::Grid;
use coordinator_free::guidance::Guidance;
use coordinator_free::observation::Encoding;
use coordinator_free::poi;
use coordinator_free::policy::Policy;
use coordinator_free::qtable::{Hyperparameters, QTable, QTableMeta, TrainingInfo};
use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use serde::Serialize;

use crate::eval::{self, EvalConfig, EvalSummary};
use crate::planner;
use crate::plot::{self, FoundCurve, Line, TrajectoryView};
use crate::train::{self, EpisodeStats, TrainConfig, TrainingMap};
use crate::world::Rules;

/// A progress bar on stderr, hidden when `show` is false or stderr is not a terminal.
pub fn progress(len: u64, show: bool, template: &str) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    let style = ProgressStyle::with_template(template).map(|s| {
        s.with_key(
            "rate",
            |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{}/s", thousands(state.per_sec()));
            },
        )
        .progress_chars("=> ")
    });
    if let Ok(style) = style {
        bar.set_style(style);
    }
    bar
}

/// A rate or count rounded to a whole number with thousands separators: 1268.75 -> "1,269".
pub fn thousands(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    let digits = format!("{:.0}", v.abs());
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    if v < -0.5 { format!("-{out}") } else { out }
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    write_atomic(path, text.as_bytes())
}

/// Creates the folder `path` goes in, if it names one.
pub fn create_parent(path: &Path) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Ok(())
}

/// Writes a file through a temp file + rename, so a failure never leaves half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    create_parent(path)?;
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
    encoding: &'static str,
    shaping: f32,
    observations_seen: usize,
    seconds: f64,
    episodes_per_second: f64,
    moves_per_second: f64,
    found_last_100_mean: f64,
    reward_last_100_mean: f64,
}

/// Where `train` writes the table, its training curve and its JSON summary.
pub struct TrainOutputs {
    /// The Q-table.
    pub policy: PathBuf,
    /// The training-curve PNG.
    pub plot: PathBuf,
    /// The JSON summary.
    pub json: PathBuf,
}

/// Learning settings for `rules` when no preset is given: claim rules get the shipped policy's
/// (a table `swarm-node` flies), the seed-guided rules keep the thesis's.
pub fn rules_defaults(rules: Rules, seed: u64) -> TrainConfig {
    match rules.guidance {
        Guidance::Claims => TrainConfig {
            episodes: TrainConfig::default().episodes,
            rules,
            ..general_preset(seed)
        },
        Guidance::SeedPois => TrainConfig {
            rules,
            seed,
            ..TrainConfig::default()
        },
    }
}

/// The header written into a trained table: how it observes and how it was trained.
fn training_meta(cfg: &TrainConfig, heatmaps: Vec<String>) -> QTableMeta {
    QTableMeta {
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
            heatmaps,
            guidance: cfg.rules.guidance.to_string(),
            spawn: cfg.spawn.to_string(),
            writer: format!("swarm-train {}", env!("CARGO_PKG_VERSION")),
            notes: {
                let mut notes = serde_json::json!({
                    "pois": cfg.pois,
                    "cap_moves": cfg.cap_moves,
                    "rules": cfg.rules.to_string(),
                    "shaping": cfg.shaping,
                });
                // Recorded only below 1, so a P = 1 table's header stays what it always was.
                if !cfg.detection.is_certain() {
                    notes["pod"] = serde_json::json!(cfg.detection.pod());
                }
                notes
            },
        },
    }
}

/// Trains a table on `maps` and writes it, its training curve and its JSON summary.
pub fn train(
    maps: Vec<TrainingMap>,
    cfg: &TrainConfig,
    out: &TrainOutputs,
    show_progress: bool,
) -> Result<Policy> {
    let names: Vec<String> = maps.iter().map(|m| m.name.clone()).collect();
    // Folders are made before the work, so a bad output path costs nothing and loses no training.
    for path in [&out.policy, &out.plot, &out.json] {
        create_parent(path)?;
    }
    let bar = progress(
        cfg.episodes,
        show_progress,
        "training {bar:30} {pos}/{len} episodes  {rate}  eta {eta}  {wide_msg}",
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
            bar.set_message(format!(
                "found {:.1}% at episode end (exploring, moving mean)",
                recent * 100.0
            ));
        }
    });
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let moves: u64 = history.iter().map(|s| s.moves).sum();
    swarm_files::qtable::save(&table, &training_meta(cfg, names.clone()), &out.policy)?;
    let found: Vec<f64> = history.iter().map(|s| s.found).collect();
    let reward: Vec<f64> = history.iter().map(|s| s.reward).collect();
    let tail = |v: &[f64]| {
        let t = &v[v.len().saturating_sub(100)..];
        t.iter().sum::<f64>() / t.len().max(1) as f64
    };
    let summary = TrainingSummary {
        policy: out.policy.display().to_string(),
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
        encoding: cfg.encoding.name(),
        shaping: cfg.shaping,
        observations_seen: table.len(),
        seconds,
        episodes_per_second: cfg.episodes as f64 / seconds,
        moves_per_second: moves as f64 / seconds,
        found_last_100_mean: tail(&found),
        reward_last_100_mean: tail(&reward),
    };
    write_json(&out.json, &summary)?;
    training_plot(&out.plot, cfg, &maps, &history)?;
    eprintln!(
        "trained {} episodes in {:.1} s ({} episodes/s, {} moves/s), {} observations; wrote {}, {}, {}",
        thousands(cfg.episodes as f64),
        seconds,
        thousands(summary.episodes_per_second),
        thousands(summary.moves_per_second),
        thousands(table.len() as f64),
        out.policy.display(),
        out.plot.display(),
        out.json.display()
    );
    Ok(Policy {
        table,
        encoding: cfg.encoding,
    })
}

/// The maps named for a title: the one map, or how many and of what.
fn maps_label(maps: &[TrainingMap]) -> String {
    match maps {
        [one] => one.name.clone(),
        _ => format!("{} maps", maps.len()),
    }
}

/// Draws the training curves, saying what they show: the exploring policy at the cap, not the greedy one.
fn training_plot(
    path: &Path,
    cfg: &TrainConfig,
    maps: &[TrainingMap],
    history: &[EpisodeStats],
) -> Result<()> {
    let drones = maps.iter().map(|m| m.agents.unwrap_or(cfg.agents));
    let (fewest, most) = (drones.clone().min(), drones.max());
    let drones = match (fewest, most) {
        (Some(lo), Some(hi)) if lo != hi => format!("{lo}-{hi}"),
        _ => cfg.agents.to_string(),
    };
    let title = format!(
        "Q-learning on {}, rules {}, {drones} drones, {} episodes, seed {}",
        maps_label(maps),
        cfg.rules,
        thousands(cfg.episodes as f64),
        cfg.seed
    );
    let cap = match (maps, cfg.cap_moves) {
        ([one], cap) => {
            let n = one.agents.unwrap_or(cfg.agents) as u64;
            let rounds = cap.unwrap_or(one.grid.len() as u64).div_ceil(n);
            format!("at the {rounds}-round training cap")
        }
        (_, Some(moves)) => format!("at the {moves}-move training cap"),
        (_, None) => "at the training cap".to_string(),
    };
    let found: Vec<f64> = history.iter().map(|s| s.found).collect();
    // Across maps of different sizes an episode's total mostly measures the map; per move it compares.
    let (reward, what): (Vec<f64>, _) = if maps.len() > 1 {
        let per_move = |s: &EpisodeStats| s.reward / s.moves.max(1) as f64;
        (
            history.iter().map(per_move).collect(),
            "reward per drone-move",
        )
    } else {
        (
            history.iter().map(|s| s.reward).collect(),
            "total reward per episode",
        )
    };
    let curves = plot::TrainingCurves {
        title,
        found_caption: format!(
            "found % {cap}, exploring (Boltzmann, beta {}): not what eval flies",
            cfg.beta
        ),
        reward_caption: format!("{what}, shaping {}", cfg.shaping),
        found: &found,
        reward: &reward,
        cycle: maps.len(),
    };
    plot::training_figure(path, &curves)?;
    Ok(())
}

/// One evaluation: the map, the settings, the planners, and the learned one's table and name.
pub struct EvalRun<'a> {
    /// The map's name, for titles and summaries.
    pub heatmap: &'a str,
    /// The map.
    pub grid: &'a Grid,
    /// Episode settings.
    pub cfg: &'a EvalConfig,
    /// Planners to run, in order.
    pub planners: &'a [&'a str],
    /// The learned planner's table and where it came from (a file name or the bundled default).
    pub policy: Option<(&'a Policy, &'a str)>,
}

/// A progress bar for `run`'s episodes.
pub fn eval_bar(run: &EvalRun<'_>, show: bool) -> ProgressBar {
    progress(
        run.cfg.episodes as u64 * run.planners.len() as u64,
        show,
        "evaluating {bar:30} {pos}/{len} episodes  eta {eta}  {wide_msg}",
    )
}

/// How an evaluation reports progress: `step` units per episode, the planner named after `prefix`.
pub struct Ticker<'a> {
    /// The bar that moves.
    pub bar: &'a ProgressBar,
    /// Units per finished episode.
    pub step: u64,
    /// Shown before the planner's name.
    pub prefix: String,
}

impl<'a> Ticker<'a> {
    /// One unit per episode, the planner's name alone.
    pub fn episodes(bar: &'a ProgressBar) -> Self {
        Ticker {
            bar,
            step: 1,
            prefix: String::new(),
        }
    }
}

/// Evaluates each named planner on the same episodes, reporting to `ticker`; writes the figure when
/// asked.
pub fn eval(
    run: &EvalRun<'_>,
    plot_path: Option<&Path>,
    ticker: &Ticker<'_>,
) -> Result<Vec<EvalSummary>> {
    let (grid, cfg) = (run.grid, run.cfg);
    let pois = poi::place(grid, grid.weights(), cfg.pois);
    let mut summaries = Vec::with_capacity(run.planners.len());
    let mut curves = Vec::with_capacity(run.planners.len());
    let mut first_paths: Option<(String, Vec<Vec<coordinator_free::grid::Cell>>)> = None;
    let table = run.policy.map(|(t, _)| t);
    for &name in run.planners {
        ticker.bar.set_message(format!("{}{name}", ticker.prefix));
        let tick = || ticker.bar.inc(ticker.step);
        let results =
            eval::run_episodes(grid, &pois, name, table, cfg, &tick).map_err(anyhow::Error::msg)?;
        // Below P = 1 the figure shows POS, which goes on past the target until the survivor is found.
        let (median, low, high) = if cfg.detection.is_certain() {
            eval::found_bands(&results)
        } else {
            eval::pos_bands(&results)
        };
        curves.push(FoundCurve {
            label: name.to_string(),
            median,
            low,
            high,
            line: curve_line(name),
        });
        if first_paths.is_none()
            && let Some(paths) = results.first().and_then(|r| r.paths.clone())
        {
            first_paths = Some((name.to_string(), paths));
        }
        summaries.push(eval::summarize(name, run.heatmap, grid, cfg, &results));
    }
    if let Some(path) = plot_path {
        let (who, paths) = first_paths.unwrap_or_default();
        let view = TrajectoryView {
            grid,
            paths,
            // Static POIs only guide under seed guidance; under claims they would mislead.
            pois: match cfg.rules.guidance {
                Guidance::SeedPois => pois.clone(),
                Guidance::Claims => Vec::new(),
            },
            title: format!("episode 0 trajectories ({who})"),
        };
        plot::eval_figure(path, &eval_title(run), &curves, cfg.target, &view)?;
    }
    Ok(summaries)
}

/// How a planner's curve is drawn: the learned policy on top in bold, the centralised reference dashed.
fn curve_line(planner: &str) -> Line {
    match planner {
        "learned" => Line::Bold,
        "claim-greedy" => Line::Dashed,
        _ => Line::Solid,
    }
}

/// The evaluation figure's title: the map, the policy, the rules and the episodes.
fn eval_title(run: &EvalRun<'_>) -> String {
    let cfg = run.cfg;
    let policy = match run.policy {
        Some((_, name)) if run.planners.contains(&"learned") => format!(", policy {name}"),
        _ => String::new(),
    };
    let battery = cfg
        .battery
        .map(|b| format!(", battery {} moves", b.capacity))
        .unwrap_or_default();
    // Below P = 1 the curves are POS (the found share generalised, docs/model.md section 13).
    let pod = if cfg.detection.is_certain() {
        String::new()
    } else {
        format!(", POD {} (found % = POS)", cfg.detection)
    };
    format!(
        "{}{policy}, rules {}: {} drones, {} episodes (seed {}), spawn {}{battery}{pod}",
        run.heatmap, cfg.rules, cfg.agents, cfg.episodes, cfg.seed, cfg.spawn
    )
}

/// Formats an optional number with `digits` decimals, "-" when absent.
fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

/// A Markdown table of evaluation summaries.
pub fn markdown_table(summaries: &[EvalSummary]) -> String {
    let mut s = String::from(
        "| planner | success | median rounds | mean | p90 | oracle | x oracle | reach bound | x reach | timed bound | found at end | revisits | overlap | battery deaths |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for e in summaries {
        let r = e.rounds_to_target.as_ref();
        s.push_str(&format!(
            "| {} | {:.0}% | {} | {} | {} | {} | {} | {} | {} | {} | {:.1}% | {:.1} | {:.1} | {} |\n",
            e.planner,
            e.success_rate * 100.0,
            opt(r.map(|r| r.median), 1),
            opt(r.map(|r| r.mean), 1),
            opt(r.map(|r| r.p90), 0),
            e.oracle_rounds,
            opt(e.median_over_oracle, 2),
            e.reach_bound_rounds,
            opt(e.median_over_reach_bound, 2),
            e.timed_bound_rounds,
            e.found_at_cap_mean * 100.0,
            e.revisits_mean,
            e.overlap_mean,
            e.battery_deaths
        ));
    }
    s
}

/// A Markdown table of the search-theory metrics (docs/model.md "Detection"): rounds to the POS target
/// and time to find the simulated survivor, each also over `sweep-split`'s median when it ran.
pub fn pos_table(summaries: &[EvalSummary]) -> String {
    let mut s = String::from(
        "| planner | POD | POS target | rounds to POS (median) | mean | p90 | sweep-split / this | time to find (median) | mean | p90 | found | sweep-split / this |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    let split = summaries.iter().find(|e| e.planner == "sweep-split");
    let speedup = |theirs: Option<f64>, ours: Option<f64>| {
        theirs
            .zip(ours)
            .map(|(t, o)| if o > 0.0 { t / o } else { f64::INFINITY })
    };
    for e in summaries {
        let r = e.rounds_to_pos.as_ref();
        let f = &e.time_to_find;
        let split_pos = split.and_then(|x| x.rounds_to_pos.as_ref().map(|r| r.median));
        let split_find = split.and_then(|x| x.time_to_find.median);
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.0}% | {} |\n",
            e.planner,
            e.pod,
            e.target,
            opt(r.map(|r| r.median), 1),
            opt(r.map(|r| r.mean), 1),
            opt(r.map(|r| r.p90), 0),
            opt(speedup(split_pos, r.map(|r| r.median)), 2),
            opt(f.median, 1),
            opt(f.mean, 1),
            opt(f.p90, 0),
            f.found_rate * 100.0,
            opt(speedup(split_find, f.median), 2),
        ));
    }
    s
}

/// Training and evaluation seeds of the thesis table in docs/benchmarks.md.
pub const REPRODUCE_SEEDS: (u64, u64) = (1, 7);

/// What `reproduce` runs: the map, the episodes and the (training, evaluation) seeds.
pub struct Reproduction<'a> {
    /// The bundled map's name.
    pub heatmap: &'a str,
    /// Training episodes.
    pub episodes: u64,
    /// Evaluation episodes.
    pub eval_episodes: u32,
    /// Training seed, evaluation seed.
    pub seeds: (u64, u64),
}

/// The thesis experiment on the bundled map, under the thesis code's rules (seed mode) and docs/model.md's:
/// train the learned policy, then evaluate it and every baseline on the same episodes.
pub fn reproduce(
    run: &Reproduction<'_>,
    grid: Grid,
    out: &Path,
    show_progress: bool,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let heatmap = run.heatmap;
    let mut all = Vec::new();
    for (tag, rules) in [("seed", Rules::THESIS_CODE), ("model", Rules::default())] {
        let cfg = TrainConfig {
            episodes: run.episodes,
            rules,
            seed: run.seeds.0,
            ..TrainConfig::default()
        };
        let outputs = TrainOutputs {
            policy: out.join(format!("{tag}.qtable")),
            plot: out.join(format!("{tag}.training.png")),
            json: out.join(format!("{tag}.training.json")),
        };
        let maps = vec![TrainingMap::new(
            heatmap.to_string(),
            grid.clone(),
            cfg.pois,
        )];
        let table = train(maps, &cfg, &outputs, show_progress)?;
        let eval_cfg = EvalConfig {
            episodes: run.eval_episodes,
            seed: run.seeds.1,
            rules,
            ..EvalConfig::default()
        };
        let policy_name = file_name(&outputs.policy);
        let eval_run = EvalRun {
            heatmap,
            grid: &grid,
            cfg: &eval_cfg,
            planners: &planner::NAMES,
            policy: Some((&table, &policy_name)),
        };
        let bar = eval_bar(&eval_run, show_progress);
        let plot_path = out.join(format!("{tag}.eval.png"));
        let summaries = eval(&eval_run, Some(&plot_path), &Ticker::episodes(&bar))?;
        bar.finish_and_clear();
        println!(
            "\n{heatmap}, rules {rules}, {} drones spawned together, {} training episodes (seed {}), {} evaluation episodes (seed {})\n",
            eval_cfg.agents, run.episodes, run.seeds.0, run.eval_episodes, run.seeds.1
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

/// The last component of a path, for titles.
fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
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

/// What `suite` runs: the maps, the swarm size, the episode settings and the learned policy.
pub struct Suite<'a> {
    /// Map names and grids, in order.
    pub maps: &'a [(String, Grid)],
    /// Drones on every map, or `None` for [`auto_agents`].
    pub agents: Option<usize>,
    /// Episode settings (agents replaced per map).
    pub base: &'a EvalConfig,
    /// The learned planner's table and its name.
    pub policy: Option<(&'a Policy, &'a str)>,
}

/// Every planner on every map of a folder: prints and writes a Markdown table, one PNG per map and JSON.
pub fn suite(suite: &Suite<'_>, out: &Path, show_progress: bool) -> Result<Vec<SuiteRow>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let names: Vec<&str> = planner::all_names(suite.base.detection)
        .into_iter()
        .filter(|&n| n != "learned" || suite.policy.is_some())
        .collect();
    // Work is counted in cell-episodes, so a 128x128 map weighs 18x a 30x30 one and the ETA holds.
    let weight = |g: &Grid| g.len() as u64;
    let per_map = suite.base.episodes as u64 * names.len() as u64;
    let total: u64 = suite.maps.iter().map(|(_, g)| weight(g) * per_map).sum();
    let bar = progress(
        total,
        show_progress,
        "suite {bar:30} {percent:>3}%  eta {eta}  {wide_msg}",
    );
    let mut rows = Vec::new();
    for (i, (name, grid)) in suite.maps.iter().enumerate() {
        let cfg = EvalConfig {
            agents: suite.agents.unwrap_or_else(|| auto_agents(grid)),
            ..suite.base.clone()
        };
        let stem = Path::new(name)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| name.clone());
        let ticker = Ticker {
            bar: &bar,
            step: weight(grid),
            prefix: format!(
                "map {}/{}: {stem} ({}x{}, {} drones), ",
                i + 1,
                suite.maps.len(),
                grid.width(),
                grid.height(),
                cfg.agents
            ),
        };
        // Without a terminal there is no bar, so a log still shows which map the suite is on.
        if show_progress && !std::io::stderr().is_terminal() {
            eprintln!("{}", ticker.prefix.trim_end_matches([',', ' ']));
        }
        let run = EvalRun {
            heatmap: name,
            grid,
            cfg: &cfg,
            planners: &names,
            policy: suite.policy,
        };
        let summaries = eval(&run, Some(&out.join(format!("{stem}.png"))), &ticker)?;
        rows.extend(suite_rows(&stem, summaries));
    }
    bar.finish_and_clear();
    let mut md = suite_table(&rows);
    if !suite.base.detection.is_certain() {
        for map in suite.maps.iter().map(|(name, _)| name) {
            let stem = Path::new(map)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| map.clone());
            let of_map: Vec<EvalSummary> = rows
                .iter()
                .filter(|r| r.map == stem)
                .map(|r| r.summary.clone())
                .collect();
            md.push_str(&format!("\n{stem}, POD {}:\n\n", suite.base.detection));
            md.push_str(&pos_table(&of_map));
        }
    }
    print!("{md}");
    let (md_path, json_path) = (out.join("suite.md"), out.join("suite.json"));
    write_atomic(&md_path, md.as_bytes())?;
    write_json(&json_path, &rows)?;
    let figures = match suite.maps.len() {
        1 => "1 figure".to_string(),
        n => format!("{n} figures"),
    };
    eprintln!(
        "wrote {}, {} and {figures} (one per map) to {}",
        md_path.display(),
        json_path.display(),
        out.display()
    );
    Ok(rows)
}

/// One map's summaries as suite rows, each compared with claim-greedy's median.
fn suite_rows(map: &str, summaries: Vec<EvalSummary>) -> Vec<SuiteRow> {
    let reference = summaries
        .iter()
        .find(|s| s.planner == "claim-greedy")
        .and_then(|s| s.rounds_to_target.as_ref().map(|r| r.median));
    summaries
        .into_iter()
        .map(|s| {
            let ratio = s
                .rounds_to_target
                .as_ref()
                .zip(reference)
                .map(|(r, c)| r.median / c);
            SuiteRow {
                map: map.to_string(),
                summary: s,
                median_over_claim_greedy: ratio,
            }
        })
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_whole_numbers_with_separators() {
        assert_eq!(thousands(1268.7515), "1,269");
        assert_eq!(thousands(999.4), "999");
        assert_eq!(thousands(4_700_000.0), "4,700,000");
        assert_eq!(thousands(-1500.0), "-1,500");
        assert_eq!(thousands(f64::NAN), "-");
    }

    #[test]
    fn claims_rules_default_to_the_shipped_policys_learning() {
        let claims = rules_defaults(Rules::CLAIMS, 3);
        let preset = general_preset(3);
        assert_eq!(claims.rules, Rules::CLAIMS);
        assert_eq!(
            (claims.gamma, claims.beta, claims.shaping, claims.encoding),
            (preset.gamma, preset.beta, preset.shaping, preset.encoding)
        );
        assert_eq!(claims.episodes, TrainConfig::default().episodes);
        assert_eq!(claims.seed, 3);
        let thesis = rules_defaults(Rules::THESIS_CODE, 3);
        assert_eq!(thesis.gamma, TrainConfig::default().gamma);
        assert_eq!(thesis.encoding, Encoding::Seed);
    }
}

//! Evaluation: run a planner over seeded episodes and summarize docs/model.md's metrics.

use coordinator_free::action::Action;
use coordinator_free::battery::BatteryConfig;
use coordinator_free::detection::Detection;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::guidance::Guidance;
use coordinator_free::interest::Interest;
use coordinator_free::poi;
use coordinator_free::round;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::SimRng;
use crate::bounds;
use crate::planner::Planner;
use crate::radio::{RadioMission, RadioSwarm};
use crate::survivor::{ObserveWorld, Survivor};
use crate::world::{RoundDriver, Rules, Spawn, World};
use coordinator_free::policy::Policy;
use std::sync::Arc;

/// Evaluation parameters.
#[derive(Clone, Debug)]
pub struct EvalConfig {
    /// Drones.
    pub agents: usize,
    /// Episodes.
    pub episodes: u32,
    /// Base seed: episode `e` of every planner starts from the same spawn.
    pub seed: u64,
    /// Found share (under imperfect detection: POS) that counts as a success (0.8).
    pub target: f64,
    /// Round cap; `None` = W*H rounds (the thesis text's step limit).
    pub cap_rounds: Option<u32>,
    /// Where drones start.
    pub spawn: Spawn,
    /// POIs placed.
    pub pois: usize,
    /// Battery model, if any.
    pub battery: Option<BatteryConfig>,
    /// docs/model.md's rules or the thesis code's.
    pub rules: Rules,
    /// The probability that one pass detects a survivor (1: the original model).
    pub detection: Detection,
    /// Radio range in cells (Euclidean): the learned drones fly as `DroneCore`s over a network whose
    /// links follow it (see `radio`). `None`: unlimited, every drone knows what every other does.
    pub radio_range: Option<f64>,
    /// Whose states and claims a drone hears (see `coordinator_free::interest`): with it, too, the
    /// learned drones fly as `DroneCore`s. `None`: every drone's (full knowledge).
    pub interest: Option<Interest>,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            agents: 4,
            episodes: 100,
            seed: 7,
            target: 0.8,
            cap_rounds: None,
            spawn: Spawn::Together,
            pois: poi::DEFAULT_COUNT,
            battery: None,
            rules: Rules::default(),
            detection: Detection::CERTAIN,
            radio_range: None,
            interest: None,
        }
    }
}

impl EvalConfig {
    /// The round cap on `grid`.
    pub fn cap_on(&self, grid: &Grid) -> u32 {
        self.cap_rounds.unwrap_or(grid.len() as u32)
    }
}

/// The outcome of one episode.
#[derive(Clone, Debug)]
pub struct EpisodeResult {
    /// First round after which found >= target, if reached.
    pub rounds_to_target: Option<u32>,
    /// Found share after each round (index 0 = at spawn).
    pub found_curve: Vec<f32>,
    /// Found share when the episode ended.
    pub found_at_end: f64,
    /// Moves onto already searched cells.
    pub revisits: u64,
    /// Cells searched by more than one drone.
    pub overlap: u64,
    /// Drones that ran out of charge away from home.
    pub battery_deaths: u32,
    /// Reach bound for this episode's spawns.
    pub reach_bound: u32,
    /// Timed reach bound for this episode's spawns (`bounds::timed_reach_rounds`).
    pub timed_bound: u32,
    /// Every drone's path, when recorded.
    pub paths: Option<Vec<Vec<Cell>>>,
    /// Learned planner: decisions on unseen observations and all decisions in this episode.
    pub lookups: Option<(u64, u64)>,
    /// The round after which the simulated survivor was detected (0 = at the spawn), if within the cap.
    pub time_to_find: Option<u32>,
    /// POS after each round (index 0 = at spawn) until the episode ended: the found curve, continued
    /// past the target while the survivor is still missing.
    pub pos_curve: Vec<f32>,
    /// Under a radio range: drone-rounds, until the target, in which a searching drone chased a target
    /// another searching drone also chased.
    pub duplicate_chases: Option<u64>,
}

/// What an episode's metrics say at the moment it reached the target (or the cap).
struct AtTarget {
    found: f64,
    revisits: u64,
    overlap: u64,
    battery_deaths: u32,
    lookups: Option<(u64, u64)>,
}

impl AtTarget {
    fn of(world: &World, planner: &dyn Planner) -> Self {
        AtTarget {
            found: world.found(),
            revisits: world.revisits(),
            overlap: world.overlap(),
            battery_deaths: world.battery_deaths,
            lookups: planner.lookup_counts(),
        }
    }
}

/// Seeds of episode `e`: the spawn generator (shared by all planners) and the planner's own generator.
pub fn episode_rngs(seed: u64, e: u32) -> (SimRng, SimRng) {
    let base = seed ^ (e as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    (
        SimRng::seed_from_u64(base),
        SimRng::seed_from_u64(base ^ 0xD1B5_4A32_D192_ED03),
    )
}

/// Plays a planner's proposals through the world's round.
struct PlannerDriver<'p, 'r> {
    planner: &'p mut dyn Planner,
    /// The episode's generator, shared by every drone when `own` is empty.
    shared: &'r mut SimRng,
    /// One generator per drone, when each draws from its own.
    own: &'r mut [SimRng],
}

impl RoundDriver for PlannerDriver<'_, '_> {
    fn begin(&mut self, world: &World) {
        self.planner.begin_round(world);
    }

    fn propose(&mut self, world: &World, id: usize) -> Option<Action> {
        let rng = match self.own.get_mut(id) {
            Some(own) => own,
            None => &mut *self.shared,
        };
        self.planner.choose(world, id, rng)
    }
}

/// Plays an episode's rounds: the planner's proposals, or under a radio range the cores' moves.
struct EpisodeDriver<'p, 'r> {
    plan: PlannerDriver<'p, 'r>,
    radio: Option<RadioSwarm>,
}

impl RoundDriver for EpisodeDriver<'_, '_> {
    fn begin(&mut self, world: &World) {
        match self.radio.as_mut() {
            Some(r) => r.begin(world),
            None => self.plan.begin(world),
        }
    }

    fn propose(&mut self, world: &World, id: usize) -> Option<Action> {
        match self.radio.as_mut() {
            Some(r) => r.propose(world, id),
            None => self.plan.propose(world, id),
        }
    }
}

/// Runs episode `e` of `planner` on `grid`.
///
/// The episode's metrics are those at the round it reached the target (or at the cap). It then goes on,
/// still within the cap, only while the simulated survivor is not yet found, to measure the time to find.
pub fn run_episode(
    grid: &Grid,
    pois: &[Cell],
    planner: &mut dyn Planner,
    cfg: &EvalConfig,
    e: u32,
    record_paths: bool,
) -> EpisodeResult {
    play_episode(grid, pois, planner, None, cfg, e, record_paths)
}

/// [`run_episode`] with the learned drones flying `policy` as `DroneCore`s over a radio of
/// `cfg.radio_range` (see `radio`); `planner` (the learned one) only counts its lookups.
pub fn run_radio_episode(
    grid: &Grid,
    pois: &[Cell],
    planner: &mut dyn Planner,
    policy: &Arc<Policy>,
    cfg: &EvalConfig,
    e: u32,
    record_paths: bool,
) -> EpisodeResult {
    play_episode(grid, pois, planner, Some(policy), cfg, e, record_paths)
}

/// The episode's drones as `DroneCore`s over a radio of `cfg.radio_range` cells (unlimited if none)
/// under `cfg.interest`, seeded `seed` as a swarm is.
fn radio_swarm(
    grid: &Grid,
    policy: &Arc<Policy>,
    cfg: &EvalConfig,
    spawn: Cell,
    seed: u64,
) -> RadioSwarm {
    let m = RadioMission {
        agents: cfg.agents,
        spawn,
        seed,
        cap_rounds: cfg.cap_on(grid),
        range: cfg.radio_range.unwrap_or(f64::INFINITY),
        interest: cfg.interest,
        detection: cfg.detection,
    };
    RadioSwarm::new(grid, Arc::clone(policy), &m)
}

fn play_episode(
    grid: &Grid,
    pois: &[Cell],
    planner: &mut dyn Planner,
    radio_policy: Option<&Arc<Policy>>,
    cfg: &EvalConfig,
    e: u32,
    record_paths: bool,
) -> EpisodeResult {
    let (mut spawn_rng, mut rng) = episode_rngs(cfg.seed, e);
    let spawns = cfg.spawn.cells(grid, cfg.agents, &mut spawn_rng);
    let mut world =
        World::with_detection(grid, &spawns, pois, cfg.battery, cfg.rules, cfg.detection);
    let mut survivor = Survivor::draw(grid, cfg.detection, cfg.seed, e);
    survivor.observe(&world);
    planner.reset(&world, &mut rng);
    let counts_before = planner.lookup_counts();
    let cap = cfg.cap_on(grid);
    let mut curve = vec![world.found() as f32];
    let mut paths: Option<Vec<Vec<Cell>>> =
        record_paths.then(|| spawns.iter().map(|&s| vec![s]).collect());
    let mut reached = (world.found() >= cfg.target).then_some(0);
    let mut at_target = reached.map(|_| AtTarget::of(&world, planner));
    // Under the drone's rules every drone breaks ties with its own generator, as a swarm-node does;
    // the thesis's rule sets keep the one episode generator their figures were measured with.
    let mut radio = None;
    let mut own: Vec<SimRng> = match cfg.rules.guidance {
        Guidance::Claims => {
            let seed = rng.random();
            radio = radio_policy
                .filter(|_| cfg.models_cores())
                .map(|policy| radio_swarm(grid, policy, cfg, spawns[0], seed));
            (0..cfg.agents)
                .map(|id| round::drone_rng(seed, id as u16))
                .collect()
        }
        Guidance::SeedPois => Vec::new(),
    };
    let mut driver = EpisodeDriver {
        plan: PlannerDriver {
            planner,
            shared: &mut rng,
            own: &mut own,
        },
        radio,
    };
    let mut pos_curve = curve.clone();
    let mut chases_at_target = None;
    while (reached.is_none() || !survivor.is_found()) && world.round < cap {
        world.play_round(&mut driver);
        survivor.observe(&world);
        pos_curve.push(world.found() as f32);
        if reached.is_some() {
            continue;
        }
        curve.push(world.found() as f32);
        if let Some(p) = paths.as_mut() {
            for (path, d) in p.iter_mut().zip(&world.drones) {
                if path.last() != Some(&d.pos) {
                    path.push(d.pos);
                }
            }
        }
        if world.found() >= cfg.target {
            reached = Some(world.round);
            at_target = Some(AtTarget::of(&world, &*driver.plan.planner));
            chases_at_target = driver.radio.as_ref().map(RadioSwarm::duplicate_chases);
        }
    }
    let end = at_target.unwrap_or_else(|| AtTarget::of(&world, &*driver.plan.planner));
    let duplicate_chases =
        chases_at_target.or(driver.radio.as_ref().map(RadioSwarm::duplicate_chases));
    EpisodeResult {
        rounds_to_target: reached,
        found_curve: curve,
        found_at_end: end.found,
        revisits: end.revisits,
        overlap: end.overlap,
        battery_deaths: end.battery_deaths,
        reach_bound: bounds::reach_rounds(grid, cfg.target, &spawns),
        timed_bound: bounds::timed_reach_rounds(grid, cfg.target, &spawns),
        paths,
        lookups: end
            .lookups
            .zip(counts_before)
            .map(|((u, d), (u0, d0))| (u - u0, d - d0)),
        time_to_find: survivor.found_at,
        pos_curve,
        duplicate_chases,
    }
}

impl EvalConfig {
    /// Whether the learned drones fly as `DroneCore`s: under a radio range or an interest rule.
    pub fn models_cores(&self) -> bool {
        self.radio_range.is_some() || self.interest.is_some()
    }

    /// The options that make the drones fly as cores, as the user gave them.
    fn core_flags(&self) -> String {
        let range = self.radio_range.map(|r| format!("--radio-range {r}"));
        let interest = self.interest.map(|i| match i {
            Interest::Radius(r) => format!("--interest-radius {r}"),
            Interest::Tiles(t) => format!("--tile-cells {t}"),
        });
        let flags: Vec<String> = range.into_iter().chain(interest).collect();
        flags.join(" ")
    }
}

/// Whether `cfg.radio_range` and `cfg.interest` can be modelled for the planner `name`: the cores are
/// the learned drones, all starting on one cell, under the claims rules, with no battery model yet. The
/// error says what to change.
pub fn check_radio(name: &str, cfg: &EvalConfig) -> Result<(), String> {
    if !cfg.models_cores() {
        return Ok(());
    }
    let r = cfg.core_flags();
    let why = if name != "learned" {
        format!("only the learned planner, not {name}")
    } else if cfg.rules != Rules::CLAIMS {
        format!("only the claims rules, not {}", cfg.rules)
    } else if cfg.battery.is_some() {
        "no battery yet (drop --battery)".to_string()
    } else if cfg.spawn == Spawn::Random {
        "only drones spawned together, not random".to_string()
    } else {
        return Ok(());
    };
    Err(format!("{r} models {why}"))
}

/// Under a radio range, the policy the learned drones fly as cores.
fn radio_policy(
    name: &str,
    policy: Option<&Policy>,
    cfg: &EvalConfig,
) -> Result<Option<Arc<Policy>>, String> {
    check_radio(name, cfg)?;
    match (cfg.models_cores(), policy) {
        (false, _) => Ok(None),
        (true, None) => Err(format!(
            "{} needs the learned planner's policy",
            cfg.core_flags()
        )),
        (true, Some(p)) => Ok(Some(Arc::new(p.clone()))),
    }
}

/// Runs episodes `0..cfg.episodes` of the planner named `name`, spread over the machine's cores (each
/// thread with its own planner; every episode is seeded by its index, so the split changes nothing).
pub fn run_episodes(
    grid: &Grid,
    pois: &[Cell],
    name: &str,
    policy: Option<&Policy>,
    cfg: &EvalConfig,
    on_done: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeResult>, String> {
    let radio = radio_policy(name, policy, cfg)?;
    let radio = radio.as_ref();
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(cfg.episodes.max(1) as usize);
    let chunk = (cfg.episodes as usize).div_ceil(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                scope.spawn(move || -> Result<Vec<EpisodeResult>, String> {
                    let mut planner = crate::planner::by_name(name, policy)?;
                    let start = (t * chunk) as u32;
                    let end = (((t + 1) * chunk) as u32).min(cfg.episodes);
                    Ok((start..end)
                        .map(|e| {
                            let p = planner.as_mut();
                            let r = match radio {
                                Some(table) => {
                                    run_radio_episode(grid, pois, p, table, cfg, e, e == 0)
                                }
                                None => run_episode(grid, pois, p, cfg, e, e == 0),
                            };
                            on_done();
                            r
                        })
                        .collect())
                })
            })
            .collect();
        let mut all = Vec::with_capacity(cfg.episodes as usize);
        for h in handles {
            all.extend(
                h.join()
                    .map_err(|_| "an evaluation thread panicked".to_string())??,
            );
        }
        Ok(all)
    })
}

/// Median, mean, 90th percentile and maximum of rounds to the target over successful episodes.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RoundStats {
    /// Median (the mean of the two middle values for an even count).
    pub median: f64,
    /// Mean.
    pub mean: f64,
    /// 90th percentile (nearest rank).
    pub p90: f64,
    /// Maximum.
    pub max: f64,
}

/// Median of a slice (mean of the middle two for even lengths); `None` when empty.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

/// Nearest-rank percentile `p` in 0..=100 of a non-empty slice.
pub fn percentile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * v.len() as f64).ceil().max(1.0) as usize;
    Some(v[rank.min(v.len()) - 1])
}

impl RoundStats {
    /// Every figure times `k` (rounds to minutes).
    pub fn scaled(&self, k: f64) -> Self {
        RoundStats {
            median: self.median * k,
            mean: self.mean * k,
            p90: self.p90 * k,
            max: self.max * k,
        }
    }

    /// Statistics of `rounds`; `None` when no episode succeeded.
    pub fn of(rounds: &[f64]) -> Option<Self> {
        Some(RoundStats {
            median: median(rounds)?,
            mean: rounds.iter().sum::<f64>() / rounds.len() as f64,
            p90: percentile(rounds, 90.0)?,
            max: rounds.iter().copied().fold(f64::MIN, f64::max),
        })
    }
}

/// Median, mean and 90th percentile of rounds until the cumulative POS reached the target, over the
/// episodes that reached it (at P = 1 the same numbers as `rounds_to_target`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PosStats {
    /// Median.
    pub median: f64,
    /// Mean.
    pub mean: f64,
    /// 90th percentile (nearest rank).
    pub p90: f64,
}

/// Rounds until the simulated survivor was detected, over the episodes that found them within the cap.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FindStats {
    /// Median (null when no episode found the survivor).
    pub median: Option<f64>,
    /// Mean.
    pub mean: Option<f64>,
    /// 90th percentile (nearest rank).
    pub p90: Option<f64>,
    /// Share of episodes that found the survivor within the cap.
    pub found_rate: f64,
}

impl FindStats {
    /// Statistics of the episodes' times to find.
    pub fn of(results: &[EpisodeResult]) -> Self {
        let times: Vec<f64> = results
            .iter()
            .filter_map(|r| r.time_to_find.map(f64::from))
            .collect();
        FindStats {
            median: median(&times),
            mean: (!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64),
            p90: percentile(&times, 90.0),
            found_rate: times.len() as f64 / results.len().max(1) as f64,
        }
    }
}

/// Mean POS by round across episodes; an episode that ended holds its last value.
pub fn pos_curve(results: &[EpisodeResult]) -> Vec<f64> {
    let len = results.iter().map(|r| r.pos_curve.len()).max().unwrap_or(0);
    let n = results.len().max(1) as f64;
    (0..len)
        .map(|t| {
            let sum: f64 = results
                .iter()
                .filter_map(|r| r.pos_curve.get(t).or(r.pos_curve.last()))
                .map(|&v| v as f64)
                .sum();
            sum / n
        })
        .collect()
}

/// The JSON summary of one planner's evaluation (the fields `swarm-train eval --json` writes).
#[derive(Clone, Debug, Serialize)]
pub struct EvalSummary {
    /// Planner name.
    pub planner: String,
    /// Heatmap file.
    pub heatmap: String,
    /// [width, height].
    pub grid: [usize; 2],
    /// Drones.
    pub agents: usize,
    /// Episodes run.
    pub episodes: u32,
    /// Base seed.
    pub seed: u64,
    /// Spawn rule.
    pub spawn: String,
    /// Found share counted as success.
    pub target: f64,
    /// Round cap.
    pub cap_rounds: u32,
    /// Share of episodes reaching the target within the cap.
    pub success_rate: f64,
    /// Rounds to the target over successful episodes (null if none succeeded).
    pub rounds_to_target: Option<RoundStats>,
    /// ceil(k80 / N).
    pub oracle_rounds: u32,
    /// Median rounds / oracle bound.
    pub median_over_oracle: Option<f64>,
    /// Median over episodes of the reach bound.
    pub reach_bound_rounds: f64,
    /// Median rounds / median reach bound.
    pub median_over_reach_bound: Option<f64>,
    /// Median over episodes of the timed reach bound (docs/model.md "Lower bounds").
    pub timed_bound_rounds: f64,
    /// Mean found share when episodes ended (at the target or at the cap).
    pub found_at_cap_mean: f64,
    /// Mean revisits per episode.
    pub revisits_mean: f64,
    /// Mean overlapping cells per episode.
    pub overlap_mean: f64,
    /// Drones that ran out of charge away from home, summed over episodes.
    pub battery_deaths: u64,
    /// Battery settings, if modelled.
    pub battery: Option<String>,
    /// `model` (docs/model.md), `thesis-code` or `claims`.
    pub rules: String,
    /// Learned planner only: share of decisions on observations never seen in training.
    pub unseen_observations: Option<f64>,
    /// The probability of detection per pass (1: the original model).
    pub pod: f32,
    /// Rounds until the cumulative POS reached `target` (null if no episode reached it).
    pub rounds_to_pos: Option<PosStats>,
    /// Rounds until the simulated survivor was detected.
    pub time_to_find: FindStats,
    /// Mean cumulative POS by round (index 0 = at spawn).
    pub pos_curve: Vec<f64>,
    /// Radio range in cells, when modelled (absent: unlimited).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radio_range: Option<f64>,
    /// Whose states and claims a drone heard (`radius R` or `tiles T`), when limited (absent: every
    /// drone's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interest: Option<String>,
    /// Under a radio range or an interest rule: mean drone-rounds per episode, until the target, in
    /// which a searching drone chased a target another searching drone also chased.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duplicate_chases_mean: Option<f64>,
    /// `rounds_to_target` in minutes of flight (a round is one diagonal cell at `--speed-mps`);
    /// absent when a cell has no size (see `minutes_note`).
    pub minutes_to_target: Option<RoundStats>,
    /// Why minutes are missing, if they are.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub minutes_note: Option<String>,
    /// Where the grid lies on the Earth (GeoTIFF maps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub georef: Option<swarm_geo::GeoRef>,
}

/// Summarises episode results.
pub fn summarize(
    planner: &str,
    heatmap: &str,
    grid: &Grid,
    cfg: &EvalConfig,
    results: &[EpisodeResult],
) -> EvalSummary {
    let n = results.len().max(1) as f64;
    let rounds: Vec<f64> = results
        .iter()
        .filter_map(|r| r.rounds_to_target.map(f64::from))
        .collect();
    let stats = RoundStats::of(&rounds);
    let oracle = bounds::oracle_rounds(grid, cfg.target, cfg.agents);
    let reach: Vec<f64> = results.iter().map(|r| r.reach_bound as f64).collect();
    let reach_median = median(&reach).unwrap_or(0.0);
    let timed: Vec<f64> = results.iter().map(|r| r.timed_bound as f64).collect();
    let ratio = |bound: f64| {
        stats
            .as_ref()
            .and_then(|s| (bound > 0.0).then(|| s.median / bound))
    };
    let rounds_to_pos = stats.as_ref().map(|s| PosStats {
        median: s.median,
        mean: s.mean,
        p90: s.p90,
    });
    EvalSummary {
        planner: planner.into(),
        unseen_observations: {
            let (u, d) = results
                .iter()
                .filter_map(|r| r.lookups)
                .fold((0, 0), |(u, d), (a, b)| (u + a, d + b));
            (d > 0).then(|| u as f64 / d as f64)
        },
        heatmap: heatmap.into(),
        grid: [grid.width(), grid.height()],
        agents: cfg.agents,
        episodes: results.len() as u32,
        seed: cfg.seed,
        spawn: cfg.spawn.to_string(),
        target: cfg.target,
        cap_rounds: cfg.cap_on(grid),
        success_rate: rounds.len() as f64 / n,
        median_over_oracle: ratio(oracle as f64),
        median_over_reach_bound: ratio(reach_median),
        rounds_to_target: stats,
        oracle_rounds: oracle,
        reach_bound_rounds: reach_median,
        timed_bound_rounds: median(&timed).unwrap_or(0.0),
        found_at_cap_mean: results.iter().map(|r| r.found_at_end).sum::<f64>() / n,
        revisits_mean: results.iter().map(|r| r.revisits as f64).sum::<f64>() / n,
        overlap_mean: results.iter().map(|r| r.overlap as f64).sum::<f64>() / n,
        battery_deaths: results.iter().map(|r| r.battery_deaths as u64).sum(),
        rules: cfg.rules.to_string(),
        pod: cfg.detection.pod(),
        rounds_to_pos,
        time_to_find: FindStats::of(results),
        pos_curve: pos_curve(results),
        radio_range: cfg.radio_range,
        interest: cfg.interest.map(|i| i.to_string()),
        duplicate_chases_mean: cfg.models_cores().then(|| {
            results
                .iter()
                .filter_map(|r| r.duplicate_chases)
                .sum::<u64>() as f64
                / n
        }),
        minutes_to_target: None,
        minutes_note: None,
        georef: None,
        battery: cfg.battery.map(|b| {
            format!(
                "capacity {} moves, recharge {} rounds, rule {}",
                b.capacity, b.recharge_rounds, b.rule
            )
        }),
    }
}

/// Per-round median and 10th/90th percentiles of the found share across episodes.
///
/// Episodes that stopped early hold their last value, which is what a finished search has found.
pub fn found_bands(results: &[EpisodeResult]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    bands(results, |r| &r.found_curve)
}

/// [`found_bands`] of the POS curves, which go on past the target while the survivor is missing.
pub fn pos_bands(results: &[EpisodeResult]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    bands(results, |r| &r.pos_curve)
}

/// Per-round median and 10th/90th percentiles of one curve of every episode.
fn bands(
    results: &[EpisodeResult],
    curve_of: impl Fn(&EpisodeResult) -> &Vec<f32>,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let len = results.iter().map(|r| curve_of(r).len()).max().unwrap_or(0);
    let (mut med, mut low, mut high) = (
        Vec::with_capacity(len),
        Vec::with_capacity(len),
        Vec::with_capacity(len),
    );
    let mut column = Vec::with_capacity(results.len());
    for t in 0..len {
        column.clear();
        column.extend(results.iter().filter_map(|r| {
            let c = curve_of(r);
            c.get(t).or(c.last()).map(|&v| v as f64)
        }));
        med.push(median(&column).unwrap_or(0.0));
        low.push(percentile(&column, 10.0).unwrap_or(0.0));
        high.push(percentile(&column, 90.0).unwrap_or(0.0));
    }
    (med, low, high)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner;

    #[test]
    fn statistics() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(percentile(&v, 90.0), Some(9.0));
        assert_eq!(percentile(&v, 100.0), Some(10.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
    }

    fn map() -> Grid {
        let w: Vec<f32> = (0..400).map(|i| ((i * 7919) % 11) as f32).collect();
        Grid::new(20, 20, w).unwrap()
    }

    #[test]
    fn planners_see_the_same_spawns_and_replay_exactly() {
        let g = map();
        let cfg = EvalConfig {
            episodes: 3,
            ..EvalConfig::default()
        };
        let pois = poi::place(&g, g.weights(), cfg.pois);
        for name in ["sweep", "sweep-split", "greedy", "claim-greedy", "random"] {
            let mut p = planner::by_name(name, None).unwrap();
            let a = run_episode(&g, &pois, p.as_mut(), &cfg, 1, true);
            let mut q = planner::by_name(name, None).unwrap();
            let b = run_episode(&g, &pois, q.as_mut(), &cfg, 1, true);
            assert_eq!(a.found_curve, b.found_curve, "{name} replays");
            assert_eq!(
                a.paths.as_ref().unwrap()[0][0],
                b.paths.as_ref().unwrap()[0][0]
            );
            // Found never decreases.
            assert!(a.found_curve.windows(2).all(|w| w[1] >= w[0]), "{name}");
        }
        let spawn_of = |name: &str| {
            let mut p = planner::by_name(name, None).unwrap();
            run_episode(&g, &pois, p.as_mut(), &cfg, 2, true)
                .paths
                .unwrap()[0][0]
        };
        assert_eq!(spawn_of("greedy"), spawn_of("random"));
    }

    #[test]
    fn below_certain_detection_episodes_search_past_coverage_until_the_pos_target() {
        let g = map();
        let cfg = EvalConfig {
            episodes: 4,
            target: 0.9,
            cap_rounds: Some(2000),
            detection: Detection::new(0.4).unwrap(),
            ..EvalConfig::default()
        };
        let pois = poi::place(&g, g.weights(), cfg.pois);
        for name in ["claim-greedy", "sweep-split", "sweep-spaced"] {
            let mut p = planner::by_name(name, None).unwrap();
            let r = run_episode(&g, &pois, p.as_mut(), &cfg, 1, false);
            let again = run_episode(&g, &pois, p.as_mut(), &cfg, 1, false);
            assert_eq!(r.pos_curve, again.pos_curve, "{name} replays");
            // 400 cells, 4 drones: one pass over everything takes 100 rounds and leaves POS at 0.4.
            let t = r.rounds_to_target.expect(name);
            assert!(t > 100, "{name} reached POS 0.9 in {t} rounds");
            assert!(r.pos_curve.windows(2).all(|w| w[1] >= w[0]), "{name}");
            assert!(r.found_at_end >= 0.9 && r.found_at_end < 1.0, "{name}");
        }
    }

    #[test]
    fn at_certain_detection_the_survivor_is_found_by_the_time_all_is_found() {
        let g = map();
        let cfg = EvalConfig {
            episodes: 6,
            target: 1.0,
            ..EvalConfig::default()
        };
        let pois = poi::place(&g, g.weights(), cfg.pois);
        let results = run_episodes(&g, &pois, "claim-greedy", None, &cfg, &|| {}).unwrap();
        for r in &results {
            let (found, all) = (r.time_to_find.unwrap(), r.rounds_to_target.unwrap());
            assert!(found <= all, "found at {found}, all weight at {all}");
            assert_eq!(r.pos_curve, r.found_curve, "nothing runs past the target");
        }
        let s = summarize("claim-greedy", "m", &g, &cfg, &results);
        assert_eq!(s.time_to_find.found_rate, 1.0);
        assert_eq!(
            s.rounds_to_pos.unwrap().median,
            s.rounds_to_target.unwrap().median
        );
    }

    #[test]
    fn the_spaced_sweep_beats_the_plain_one_on_pos() {
        let g = crate::generate::generate(crate::generate::MapKind::Peaks, 32, 5).unwrap();
        let cfg = EvalConfig {
            episodes: 6,
            detection: Detection::new(0.5).unwrap(),
            ..EvalConfig::default()
        };
        let pois = poi::place(&g, g.weights(), cfg.pois);
        let median = |name| {
            let results = run_episodes(&g, &pois, name, None, &cfg, &|| {}).unwrap();
            summarize(name, "m", &g, &cfg, &results)
                .rounds_to_pos
                .unwrap()
                .median
        };
        let (spaced, split) = (median("sweep-spaced"), median("sweep-split"));
        assert!(spaced < split, "spaced {spaced} vs split {split}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        /// Under the `safe` return rule no drone of any planner runs out away from home, on any map and
        /// seed; under the thesis's 15% threshold with a small battery, some do.
        #[test]
        fn safe_battery_never_dies(seed: u64, size in 6usize..24, capacity in 4u32..60, planner in 0usize..6, spawn_random: bool) {
            let g = crate::generate::generate(crate::generate::KINDS[(seed % 5) as usize], size, seed).unwrap();
            let cfg = EvalConfig {
                episodes: 1,
                seed,
                agents: 3,
                cap_rounds: Some(300),
                spawn: if spawn_random { Spawn::Random } else { Spawn::Together },
                battery: Some(coordinator_free::battery::BatteryConfig {
                    capacity,
                    recharge_rounds: 3,
                    rule: coordinator_free::battery::ReturnRule::Safe { margin: 0 },
                }),
                ..EvalConfig::default()
            };
            let name = crate::planner::NAMES[planner];
            let policy = swarm_assets::policy().unwrap().0;
            let mut p = planner::by_name(name, Some(&policy)).unwrap();
            let pois = poi::place(&g, g.weights(), cfg.pois);
            let r = run_episode(&g, &pois, p.as_mut(), &cfg, 0, false);
            proptest::prop_assert_eq!(r.battery_deaths, 0, "{} died", name);
        }
    }

    #[test]
    fn threshold_battery_can_die_where_safe_does_not() {
        let g = crate::generate::generate(crate::generate::MapKind::Peaks, 40, 3).unwrap();
        let base = EvalConfig {
            episodes: 20,
            cap_rounds: Some(400),
            ..EvalConfig::default()
        };
        let deaths = |rule| {
            let cfg = EvalConfig {
                battery: Some(coordinator_free::battery::BatteryConfig {
                    capacity: 40,
                    recharge_rounds: 5,
                    rule,
                }),
                ..base.clone()
            };
            let pois = poi::place(&g, g.weights(), cfg.pois);
            let results = run_episodes(&g, &pois, "claim-greedy", None, &cfg, &|| {}).unwrap();
            summarize("claim-greedy", "m", &g, &cfg, &results).battery_deaths
        };
        assert!(deaths(coordinator_free::battery::ReturnRule::Threshold(15.0)) > 0);
        assert_eq!(
            deaths(coordinator_free::battery::ReturnRule::Safe { margin: 2 }),
            0
        );
    }

    #[test]
    fn informed_planners_beat_the_random_walk_and_respect_bounds() {
        let g = map();
        let cfg = EvalConfig {
            episodes: 5,
            ..EvalConfig::default()
        };
        let pois = poi::place(&g, g.weights(), cfg.pois);
        let mut medians = std::collections::BTreeMap::new();
        for name in ["sweep-split", "greedy", "claim-greedy", "random"] {
            let mut p = planner::by_name(name, None).unwrap();
            let results: Vec<_> = (0..cfg.episodes)
                .map(|e| run_episode(&g, &pois, p.as_mut(), &cfg, e, false))
                .collect();
            let s = summarize(name, "m", &g, &cfg, &results);
            for r in &results {
                if let Some(t) = r.rounds_to_target {
                    assert!(
                        t >= s.oracle_rounds && t >= r.reach_bound && t >= r.timed_bound,
                        "{name} beat a lower bound"
                    );
                }
            }
            medians.insert(
                name,
                s.rounds_to_target
                    .map(|r| r.median)
                    .unwrap_or(f64::INFINITY),
            );
        }
        assert!(medians["claim-greedy"] < medians["random"], "{medians:?}");
        assert!(medians["greedy"] < medians["random"], "{medians:?}");
        assert!(medians["sweep-split"] < medians["random"], "{medians:?}");
    }
}

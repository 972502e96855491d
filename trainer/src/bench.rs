//! `swarm-train bench`: training throughput and the cost of one decision with a loaded policy.

use std::hint::black_box;
use std::time::Instant;

use coordinator_free::action::valid_mask;
use coordinator_free::detection::Detection;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::guidance::{CLAIM_EXPONENT, TargetScorer};
use coordinator_free::observation::observe;
use coordinator_free::plan::{self, ClaimOrder};
use coordinator_free::poi;
use coordinator_free::policy::best_action;
use coordinator_free::qtable::{Hyperparameters, QTable, QTableMeta, TrainingInfo};
use coordinator_free::round;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use swarm_assets as bundled;

use crate::SimRng;
use crate::commands::thousands;
use crate::train::{TrainConfig, TrainingMap, train};

/// What the benchmark measured.
#[derive(Debug, Serialize)]
pub struct BenchReport {
    /// Training throughput on one core, drone-moves per second.
    pub moves_per_second: f64,
    /// Training episodes per second (4 drones, 900 moves each, on the bundled 30x30 map).
    pub episodes_per_second: f64,
    /// Mean time to observe and choose one move with a loaded seed-mode table (nearest-POI guidance), ns.
    pub decide_ns: f64,
    /// The same with the bundled default policy (sym-v1 keys, backoff), given the drone's target, ns.
    pub decide_default_ns: f64,
    /// Mean time for one drone to pick its claimed target on the 30x30 map (half searched), ns.
    pub claim_target_ns: f64,
    /// Mean ns for one of 16 drones on a 128x128 map, half searched, to plan its target: the claim
    /// candidates and the claim order of every drone up to it (what `DroneCore` runs each round).
    pub plan_16_on_128_ns: f64,
    /// The same for one of 64 drones.
    pub plan_64_on_128_ns: f64,
    /// The same for one of 128 drones (issue 16's swarm size).
    pub plan_128_on_128_ns: f64,
    /// The same for one of 256 drones.
    pub plan_256_on_128_ns: f64,
    /// The same for one of 256 drones that all stand on one cell, as at a mission's first round.
    pub plan_256_together_ns: f64,
    /// Mean ns for the look-ahead to steer one drone toward a target at least `plan::LOOKAHEAD` cells
    /// away on the half-searched map (`plan::lookahead::steer`, what `round::propose` adds).
    pub steer_ns: f64,
    /// Time to parse the trained table from its file bytes, in milliseconds.
    pub table_load_ms: f64,
    /// Observations in the trained table.
    pub table_entries: usize,
    /// Size of the table file in bytes.
    pub table_bytes: usize,
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "training:  {:>12} drone-moves/s ({} episodes/s)",
            thousands(self.moves_per_second),
            thousands(self.episodes_per_second)
        )?;
        writeln!(
            f,
            "decision:  {:>12.1} ns (observe + choose, seed-mode table)",
            self.decide_ns
        )?;
        writeln!(
            f,
            "decision:  {:>12.1} ns (observe + choose, bundled default policy)",
            self.decide_default_ns
        )?;
        writeln!(
            f,
            "target:    {:>12.1} ns (one drone picks its claimed target)",
            self.claim_target_ns
        )?;
        writeln!(
            f,
            "planning:  {:>12.1} ns (one of 16 drones plans its target on 128x128, claim order included)",
            self.plan_16_on_128_ns
        )?;
        writeln!(
            f,
            "planning:  {:>12.1} / {:.1} / {:.1} ns (the same, one of 64 / 128 / 256 drones)",
            self.plan_64_on_128_ns, self.plan_128_on_128_ns, self.plan_256_on_128_ns
        )?;
        writeln!(
            f,
            "planning:  {:>12.1} ns (the same, one of 256 drones standing on one cell: the first round)",
            self.plan_256_together_ns
        )?;
        writeln!(
            f,
            "steering:  {:>12.1} ns (look-ahead toward a target {} or more cells away)",
            self.steer_ns,
            plan::LOOKAHEAD
        )?;
        write!(
            f,
            "table:     {:>12} entries, {} bytes, loads in {:.2} ms",
            thousands(self.table_entries as f64),
            thousands(self.table_bytes as f64),
            self.table_load_ms
        )
    }
}

/// Runs every measurement on `grid` (single-threaded).
/// Training runs under `detection` (1: the original model).
pub fn run(grid: &Grid, episodes: u64, decisions: u64, detection: Detection) -> BenchReport {
    let maps = [TrainingMap::new(
        "bench".into(),
        grid.clone(),
        poi::DEFAULT_COUNT,
    )];
    let (table, throughput) = training_throughput(&maps, episodes, detection);
    let (loaded, bytes, table_load_ms) = reload(&table, episodes);
    let mut rng = SimRng::seed_from_u64(99);
    let scene = Scene::new(grid, &mut rng);
    let decisions = decisions.max(1);
    BenchReport {
        moves_per_second: throughput.0,
        episodes_per_second: throughput.1,
        decide_ns: seed_decision_ns(&scene, &maps[0].pois, &loaded, decisions, &mut rng),
        decide_default_ns: default_decision_ns(&scene, decisions, &mut rng),
        claim_target_ns: claim_target_ns(&scene, (decisions / 10).max(1)),
        plan_16_on_128_ns: plan_ns(16, (decisions / 2000).max(1), &mut rng),
        plan_64_on_128_ns: plan_ns(64, (decisions / 8000).max(1), &mut rng),
        plan_128_on_128_ns: plan_ns(128, (decisions / 16000).max(1), &mut rng),
        plan_256_on_128_ns: plan_ns(256, (decisions / 32000).max(1), &mut rng),
        plan_256_together_ns: plan_ns(256, 0, &mut rng),
        steer_ns: steer_ns(&scene, decisions),
        table_load_ms,
        table_entries: loaded.len(),
        table_bytes: bytes,
    }
}

/// Trains a seed-mode table for `episodes` and returns it with (moves/s, episodes/s).
fn training_throughput(
    maps: &[TrainingMap],
    episodes: u64,
    detection: Detection,
) -> (QTable, (f64, f64)) {
    let cfg = TrainConfig {
        episodes: episodes.max(1),
        detection,
        ..TrainConfig::default()
    };
    let mut table = QTable::new();
    let started = Instant::now();
    let history = train(maps, &cfg, &mut table, |_, _| {});
    let seconds = started.elapsed().as_secs_f64();
    let moves: u64 = history.iter().map(|s| s.moves).sum();
    (
        table,
        (moves as f64 / seconds, cfg.episodes as f64 / seconds),
    )
}

/// Serialises the table and times parsing it back: (the parsed table, file bytes, milliseconds).
fn reload(table: &QTable, episodes: u64) -> (QTable, usize, f64) {
    let cfg = TrainConfig::default();
    let meta = QTableMeta {
        encoding: coordinator_free::observation::ENCODING.into(),
        hyperparameters: Hyperparameters {
            alpha: cfg.alpha as f64,
            gamma: cfg.gamma as f64,
            beta: cfg.beta as f64,
        },
        training: TrainingInfo {
            episodes,
            agents: cfg.agents,
            seed: cfg.seed,
            heatmaps: vec!["bench".into()],
            guidance: "seed-pois".into(),
            spawn: cfg.spawn.to_string(),
            writer: "swarm-train bench".into(),
            notes: serde_json::Value::Null,
        },
    };
    let bytes = table.to_bytes(&meta);
    let started = Instant::now();
    let loaded = QTable::from_bytes("bench", &bytes)
        .map(|(t, _)| t)
        .unwrap_or_default();
    (loaded, bytes.len(), started.elapsed().as_secs_f64() * 1e3)
}

/// A half-searched map and 1024 positions, each with three other drones close by.
struct Scene<'g> {
    grid: &'g Grid,
    values: Vec<f32>,
    positions: Vec<[Cell; 4]>,
}

impl<'g> Scene<'g> {
    fn new(grid: &'g Grid, rng: &mut SimRng) -> Self {
        let mut values = grid.weights().to_vec();
        for v in values.iter_mut() {
            if rng.random_bool(0.5) {
                *v = -2.0;
            }
        }
        let positions = (0..1024)
            .map(|_| {
                let c = grid.cell(rng.random_range(0..grid.len()));
                let near = |rng: &mut SimRng| {
                    let n = Cell::new(
                        c.x + rng.random_range(-2..=2),
                        c.y + rng.random_range(-2..=2),
                    );
                    if grid.contains(n) { n } else { c }
                };
                [c, near(rng), near(rng), near(rng)]
            })
            .collect();
        Scene {
            grid,
            values,
            positions,
        }
    }

    fn at(&self, i: u64) -> &[Cell; 4] {
        &self.positions[(i as usize) & 1023]
    }
}

/// Mean ns to observe (nearest-POI guidance) and choose a move with a seed-mode table.
fn seed_decision_ns(
    scene: &Scene<'_>,
    pois: &[Cell],
    table: &QTable,
    decisions: u64,
    rng: &mut SimRng,
) -> f64 {
    let grid = scene.grid;
    let started = Instant::now();
    for i in 0..decisions {
        let p = scene.at(i);
        let guide = poi::nearest(p[0], pois.iter().copied());
        let key = observe(grid, &scene.values, p[0], guide, p[1..].iter().copied()).key();
        black_box(best_action(&table.get(key), valid_mask(grid, p[0]), rng));
    }
    started.elapsed().as_secs_f64() * 1e9 / decisions as f64
}

/// Mean ns to observe and decide with the bundled default policy, given the drone's target.
fn default_decision_ns(scene: &Scene<'_>, decisions: u64, rng: &mut SimRng) -> f64 {
    let grid = scene.grid;
    let policy = bundled::policy().map(|(p, _)| p).unwrap_or_default();
    let started = Instant::now();
    for i in 0..decisions {
        let p = scene.at(i);
        let obs = observe(
            grid,
            &scene.values,
            p[0],
            Some(p[1]),
            p[1..].iter().copied(),
        );
        black_box(policy.decide(&obs, valid_mask(grid, p[0]), rng));
    }
    started.elapsed().as_secs_f64() * 1e9 / decisions as f64
}

/// Mean ns to steer a drone toward a target `plan::LOOKAHEAD` + 3 cells away (clamped to the grid).
fn steer_ns(scene: &Scene<'_>, decisions: u64) -> f64 {
    let grid = scene.grid;
    let far = plan::LOOKAHEAD as i32 + 3;
    let (w, h) = (grid.width() as i32, grid.height() as i32);
    let started = Instant::now();
    for i in 0..decisions {
        let p = scene.at(i)[0];
        // Away from the nearer edge on each axis, so the target is on the grid and far.
        let tx = if p.x < w / 2 {
            (p.x + far).min(w - 1)
        } else {
            (p.x - far).max(0)
        };
        let ty = if p.y < h / 2 {
            (p.y + far / 2).min(h - 1)
        } else {
            (p.y - far / 2).max(0)
        };
        let t = Cell::new(tx, ty);
        black_box(plan::lookahead::steer(
            grid,
            &scene.values,
            p,
            Some(t),
            plan::LOOKAHEAD,
        ));
    }
    started.elapsed().as_secs_f64() * 1e9 / decisions as f64
}

/// Mean ns for one drone to pick its claimed target among the unsearched cells.
fn claim_target_ns(scene: &Scene<'_>, targets: u64) -> f64 {
    let grid = scene.grid;
    let scorer = TargetScorer::with_exponent(grid, CLAIM_EXPONENT);
    let candidates: Vec<u32> = (0..grid.len() as u32)
        .filter(|&i| scene.values[i as usize] > 0.0)
        .collect();
    let started = Instant::now();
    for i in 0..targets {
        let p = scene.at(i);
        black_box(scorer.best(grid, &candidates, p[0], &p[1..]));
    }
    started.elapsed().as_secs_f64() * 1e9 / targets as f64
}

/// Mean ns for one drone of a `drones`-drone swarm on a generated 128x128 map, half searched, to
/// plan: its claim candidates, then the claim order it replays (the mean over every id): every drone
/// under the sequenced and best-first orders, the drones up to it under the id order
/// (`DroneCore::claim_order`), as far as its own target (`round::ClaimView::target_near`). The swarm
/// stands spread uniformly at random (`swarms` of them, at most 64), or with `swarms` 0 all on one cell.
fn plan_ns(drones: usize, swarms: u64, rng: &mut SimRng) -> f64 {
    let Ok(grid) = crate::generate::generate(crate::generate::MapKind::Mixed, 128, 1) else {
        return f64::NAN;
    };
    let searched: Vec<bool> = (0..grid.len()).map(|_| rng.random_bool(0.5)).collect();
    let scorer = TargetScorer::with_exponent(&grid, CLAIM_EXPONENT);
    let swarms: Vec<Vec<Cell>> = match swarms {
        // One swarm standing on the map's centre: every drone's replay keeps every other.
        0 => vec![vec![Cell::new(64, 64); drones]],
        n => (0..n.min(64))
            .map(|_| {
                (0..drones)
                    .map(|_| grid.cell(rng.random_range(0..grid.len())))
                    .collect()
            })
            .collect(),
    };
    let started = Instant::now();
    for swarm in &swarms {
        for id in 0..drones {
            let candidates = round::claim_candidates(&grid, |i| searched[i]);
            let heard = match plan::DEFAULT_RULE.order {
                ClaimOrder::BestFirst | ClaimOrder::Sequenced => swarm.len(),
                ClaimOrder::Ids => id + 1,
            };
            let order: Vec<_> = swarm[..heard]
                .iter()
                .map(|&p| round::Claimant::At(p))
                .collect();
            let det = Detection::CERTAIN;
            let mine = id.min(heard - 1);
            let view = round::ClaimView {
                detection: det,
                scorer: &scorer,
                grid: &grid,
                remaining: &[],
                candidates: &candidates,
            };
            let t = view.target_near(&order, mine);
            black_box(t);
        }
    }
    started.elapsed().as_secs_f64() * 1e9 / (swarms.len() * drones) as f64
}

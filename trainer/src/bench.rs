//! `swarm-train bench`: training throughput and the cost of one decision with a loaded policy.

use std::hint::black_box;
use std::time::Instant;

use coordinator_free::action::valid_mask;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::guidance::{CLAIM_EXPONENT, TargetScorer};
use coordinator_free::observation::observe;
use coordinator_free::poi;
use coordinator_free::policy::best_action;
use coordinator_free::qtable::{Hyperparameters, QTable, QTableMeta, TrainingInfo};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use swarm_assets as bundled;

use crate::SimRng;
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
            "training:  {:>12.0} drone-moves/s ({:.0} episodes/s)",
            self.moves_per_second, self.episodes_per_second
        )?;
        writeln!(
            f,
            "decision:  {:>12.1} ns (observe + choose, loaded table)",
            self.decide_ns
        )?;
        write!(
            f,
            "table:     {:>12} entries, {} bytes, loads in {:.2} ms",
            self.table_entries, self.table_bytes, self.table_load_ms
        )
    }
}

/// Runs both measurements on `grid` (single-threaded).
pub fn run(grid: &Grid, episodes: u64, decisions: u64) -> BenchReport {
    let maps = [TrainingMap::new(
        "bench".into(),
        grid.clone(),
        poi::DEFAULT_COUNT,
    )];
    let cfg = TrainConfig {
        episodes: episodes.max(1),
        ..TrainConfig::default()
    };
    let mut table = QTable::new();
    let started = Instant::now();
    let history = train(&maps, &cfg, &mut table, |_, _| {});
    let seconds = started.elapsed().as_secs_f64();
    let moves: u64 = history.iter().map(|s| s.moves).sum();

    let meta = QTableMeta {
        encoding: coordinator_free::observation::ENCODING.into(),
        hyperparameters: Hyperparameters {
            alpha: 0.1,
            gamma: 0.9,
            beta: 0.6,
        },
        training: TrainingInfo {
            episodes: cfg.episodes,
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
    let load_started = Instant::now();
    let loaded = QTable::from_bytes("bench", &bytes)
        .map(|(t, _)| t)
        .unwrap_or_default();
    let table_load_ms = load_started.elapsed().as_secs_f64() * 1e3;

    // Decisions on a half-searched map from many positions, with three other drones around.
    let mut rng = SimRng::seed_from_u64(99);
    let mut values = grid.weights().to_vec();
    for v in values.iter_mut() {
        if rng.random_bool(0.5) {
            *v = -2.0;
        }
    }
    let pois = &maps[0].pois;
    let positions: Vec<[Cell; 4]> = (0..1024)
        .map(|_| {
            let c = grid.cell(rng.random_range(0..grid.len()));
            let near = |rng: &mut SimRng| {
                let n = Cell::new(
                    c.x + rng.random_range(-2..=2),
                    c.y + rng.random_range(-2..=2),
                );
                if grid.contains(n) { n } else { c }
            };
            [c, near(&mut rng), near(&mut rng), near(&mut rng)]
        })
        .collect();
    let decisions = decisions.max(1);
    let started = Instant::now();
    for i in 0..decisions {
        let p = &positions[(i as usize) & 1023];
        let pos = p[0];
        let guide = poi::nearest(pos, pois.iter().copied());
        let key = observe(grid, &values, pos, guide, p[1..].iter().copied()).key();
        black_box(best_action(
            &loaded.get(key),
            valid_mask(grid, pos),
            &mut rng,
        ));
    }
    let decide_ns = started.elapsed().as_secs_f64() * 1e9 / decisions as f64;

    let default_policy = bundled::policy().map(|(p, _)| p).unwrap_or_default();
    let started = Instant::now();
    for i in 0..decisions {
        let p = &positions[(i as usize) & 1023];
        let obs = observe(grid, &values, p[0], Some(p[1]), p[1..].iter().copied());
        black_box(default_policy.decide(&obs, valid_mask(grid, p[0]), &mut rng));
    }
    let decide_default_ns = started.elapsed().as_secs_f64() * 1e9 / decisions as f64;

    let scorer = TargetScorer::with_exponent(grid, CLAIM_EXPONENT);
    let candidates: Vec<u32> = (0..grid.len() as u32)
        .filter(|&i| values[i as usize] > 0.0)
        .collect();
    let targets = (decisions / 10).max(1);
    let started = Instant::now();
    for i in 0..targets {
        let p = &positions[(i as usize) & 1023];
        black_box(scorer.best(grid, &candidates, p[0], &p[1..]));
    }
    let claim_target_ns = started.elapsed().as_secs_f64() * 1e9 / targets as f64;

    BenchReport {
        moves_per_second: moves as f64 / seconds,
        episodes_per_second: cfg.episodes as f64 / seconds,
        decide_ns,
        decide_default_ns,
        claim_target_ns,
        table_load_ms,
        table_entries: loaded.len(),
        table_bytes: bytes.len(),
    }
}

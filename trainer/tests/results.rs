//! The headline results, as regression tests: seed mode lands near the thesis, the default policy far
//! beyond it. Small episode counts keep them fast; docs/benchmarks.md has the full measurements.

use coordinator_free::heatmap::GridSpec;
use coordinator_free::poi;
use swarm_assets as bundled;
use trainer::eval::{self, EvalConfig};
use trainer::train::{TrainConfig, TrainingMap, train};
use trainer::world::Rules;

#[test]
fn seed_mode_lands_near_the_thesis() {
    let grid = bundled::heatmap(&GridSpec {
        round: true,
        ..Default::default()
    })
    .unwrap();
    let cfg = TrainConfig {
        rules: Rules::THESIS_CODE,
        ..TrainConfig::default()
    };
    let maps = [TrainingMap::new(
        "seed-default".into(),
        grid.clone(),
        cfg.pois,
    )];
    let mut table = coordinator_free::qtable::QTable::new();
    train(&maps, &cfg, &mut table, |_, _| {});
    let policy = coordinator_free::policy::Policy {
        table,
        encoding: Default::default(),
    };
    let eval_cfg = EvalConfig {
        episodes: 40,
        rules: Rules::THESIS_CODE,
        ..EvalConfig::default()
    };
    let pois = poi::place(&grid, grid.weights(), eval_cfg.pois);
    let results =
        eval::run_episodes(&grid, &pois, "learned", Some(&policy), &eval_cfg, &|| {}).unwrap();
    let s = eval::summarize("learned", "seed-default", &grid, &eval_cfg, &results);
    // The thesis: 73% success, median 113 rounds.
    assert!(
        (0.5..=1.0).contains(&s.success_rate),
        "success {}",
        s.success_rate
    );
    let median = s
        .rounds_to_target
        .map(|r| r.median)
        .unwrap_or(f64::INFINITY);
    assert!((80.0..=150.0).contains(&median), "median {median}");
}

#[test]
fn default_policy_beats_the_thesis_on_its_own_map() {
    let grid = bundled::heatmap(&GridSpec::default()).unwrap();
    let (policy, meta) = bundled::policy().unwrap();
    let rules = trainer::commands::policy_rules(&meta);
    assert_eq!(rules, Rules::CLAIMS);
    let cfg = EvalConfig {
        episodes: 30,
        rules,
        ..EvalConfig::default()
    };
    let pois = poi::place(&grid, grid.weights(), cfg.pois);
    let learned = eval::run_episodes(&grid, &pois, "learned", Some(&policy), &cfg, &|| {}).unwrap();
    let s = eval::summarize("learned", "seed-default", &grid, &cfg, &learned);
    assert_eq!(s.success_rate, 1.0);
    let median = s
        .rounds_to_target
        .map(|r| r.median)
        .unwrap_or(f64::INFINITY);
    assert!(
        median <= 66.0,
        "median {median} (the thesis: 113; claim-greedy about 60)"
    );
    let greedy = eval::run_episodes(&grid, &pois, "sweep-split", None, &cfg, &|| {}).unwrap();
    let g = eval::summarize("sweep-split", "seed-default", &grid, &cfg, &greedy);
    assert!(
        median
            < g.rounds_to_target
                .map(|r| r.median)
                .unwrap_or(f64::INFINITY)
    );
}

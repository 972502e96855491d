//! `eval --radio-range`: with a range the learned drones fly as `DroneCore`s over a network whose links
//! follow it. With a range no map can exceed, that network is perfect and the episodes must be today's
//! exactly (every metric of every episode, time to find and POS curve included); with a short one each
//! drone's map and claims are its own, and drones that cannot hear each other chase one target.

use std::sync::Arc;

use coordinator_free::detection::Detection;
use coordinator_free::grid::Grid;
use coordinator_free::heatmap::GridSpec;
use coordinator_free::interest::Interest;
use coordinator_free::poi;
use swarm_assets as bundled;
use trainer::eval::{self, EpisodeResult, EvalConfig};
use trainer::generate::{MapKind, generate};
use trainer::planner;
use trainer::world::Rules;

fn episodes(grid: &Grid, cfg: &EvalConfig, n: u32) -> (Vec<EpisodeResult>, Vec<EpisodeResult>) {
    let radio = EvalConfig {
        radio_range: Some(10_000.0),
        ..cfg.clone()
    };
    episodes_as(grid, cfg, &radio, n)
}

/// Episodes `0..n` of today's planner under `cfg`, and of the cores under `cores`.
fn episodes_as(
    grid: &Grid,
    cfg: &EvalConfig,
    radio: &EvalConfig,
    n: u32,
) -> (Vec<EpisodeResult>, Vec<EpisodeResult>) {
    let (policy, _) = bundled::policy().expect("the bundled policy");
    let pois = poi::place(grid, grid.weights(), cfg.pois);
    let table = Arc::new(policy.clone());
    let mut learned = planner::by_name("learned", Some(&policy)).expect("learned");
    (0..n)
        .map(|e| {
            let today = eval::run_episode(grid, &pois, learned.as_mut(), cfg, e, true);
            let cores =
                eval::run_radio_episode(grid, &pois, learned.as_mut(), &table, radio, e, true);
            (today, cores)
        })
        .unzip()
}

fn same(a: &EpisodeResult, b: &EpisodeResult) -> bool {
    (
        a.rounds_to_target,
        &a.found_curve,
        a.overlap,
        a.revisits,
        a.time_to_find,
        &a.pos_curve,
        &a.paths,
    ) == (
        b.rounds_to_target,
        &b.found_curve,
        b.overlap,
        b.revisits,
        b.time_to_find,
        &b.pos_curve,
        &b.paths,
    )
}

#[test]
fn an_unlimited_radio_flies_todays_episodes_exactly() {
    let bundled_map = bundled::heatmap(&GridSpec::default()).expect("the bundled map");
    let ring = generate(MapKind::Ring, 16, 3).expect("ring");
    for (name, grid, agents, pod) in [
        ("bundled", &bundled_map, 4, 1.0),
        ("ring-16", &ring, 3, 1.0),
        ("ring-16", &ring, 2, 0.7),
    ] {
        let cfg = EvalConfig {
            agents,
            rules: Rules::CLAIMS,
            detection: Detection::new(pod).expect("a POD"),
            ..EvalConfig::default()
        };
        let (today, cores) = episodes(grid, &cfg, 6);
        for (e, (a, b)) in today.iter().zip(&cores).enumerate() {
            assert!(
                same(a, b),
                "{name}, {agents} drones, POD {pod}, episode {e}:\n{a:?}\n{b:?}"
            );
            assert!(
                a.rounds_to_target.is_some(),
                "{name} episode {e} reached the target"
            );
            assert_eq!(
                b.duplicate_chases,
                Some(0),
                "one network, one holder per target"
            );
        }
    }
}

/// Interest that takes in the whole map is full knowledge: the episodes are today's exactly, and with
/// interest that takes in only the drones' neighbourhood they still all succeed, on what they heard.
#[test]
fn interest_over_the_whole_map_flies_todays_episodes_and_a_narrow_one_still_succeeds() {
    let ring = generate(MapKind::Ring, 24, 5).expect("ring");
    let cfg = EvalConfig {
        agents: 6,
        rules: Rules::CLAIMS,
        ..EvalConfig::default()
    };
    for interest in [Interest::Tiles(24), Interest::Radius(100.0)] {
        let wide = EvalConfig {
            interest: Some(interest),
            ..cfg.clone()
        };
        let (today, cores) = episodes_as(&ring, &cfg, &wide, 4);
        for (e, (a, b)) in today.iter().zip(&cores).enumerate() {
            assert!(same(a, b), "{interest}, episode {e}:\n{a:?}\n{b:?}");
        }
    }
    let narrow = EvalConfig {
        interest: Some(Interest::Tiles(3)),
        ..cfg.clone()
    };
    let (_, cores) = episodes_as(&ring, &cfg, &narrow, 4);
    for (e, r) in cores.iter().enumerate() {
        assert!(r.rounds_to_target.is_some(), "tiles 3, episode {e}: {r:?}");
        assert!(r.duplicate_chases.is_some(), "counted under interest");
    }
    let err = eval::check_radio("sweep", &narrow).expect_err("sweep is no core");
    assert!(err.contains("--tile-cells 3"), "{err}");
}

#[test]
fn a_short_range_lets_drones_chase_one_target_and_still_succeeds() {
    let grid = bundled::heatmap(&GridSpec::default()).expect("the bundled map");
    let (policy, _) = bundled::policy().expect("the bundled policy");
    let pois = poi::place(&grid, grid.weights(), 6);
    let (mut chases, mut overlap_short, mut overlap_wide) = (0, 0, 0);
    let run = |range: f64| {
        let cfg = EvalConfig {
            rules: Rules::CLAIMS,
            radio_range: Some(range),
            episodes: 6,
            ..EvalConfig::default()
        };
        eval::run_episodes(&grid, &pois, "learned", Some(&policy), &cfg, &|| {}).expect("evaluated")
    };
    for (short, wide) in run(2.0).iter().zip(&run(10_000.0)) {
        assert!(
            short.rounds_to_target.is_some(),
            "a 2-cell range still finds 80%"
        );
        chases += short.duplicate_chases.expect("counted under a range");
        overlap_short += short.overlap;
        overlap_wide += wide.overlap;
    }
    assert!(
        chases > 0,
        "no two drones out of range ever chased one target"
    );
    assert!(
        overlap_short > overlap_wide,
        "{overlap_short} cells shared at 2 vs {overlap_wide}"
    );
}

#[test]
fn a_radio_range_refuses_what_the_cores_cannot_fly() {
    let cfg = EvalConfig {
        rules: Rules::CLAIMS,
        radio_range: Some(3.0),
        ..EvalConfig::default()
    };
    let err = eval::check_radio("sweep", &cfg).expect_err("sweep is no core");
    assert!(err.contains("--radio-range"), "{err}");
    let thesis = EvalConfig {
        rules: Rules::THESIS_CODE,
        ..cfg.clone()
    };
    assert!(eval::check_radio("learned", &thesis).is_err());
    assert!(eval::check_radio("learned", &cfg).is_ok());
    assert!(eval::check_radio("sweep", &EvalConfig::default()).is_ok());
}

//! Lockstep under imperfect detection: `DroneCore`s flying with a POD below 1 over a perfect in-memory
//! network fly exactly the simulator's episode at the same POD (`tests/lockstep.rs` proves P = 1).
//!
//! Both sides read remaining probability for their values and claims and count POS toward the target;
//! after every round they must agree on positions, claimed targets and cell values, and finally on the
//! round the POS target was reached.

use std::sync::Arc;

use coordinator_free::detection::Detection;
use coordinator_free::drone::{DroneConfig, DroneCore};
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::heatmap::GridSpec;
use coordinator_free::policy::Policy;
use coordinator_free::round;
use rand::SeedableRng;
use swarm_assets as bundled;
use trainer::SimRng;
use trainer::generate::{MapKind, generate};
use trainer::twin::OwnGenerators;
use trainer::world::{Rules, Spawn, World};

const TICK_MS: u64 = 100;
const TARGET: f64 = 0.8;

fn swarm(
    grid: &Arc<Grid>,
    policy: &Arc<Policy>,
    n: usize,
    seed: u64,
    spawn: Cell,
    pod: Detection,
) -> Vec<DroneCore> {
    (0..n as u16)
        .map(|id| {
            let cfg = DroneConfig {
                id,
                incarnation: 1 + id as u64,
                mission: seed,
                spawn,
                target_found: TARGET,
                cap_rounds: 4 * grid.len() as u32,
                lease_ms: 10 * TICK_MS,
                digest_every: 5,
                battery: None,
                agents: n,
            };
            DroneCore::new(cfg, Arc::clone(grid), Arc::clone(policy)).with_detection(pod)
        })
        .collect()
}

fn deliver(drones: &mut [DroneCore], sent: &[Vec<Vec<u8>>], now: u64) {
    for (from, msgs) in sent.iter().enumerate() {
        for (to, d) in drones.iter_mut().enumerate() {
            if to != from {
                for m in msgs {
                    d.handle_bytes(m, now)
                        .expect("a perfect network delivers valid messages");
                }
            }
        }
    }
}

/// Flies one episode both ways and returns the round the POS target was reached and how many claims
/// went to a cell already searched (a revisit).
fn fly(
    name: &str,
    grid: &Grid,
    policy: &Arc<Policy>,
    n: usize,
    seed: u64,
    pod: Detection,
) -> (Option<u32>, u32) {
    let spawn = Spawn::Together.cells(grid, 1, &mut SimRng::seed_from_u64(seed))[0];
    let shared = Arc::new(grid.clone());
    let mut drones = swarm(&shared, policy, n, seed, spawn, pod);
    let spawns = vec![spawn; n];
    let mut world = World::with_detection(grid, &spawns, &[], None, Rules::CLAIMS, pod);
    let mut sim = OwnGenerators::new(policy, n, seed);
    let ready: Vec<Vec<Vec<u8>>> = drones
        .iter()
        .map(|d| vec![d.waiting_state(true).encode()])
        .collect();
    deliver(&mut drones, &ready, 0);
    let (mut reached, mut revisits) = (None, 0);
    while reached.is_none() && world.round < 4 * grid.len() as u32 {
        let now = (world.round as u64 + 1) * TICK_MS;
        let (mut sent, mut targets) = (Vec::new(), Vec::new());
        for d in drones.iter_mut() {
            let t = d.tick(now);
            targets.push(t.target);
            sent.push(t.out.iter().map(|m| m.encode()).collect::<Vec<_>>());
        }
        revisits += targets
            .iter()
            .flatten()
            .filter(|&&t| world.is_visited(t))
            .count() as u32;
        world.play_round(&mut sim);
        deliver(&mut drones, &sent, now);
        let r = world.round;
        for (id, d) in drones.iter().enumerate() {
            assert_eq!(
                d.pos(),
                world.drones[id].pos,
                "{name}: drone {id} position after round {r}"
            );
            assert_eq!(
                targets[id],
                world.target(id),
                "{name}: drone {id} target in round {r}"
            );
            let values = round::map_values_with(pod, grid, d.map(), spawn);
            assert_eq!(
                values, world.values,
                "{name}: drone {id}'s values after round {r}"
            );
            let (pos, sim_pos) = (d.found(), world.found());
            assert!(
                (pos - sim_pos).abs() < 1e-9,
                "{name}: drone {id} POS {pos} vs {sim_pos}"
            );
        }
        if world.found() >= TARGET {
            reached = Some(world.round);
        }
    }
    for (id, d) in drones.iter().enumerate() {
        assert_eq!(
            d.reached_round(),
            reached,
            "{name}: drone {id}'s rounds to the POS target"
        );
    }
    (reached, revisits)
}

#[test]
fn lockstep_swarm_flies_the_simulators_episode_below_certain_detection() {
    let policy = Arc::new(bundled::policy().expect("the bundled policy").0);
    let maps = [
        (
            "bundled-30x30",
            bundled::heatmap(&GridSpec::default()).expect("bundled heatmap"),
        ),
        ("peaks-24", generate(MapKind::Peaks, 24, 4).expect("peaks")),
        ("ring-16", generate(MapKind::Ring, 16, 3).expect("ring")),
    ];
    let mut revisit_claims = 0;
    for (map, grid) in &maps {
        for pod in [0.5, 0.8] {
            for (n, seed) in [(1, 1), (3, 2), (4, 3)] {
                let name = format!("{map}, {n} drones, seed {seed}, POD {pod}");
                let d = Detection::new(pod).expect("pod");
                let (reached, revisits) = fly(&name, grid, &policy, n, seed, d);
                assert!(reached.is_some(), "{name}: hit the cap");
                revisit_claims += revisits;
            }
        }
    }
    // The drones agreed on claims that send a drone back over searched cells, not only on fresh ones.
    assert!(revisit_claims > 0, "no claim went to a searched cell");
}

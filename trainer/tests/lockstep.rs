//! Lockstep: N `DroneCore`s over a perfect in-memory network fly exactly the simulator's episode.
//!
//! Every message a drone publishes in a tick reaches every other drone (through the wire format) before
//! the next tick, and all drones tick with the same `now`. The simulator (`World` under the `claims`
//! rules, the learned planner with the bundled default policy) plays the same spawns, each drone breaking
//! ties with the generator its `DroneCore` uses. After every round both sides must agree on every
//! position and battery, every claimed target (as chosen and as every drone heard it), the searched set
//! and the cell values (and the found share, which under imperfect detection is the POS), and finally on
//! the round the target was reached. Below P = 1 both sides read remaining probability for their values
//! and claims, and may send drones back over searched cells.

use std::sync::Arc;

use coordinator_free::battery::{BatteryConfig, Mode, ReturnRule};
use coordinator_free::detection::Detection;
use coordinator_free::drone::{DroneConfig, DroneCore};
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::guidance::{TargetScorer, claim_exponent};
use coordinator_free::heatmap::GridSpec;
use coordinator_free::map_layer::MapLayer;
use coordinator_free::plan::reach::REPLAY_RADIUS;
use coordinator_free::policy::Policy;
use coordinator_free::round::{self, Claimant};
use rand::SeedableRng;
use swarm_assets as bundled;
use swarm_proto::{Body, Clue, Envelope, Header, Layer, MapUpdate, OPERATOR_ID, PROTOCOL_VERSION};
use trainer::SimRng;
use trainer::generate::{MapKind, generate};
use trainer::twin::OwnGenerators;
use trainer::world::{Rules, Spawn, World};

const TICK_MS: u64 = 100;
const TARGET: f64 = 0.8;

/// One episode to fly both ways.
struct Case {
    name: String,
    grid: Grid,
    drones: usize,
    seed: u64,
    battery: Option<BatteryConfig>,
    /// The probability of detection both sides fly under.
    pod: Detection,
    /// An operator's map update both sides apply before the given round.
    update: Option<(u32, MapUpdate)>,
}

/// How both sides ended.
#[derive(Debug, PartialEq)]
struct Outcome {
    /// The round after which the target was reached.
    reached: Option<u32>,
    /// Whether some drone recharged at home.
    recharged: bool,
    /// Claims that went to a cell already searched (a revisit).
    revisits: u32,
    /// Rounds in which some drone's target, from its bounded replay (`plan::reach`), differed from
    /// the one the unbounded joint plan gives it: the bound was at work.
    bounded: u32,
}

/// The round cap: W*H, four times that below P = 1 (a cell may need several passes).
fn cap_of(case: &Case) -> u32 {
    let cells = case.grid.len() as u32;
    if case.pod.is_certain() {
        cells
    } else {
        4 * cells
    }
}

fn spawn_of(case: &Case) -> Cell {
    let mut rng = SimRng::seed_from_u64(case.seed);
    Spawn::Together.cells(&case.grid, 1, &mut rng)[0]
}

fn swarm(case: &Case, grid: &Arc<Grid>, policy: &Arc<Policy>, spawn: Cell) -> Vec<DroneCore> {
    (0..case.drones as u16)
        .map(|id| {
            let cfg = DroneConfig {
                id,
                incarnation: 1 + id as u64,
                mission: case.seed,
                spawn,
                target_found: TARGET,
                cap_rounds: cap_of(case),
                lease_ms: 10 * TICK_MS,
                digest_every: 5,
                battery: case.battery,
                agents: case.drones,
            };
            DroneCore::new(cfg, Arc::clone(grid), Arc::clone(policy)).with_detection(case.pod)
        })
        .collect()
}

/// Delivers every drone's messages to every other drone, through the wire format.
fn deliver(drones: &mut [DroneCore], sent: &[Vec<Vec<u8>>], now: u64) {
    for (from, msgs) in sent.iter().enumerate() {
        for (to, d) in drones.iter_mut().enumerate() {
            if to == from {
                continue;
            }
            for m in msgs {
                d.handle_bytes(m, now)
                    .expect("a perfect network delivers only valid messages");
            }
        }
    }
}

/// Checks one round's end: positions, batteries, targets chosen and heard, the searched set, the cell
/// values and the found share.
fn check_round(case: &Case, world: &World, drones: &[DroneCore], targets: &[Option<Cell>]) {
    let r = world.round;
    let name = &case.name;
    for (id, d) in drones.iter().enumerate() {
        let sim = &world.drones[id];
        assert_eq!(
            d.pos(),
            sim.pos,
            "{name}: drone {id} position after round {r}"
        );
        assert_eq!(
            targets[id],
            world.target(id),
            "{name}: drone {id} target in round {r}"
        );
        assert_eq!(
            d.battery(),
            sim.battery,
            "{name}: drone {id} battery after round {r}"
        );
    }
    let grid = world.grid;
    for (k, d) in drones.iter().enumerate() {
        let values = round::map_values_with(case.pod, grid, d.map(), d.config().spawn);
        assert_eq!(
            values, world.values,
            "{name}: drone {k}'s cell values after round {r}"
        );
        let (found, sim_found) = (d.found(), world.found());
        assert!(
            (found - sim_found).abs() < 1e-9,
            "{name}: drone {k} found {found} vs {sim_found} after round {r}"
        );
        for i in 0..grid.len() {
            assert_eq!(
                d.map().is_searched(i),
                world.is_visited(grid.cell(i)),
                "{name}: drone {k}'s map at cell {} after round {r}",
                grid.cell(i)
            );
        }
        // Every drone heard every other's claim: the target it still holds after its move. Below P = 1
        // that includes a claim on a cell some drone reached before (a second pass).
        for (j, sim) in world.drones.iter().enumerate() {
            if j == k {
                continue;
            }
            // At P = 1 a reached cell ends every claim on it: under the bounded replay two far drones
            // can share a target (`plan::reach`), and the one that lands on it first ends the other's.
            let reached_by_other = |t: Cell| {
                case.pod.is_certain()
                    && world
                        .drones
                        .iter()
                        .enumerate()
                        .any(|(i, o)| i != j && o.pos == t && world.target(i) == Some(t))
            };
            let held = world
                .target(j)
                .filter(|&t| t != sim.pos && !reached_by_other(t));
            let heard = d.claims().claim_of(j as u16).map(|c| grid.cell(c as usize));
            assert_eq!(
                heard, held,
                "{name}: drone {k}'s view of drone {j}'s claim after round {r}"
            );
        }
    }
}

/// Flies `case` on both sides in lockstep and returns how it ended.
fn fly(case: &Case, policy: &Arc<Policy>) -> Outcome {
    let spawn = spawn_of(case);
    let grid = Arc::new(case.grid.clone());
    let mut drones = swarm(case, &grid, policy, spawn);
    let spawns = vec![spawn; case.drones];
    let layer = case.update.as_ref().map(|(round, u)| {
        let l = MapLayer::new(&case.grid, u.clone()).expect("a valid update");
        (*round, l, operator_message(case.seed, u))
    });
    let mut world = World::with_detection(
        &case.grid,
        &spawns,
        &[],
        case.battery,
        Rules::CLAIMS,
        case.pod,
    );
    // The simulator's side: the learned planner, each drone drawing from its own generator.
    let mut sim = OwnGenerators::new(policy, case.drones, case.seed);
    // Before the first move every drone hears every other one (the node waits for that).
    let ready: Vec<Vec<Vec<u8>>> = drones
        .iter()
        .map(|d| vec![d.waiting_state(true).encode()])
        .collect();
    deliver(&mut drones, &ready, 0);
    let cap = cap_of(case);
    let mut reached = None;
    let mut recharged = false;
    let mut revisits = 0;
    let mut bounded = 0;
    while reached.is_none() && world.round < cap {
        let now = (world.round as u64 + 1) * TICK_MS;
        if let Some((_, l, msg)) = layer.as_ref().filter(|(r, ..)| *r == world.round) {
            // The operator's update reaches every drone between two ticks, as it does the simulator.
            world.apply_layer(l);
            for d in drones.iter_mut() {
                d.handle_bytes(msg, now).expect("the operator's update");
                assert_eq!(d.update_version(), l.version(), "{}", case.name);
            }
        }
        let mut sent = Vec::with_capacity(drones.len());
        let mut targets = Vec::with_capacity(drones.len());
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
        let joint = case
            .update
            .is_none()
            .then(|| unbounded_targets(case, &world));
        world.play_round(&mut sim);
        let by_world: Vec<_> = (0..case.drones).map(|id| world.target(id)).collect();
        bounded += u32::from(joint.is_some_and(|j| j != by_world));
        deliver(&mut drones, &sent, now);
        check_round(case, &world, &drones, &targets);
        recharged |= world.drones.iter().any(|d| {
            d.battery
                .is_some_and(|b| matches!(b.mode, Mode::Charging(_)))
        });
        if world.found() >= TARGET {
            reached = Some(world.round);
        }
    }
    for (id, d) in drones.iter().enumerate() {
        assert_eq!(
            d.reached_round(),
            reached,
            "{}: drone {id}'s rounds to target",
            case.name
        );
        assert_eq!(
            d.dropped().total(),
            0,
            "{}: drone {id} dropped a message",
            case.name
        );
    }
    Outcome {
        reached,
        recharged,
        revisits,
        bounded,
    }
}

/// The targets the unbounded joint plan gives every drone from where they stand at the start of the
/// world's next round (what the simulator ran before the replay was bounded).
fn unbounded_targets(case: &Case, world: &World) -> Vec<Option<Cell>> {
    let grid = world.grid;
    let scorer = TargetScorer::with_exponent(grid, claim_exponent(case.pod));
    let candidates =
        round::claim_candidates_with(case.pod, grid, |i| world.is_visited(grid.cell(i)));
    let order = world.drones.iter().map(|d| Claimant::At(d.pos));
    let mut targets = Vec::new();
    let remaining = world.remaining();
    round::claim_targets_with(
        case.pod,
        &scorer,
        grid,
        remaining,
        &candidates,
        order,
        &mut targets,
    );
    targets
}

/// The operator's update as it travels.
fn operator_message(mission: u64, u: &MapUpdate) -> Vec<u8> {
    Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission,
            sender: OPERATOR_ID,
            incarnation: 1,
        },
        body: Body::MapUpdate(u.clone()),
    }
    .encode()
}

/// An episode at P = 1 with no battery and no update.
fn certain(name: String, grid: Grid, drones: usize, seed: u64) -> Case {
    Case {
        name,
        grid,
        drones,
        seed,
        battery: None,
        pod: Detection::CERTAIN,
        update: None,
    }
}

fn battery(capacity: u32, rule: ReturnRule) -> Option<BatteryConfig> {
    Some(BatteryConfig {
        capacity,
        recharge_rounds: 3,
        rule,
    })
}

/// The `w` x `h` window of a generated `n` x `n` map (anchored at the origin, sliding along one axis)
/// that holds the most weight.
fn cut(kind: MapKind, n: usize, seed: u64, w: usize, h: usize) -> Grid {
    let g = generate(kind, n, seed).expect("a generated map");
    let window = |dx: usize, dy: usize| -> Vec<f32> {
        (0..w * h)
            .map(|i| g.weights()[(dy + i / w) * n + dx + i % w])
            .collect()
    };
    let offsets = (0..=n - w)
        .map(|dx| (dx, 0))
        .chain((0..=n - h).map(|dy| (0, dy)));
    let best = offsets
        .map(|(dx, dy)| window(dx, dy))
        .max_by(|a, b| a.iter().sum::<f32>().total_cmp(&b.iter().sum::<f32>()))
        .expect("a window");
    Grid::new(w, h, best).expect("a cut map with weight")
}

fn maps() -> Vec<(String, Grid)> {
    let bundled = bundled::heatmap(&GridSpec::default()).expect("the bundled heatmap");
    vec![
        ("bundled-30x30".into(), bundled),
        (
            "ring-16".into(),
            generate(MapKind::Ring, 16, 3).expect("ring"),
        ),
        (
            "peaks-24".into(),
            generate(MapKind::Peaks, 24, 4).expect("peaks"),
        ),
        ("river-32x18".into(), cut(MapKind::River, 32, 5, 32, 18)),
        ("trail-12x28".into(), cut(MapKind::Trail, 28, 6, 12, 28)),
    ]
}

fn policy() -> Arc<Policy> {
    Arc::new(bundled::policy().expect("the bundled policy").0)
}

#[test]
fn lockstep_swarm_flies_the_simulators_episode() {
    let policy = policy();
    let mut flown = 0;
    for (map, grid) in maps() {
        for drones in [1, 2, 4, 8] {
            for seed in [1u64, 2] {
                let name = format!("{map}, {drones} drones, seed {seed}, no battery");
                let case = certain(name, grid.clone(), drones, seed);
                let out = fly(&case, &policy);
                // The default policy reaches the target on all of these: rounds to target compared.
                assert!(out.reached.is_some(), "{}: hit the cap", case.name);
                flown += 1;
            }
        }
    }
    assert_eq!(flown, 40);
}

#[test]
fn lockstep_holds_with_batteries_that_recharge() {
    let policy = policy();
    let (mut flown, mut recharged, mut reached) = (0, 0, 0);
    for (map, grid) in maps() {
        let span = grid.width().max(grid.height()) as u32;
        // One span of moves rarely lasts for the search; two spans always reach any cell and come back.
        for capacity in [span, 2 * span] {
            for (drones, seed, rule) in [
                (1, 3, ReturnRule::Safe { margin: 2 }),
                (2, 4, ReturnRule::Safe { margin: 0 }),
                (4, 5, ReturnRule::Safe { margin: 2 }),
                (8, 6, ReturnRule::Threshold(40.0)),
            ] {
                let case = Case {
                    name: format!("{map}, {drones} drones, seed {seed}, battery {capacity} {rule}"),
                    grid: grid.clone(),
                    drones,
                    seed,
                    battery: battery(capacity, rule),
                    pod: Detection::CERTAIN,
                    update: None,
                };
                let out = fly(&case, &policy);
                flown += 1;
                recharged += u32::from(out.recharged);
                reached += u32::from(out.reached.is_some());
            }
        }
    }
    assert_eq!(flown, 40);
    assert!(
        recharged >= 20,
        "drones recharged in only {recharged} of 40 episodes"
    );
    assert!(
        reached >= 20,
        "only {reached} of 40 episodes reached the target"
    );
}

#[test]
fn lockstep_holds_below_certain_detection() {
    let policy = policy();
    let mut revisits = 0;
    // The bundled map, ring-16 and peaks-24.
    for (map, grid) in maps().into_iter().take(3) {
        for pod in [0.5, 0.8] {
            for (drones, seed) in [(1, 1), (3, 2), (4, 3)] {
                let case = Case {
                    name: format!("{map}, {drones} drones, seed {seed}, POD {pod}"),
                    grid: grid.clone(),
                    drones,
                    seed,
                    battery: None,
                    pod: Detection::new(pod).expect("a POD in (0, 1]"),
                    update: None,
                };
                let out = fly(&case, &policy);
                assert!(out.reached.is_some(), "{}: hit the cap", case.name);
                revisits += out.revisits;
            }
        }
    }
    // The drones agreed on claims that send a drone back over searched cells, not only on fresh ones.
    assert!(revisits > 0, "no claim went to a searched cell");
}

#[test]
fn lockstep_holds_across_an_operator_update() {
    let policy = policy();
    let mut changed = 0;
    for (map, grid) in maps().into_iter().take(3) {
        let w = grid.width() as u16;
        // A clue far from the heaviest corner, and a whole new heatmap: the prior mirrored.
        let clue = Layer::Clues(vec![Clue {
            x: w - 2,
            y: 1,
            radius: w / 5,
            weight: 40.0,
        }]);
        let mirrored = Layer::Heatmap(
            (0..grid.len())
                .map(|i| grid.weights()[grid.len() - 1 - i])
                .collect(),
        );
        for (kind, layer) in [("clue", clue), ("heatmap", mirrored)] {
            for (drones, seed, pod) in [(1, 1, 1.0), (4, 2, 1.0), (3, 3, 0.5)] {
                let update = MapUpdate {
                    version: 7,
                    layer: layer.clone(),
                    signature: vec![],
                };
                let mut case = Case {
                    name: format!("{map}, {drones} drones, seed {seed}, POD {pod}, {kind} at 6"),
                    grid: grid.clone(),
                    drones,
                    seed,
                    battery: None,
                    pod: Detection::new(pod).expect("a POD in (0, 1]"),
                    update: Some((6, update)),
                };
                let with = fly(&case, &policy);
                case.update = None;
                let without = fly(&case, &policy);
                changed += u32::from(with.reached != without.reached);
            }
        }
    }
    // The update changed how the episodes went, not only the values both sides agreed on.
    assert!(
        changed > 0,
        "no update changed an episode's rounds to target"
    );
}

#[test]
fn lockstep_holds_when_drones_fly_beyond_the_replay_radius() {
    let policy = policy();
    // Maps three radii wide: the drones spread out past the radius, so their replays leave some
    // claimants out and some targets differ from the unbounded joint plan's.
    let side = 3 * REPLAY_RADIUS as usize;
    let mut bounded = Vec::new();
    for (kind, drones, seed) in [(MapKind::Mixed, 8, 1u64), (MapKind::Peaks, 6, 2)] {
        let name = format!("{kind:?}-{side}, {drones} drones, seed {seed}");
        let case = certain(
            name,
            generate(kind, side, seed).expect("a map"),
            drones,
            seed,
        );
        let out = fly(&case, &policy);
        assert!(out.reached.is_some(), "{}: hit the cap", case.name);
        bounded.push(out.bounded);
    }
    // On the peaks map (measured: 9 rounds) some round's targets differ from the joint plan's.
    assert!(
        bounded.iter().sum::<u32>() > 0,
        "the bound never changed a target: {bounded:?} rounds"
    );
}

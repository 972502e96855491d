//! Property-based fuzzing of decode + merge: arbitrary bytes, mutated real messages and arbitrary message
//! sequences go into a live `DroneCore`. Nothing may panic, a rejected input never changes the map or the
//! claims, and an accepted one never removes a searched cell. Runs in CI with a bounded number of cases
//! (`PROPTEST_CASES` raises it for a longer fuzzing session).

use std::sync::Arc;

use coordinator_free::drone::{DroneConfig, DroneCore};
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::policy::Policy;
use proptest::prelude::*;
use swarm_proto::{
    Body, ClaimMsg, Digest, DroneCounts, Envelope, Header, Mode, PROTOCOL_VERSION, Searched,
    Snapshot, State, Visit,
};

const MISSION: u64 = 0xf0f0;
/// Drones the mission has: ids 0..4; the generators also name ids beyond.
const AGENTS: usize = 4;

fn drone() -> DroneCore {
    let w: Vec<f32> = (0..100).map(|i| ((i * 7) % 11) as f32).collect();
    let g = Arc::new(Grid::new(10, 10, w).expect("grid"));
    let mut d = DroneCore::new(
        DroneConfig {
            id: 1,
            incarnation: 77,
            mission: MISSION,
            spawn: Cell::new(4, 4),
            target_found: 0.8,
            cap_rounds: 100,
            lease_ms: 1000,
            digest_every: 5,
            battery: None,
            agents: AGENTS,
        },
        g,
        Arc::new(Policy::default()),
    );
    for r in 0..3 {
        d.tick(r * 100);
    }
    d
}

/// Real messages of every kind from a small swarm, as bytes.
fn corpus() -> Vec<Vec<u8>> {
    let mut d = drone();
    let mut out: Vec<Vec<u8>> = Vec::new();
    for r in 3..8 {
        out.extend(d.tick(r * 100).out.iter().map(Envelope::encode));
    }
    out.push(d.snapshot(800).encode());
    out.push(d.digest().encode());
    out
}

fn small() -> impl Strategy<Value = u32> {
    prop_oneof![0u32..120, any::<u32>()]
}

fn visits() -> impl Strategy<Value = Vec<Visit>> {
    prop::collection::vec(
        (small(), 0u32..5).prop_map(|(cell, count)| Visit { cell, count }),
        0..4,
    )
}

/// A drone id: mostly the mission's, sometimes just past it, sometimes anything.
fn id() -> impl Strategy<Value = u16> {
    prop_oneof![8 => 0u16..AGENTS as u16, 1 => AGENTS as u16..AGENTS as u16 + 2, 1 => any::<u16>()]
}

fn bits() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        prop::collection::vec(any::<u8>(), 13..=13),
        prop::collection::vec(any::<u8>(), 0..20),
    ]
}

fn body() -> impl Strategy<Value = Body> {
    let mode = prop_oneof![
        Just(Mode::Waiting),
        Just(Mode::Searching),
        Just(Mode::Done),
        Just(Mode::Ready),
        Just(Mode::Dead),
    ];
    let claim = || (0u32..50, small()).prop_map(|(round, cell)| ClaimMsg { round, cell });
    prop_oneof![
        (
            0u32..50,
            0u16..12,
            0u16..12,
            mode,
            prop::option::of(small())
        )
            .prop_map(|(round, x, y, mode, target)| Body::State(State {
                round,
                x,
                y,
                battery: None,
                mode,
                target,
                update: 0,
            })),
        (0u32..50, 0u32..50, visits()).prop_map(|(seq, round, visits)| Body::Searched(Searched {
            seq,
            round,
            visits
        })),
        claim().prop_map(Body::Claim),
        claim().prop_map(Body::Release),
        claim().prop_map(Body::Reached),
        (0u32..50, bits()).prop_map(|(round, bits)| Body::Digest(Digest {
            round,
            searched: 0,
            bits
        })),
        (
            0u32..50,
            bits(),
            prop::collection::vec(
                (id(), visits()).prop_map(|(drone, visits)| DroneCounts { drone, visits }),
                0..AGENTS + 2
            ),
            prop::collection::vec((id(), 0u64..3, 0u32..50, small()), 0..AGENTS + 2),
        )
            .prop_map(|(round, bits, counts, claims)| Body::Snapshot(Snapshot {
                round,
                bits,
                counts,
                claims,
                update: None,
            })),
    ]
}

fn envelope() -> impl Strategy<Value = Envelope> {
    (
        prop_oneof![9 => Just(PROTOCOL_VERSION), 1 => any::<u16>()],
        prop_oneof![9 => Just(MISSION), 1 => any::<u64>()],
        id(),
        0u64..3,
        body(),
    )
        .prop_map(|(version, mission, sender, incarnation, body)| Envelope {
            header: Header {
                version,
                mission,
                sender,
                incarnation,
            },
            body,
        })
}

/// Feeds bytes in; checks the rules; returns whether they were accepted.
fn feed(d: &mut DroneCore, bytes: &[u8], now: u64) -> Result<bool, TestCaseError> {
    let (map, claims) = (d.map().clone(), d.claims().clone());
    let ok = d.handle_bytes(bytes, now).is_ok();
    // Counters and claims exist only for the mission's drones, whatever was sent.
    prop_assert!(
        d.map()
            .drone_counts()
            .iter()
            .all(|c| (c.drone as usize) < AGENTS)
    );
    prop_assert!(d.claims().entries().all(|(h, _)| (h as usize) < AGENTS));
    if ok {
        for i in 0..map.len() {
            prop_assert!(
                !map.is_searched(i) || d.map().is_searched(i),
                "cell {i} lost"
            );
        }
    } else {
        prop_assert_eq!(&map, d.map(), "a rejected input changed the map");
        prop_assert_eq!(&claims, d.claims(), "a rejected input changed the claims");
    }
    Ok(ok)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic_or_change_state_when_rejected(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let mut d = drone();
        feed(&mut d, &bytes, 300)?;
    }

    #[test]
    fn mutated_real_messages_never_panic(pick in any::<prop::sample::Index>(), edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..6)) {
        let c = corpus();
        let mut bytes = c[pick.index(c.len())].clone();
        for (at, b, op) in edits {
            let i = at.index(bytes.len() + 1);
            match op {
                0 if i < bytes.len() => bytes[i] = b,
                1 => bytes.insert(i, b),
                _ => bytes.truncate(i),
            }
        }
        let mut d = drone();
        feed(&mut d, &bytes, 300)?;
    }
}

/// Every drone id a message names: its sender, and a snapshot's counters and claim holders.
fn named_ids(env: &Envelope) -> Vec<u16> {
    let mut ids = vec![env.header.sender];
    if let Body::Snapshot(s) = &env.body {
        ids.extend(s.counts.iter().map(|c| c.drone));
        ids.extend(s.claims.iter().map(|c| c.0));
    }
    ids
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// Snapshots and counters naming ids outside the mission, or more entries than it has drones, are
    /// dropped; accepted ones stay within the grid and the mission.
    #[test]
    fn out_of_range_ids_and_oversized_snapshots_are_dropped(env in envelope()) {
        let mut d = drone();
        let ok = feed(&mut d, &env.encode(), 300)?;
        // Its own echo is accepted and ignored, whatever it says.
        if ok && env.header.sender != d.config().id {
            prop_assert!(named_ids(&env).iter().all(|&i| (i as usize) < AGENTS), "{env:?}");
            if let Body::Snapshot(s) = &env.body {
                prop_assert!(s.counts.len() <= AGENTS && s.claims.len() <= AGENTS);
            }
        }
    }

    /// Arbitrary message sequences interleaved with ticks and liveliness events.
    #[test]
    fn arbitrary_message_sequences_keep_the_rules(msgs in prop::collection::vec((envelope(), 0u8..10), 1..60)) {
        let mut d = drone();
        let mut now = 300;
        for (env, op) in msgs {
            now += 37;
            match op {
                0 => { d.tick(now); }
                1 => { let _ = d.peer_alive(env.header.sender, env.header.incarnation, now); }
                2 => d.peer_gone(env.header.sender, env.header.incarnation),
                _ => {}
            }
            feed(&mut d, &env.encode(), now)?;
            // Whatever it heard, the drone still decides without panicking, on the grid.
            let t = d.tick(now);
            prop_assert!(t.out.iter().all(|m| Envelope::decode(&m.encode(), MISSION).is_ok()));
            prop_assert!(d.pos().x >= 0 && d.pos().x < 10 && d.pos().y >= 0 && d.pos().y < 10);
        }
    }
}

/// A drone that has flown from the mission's start: it heard a flying peer, so its clock bounds growth.
fn flown_drone() -> DroneCore {
    let mut d = drone();
    let peer = Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: MISSION,
            sender: 2,
            incarnation: 1,
        },
        body: Body::State(State {
            round: 3,
            x: 4,
            y: 4,
            battery: None,
            mode: Mode::Searching,
            target: None,
            update: 0,
        }),
    };
    d.handle(peer, 250).expect("a flying peer");
    d.tick(300);
    assert!(d.growth_bound(300).is_some(), "the clock bounds growth");
    d
}

/// A count: mostly small, sometimes large, sometimes anything.
fn count() -> impl Strategy<Value = u32> {
    prop_oneof![6 => 0u32..4, 2 => 0u32..60, 1 => any::<u32>()]
}

/// A searched set of the 100-cell grid: sparse, dense, or any bytes of the right length.
fn searched_bits() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        prop::collection::btree_set(0usize..100, 0..40).prop_map(|cells| {
            let mut b = vec![0u8; 13];
            for i in cells {
                b[i / 8] |= 1 << (i % 8);
            }
            b
        }),
        prop::collection::vec(any::<u8>(), 13..=13),
    ]
}

fn counters() -> impl Strategy<Value = Vec<DroneCounts>> {
    let visits = prop::collection::vec(
        (0u32..100, count()).prop_map(|(cell, count)| Visit { cell, count }),
        0..30,
    );
    prop::collection::vec(
        (0u16..AGENTS as u16, visits).prop_map(|(drone, visits)| DroneCounts { drone, visits }),
        0..AGENTS,
    )
}

/// Snapshots, deltas and digests with random counters and searched sets, from the mission's drones.
fn growth_body() -> impl Strategy<Value = Body> {
    prop_oneof![
        (0u32..40, searched_bits(), counters()).prop_map(|(round, bits, counts)| {
            Body::Snapshot(Snapshot {
                round,
                bits,
                counts,
                claims: vec![],
                update: None,
            })
        }),
        (0u32..40, prop::collection::vec((0u32..100, count()), 1..3)).prop_map(|(round, v)| {
            Body::Searched(Searched {
                seq: 1,
                round,
                visits: v
                    .into_iter()
                    .map(|(cell, count)| Visit { cell, count })
                    .collect(),
            })
        }),
        (0u32..40, searched_bits()).prop_map(|(round, bits)| Body::Digest(Digest {
            round,
            searched: 0,
            bits
        })),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// Random snapshots and counters from the mission's drones, with time passing: nothing panics, and
    /// however many are accepted, no drone's landings exceed the clock's bound and the searched set
    /// stays within what all the drones could have flown.
    #[test]
    fn random_snapshots_and_counters_never_grow_the_map_beyond_the_bound(
        msgs in prop::collection::vec((0u16..AGENTS as u16, growth_body(), 0u64..150), 1..40)
    ) {
        let mut d = flown_drone();
        let mut now = 300;
        for (sender, body, wait) in msgs {
            now += wait;
            if wait > 100 {
                d.tick(now);
            }
            let env = Envelope {
                header: Header { version: PROTOCOL_VERSION, mission: MISSION, sender, incarnation: 1 },
                body,
            };
            feed(&mut d, &env.encode(), now)?;
            let bound = d.growth_bound(now).expect("still bounded");
            for id in 0..AGENTS as u16 {
                prop_assert!(d.map().landings_of(id) <= bound, "drone {id}: {} > {bound}", d.map().landings_of(id));
            }
            prop_assert!(u64::from(d.map().searched_count()) <= AGENTS as u64 * bound + 1);
        }
    }
}

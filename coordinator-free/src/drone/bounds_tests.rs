//! The growth, path and rate bounds: forged growth is dropped as `implausible`, a flood as
//! `rate_limited`, and honest traffic (a late joiner's catch-up included) passes.

use super::*;
use swarm_proto::{Body, Digest, DroneCounts, Envelope, Header, Searched, Snapshot, State, Visit};

use crate::grid::{Cell, Grid};
use crate::policy::Policy;

const MISSION: u64 = 0xb0b;
const TICK: u64 = 100;

/// The bundled map's size: 900 cells, far more than 4 drones fly in 20 rounds.
fn grid() -> Arc<Grid> {
    let w: Vec<f32> = (0..900).map(|i| ((i * 7) % 11) as f32).collect();
    Arc::new(Grid::new(30, 30, w).expect("grid"))
}

fn cfg(id: DroneId, incarnation: u64) -> DroneConfig {
    DroneConfig {
        id,
        incarnation,
        mission: MISSION,
        spawn: Cell::new(15, 15),
        target_found: 0.8,
        cap_rounds: 500,
        lease_ms: 1000,
        digest_every: 5,
        battery: None,
        agents: 4,
    }
}

fn swarm() -> Vec<DroneCore> {
    let (g, p) = (grid(), Arc::new(Policy::default()));
    (0..4)
        .map(|id| DroneCore::new(cfg(id, 100 + u64::from(id)), Arc::clone(&g), Arc::clone(&p)))
        .collect()
}

/// Rounds `from..to`: every drone ticks at `round x TICK`, then every message reaches every drone.
fn play(drones: &mut [DroneCore], from: u32, to: u32) {
    for r in from..to {
        let now = u64::from(r) * TICK;
        let sent: Vec<Envelope> = drones.iter_mut().flat_map(|d| d.tick(now).out).collect();
        for d in drones.iter_mut() {
            for m in &sent {
                let _ = d.handle_bytes(&m.encode(), now);
            }
        }
    }
    for d in drones.iter() {
        let dr = d.dropped();
        assert_eq!((dr.implausible, dr.rate_limited), (0, 0), "honest play");
    }
}

/// Four drones after 20 rounds, and the time of round 20.
fn flown_20() -> (Vec<DroneCore>, u64) {
    let mut drones = swarm();
    play(&mut drones, 0, 20);
    (drones, 20 * TICK)
}

fn header(d: &DroneCore) -> Header {
    d.state().header
}

fn every_cell() -> Vec<u8> {
    vec![0xff; 900usize.div_ceil(8)]
}

#[test]
fn a_forged_snapshot_with_every_cell_searched_at_round_20_is_dropped() {
    let (drones, now) = flown_20();
    let mut me = drones[0].clone();
    let before = me.map().clone();
    let all = |counts| Envelope {
        header: header(&drones[3]),
        body: Body::Snapshot(Snapshot {
            round: 20,
            bits: every_cell(),
            counts,
            claims: vec![],
            update: None,
        }),
    };
    let mine = DroneCounts {
        drone: 3,
        visits: (0..900).map(|cell| Visit { cell, count: 1 }).collect(),
    };
    // Every cell with drone 3's counters on each, then the searched set alone, then as a digest.
    let digest = Envelope {
        header: header(&drones[3]),
        body: Body::Digest(Digest {
            round: 20,
            searched: 900,
            bits: every_cell(),
        }),
    };
    for forged in [all(vec![mine]), all(vec![]), digest] {
        assert_eq!(me.handle(forged, now), Err(DropReason::Implausible));
    }
    assert_eq!(me.map(), &before, "a forged map merged");
    assert!(!me.is_done());
    assert_eq!(me.dropped().implausible, 3);
    // Drone 3's real snapshot merges.
    assert_eq!(me.handle(drones[3].snapshot(now), now), Ok(()));
}

#[test]
fn relayed_counters_above_a_drones_flight_are_dropped() {
    let (drones, now) = flown_20();
    let mut me = drones[0].clone();
    let before = me.map().clone();
    let real = drones[1].snapshot(now);
    // Drone 1 relays drone 2's counters with 40 landings on the spawn: more than 20 rounds allow.
    let mut forged = real.clone();
    if let Body::Snapshot(s) = &mut forged.body {
        let spawn = grid().index(Cell::new(15, 15)) as u32;
        let c = s.counts.iter_mut().find(|c| c.drone == 2).expect("drone 2");
        c.visits.retain(|v| v.cell != spawn);
        c.visits.push(Visit {
            cell: spawn,
            count: 40,
        });
    }
    assert_eq!(me.handle(forged, now), Err(DropReason::Implausible));
    assert_eq!(me.map(), &before);
    assert_eq!(me.handle(real, now), Ok(()));
}

#[test]
fn a_delta_jumping_across_the_map_is_dropped() {
    let (drones, now) = flown_20();
    let mut me = drones[0].clone();
    let before = me.map().clone();
    let (h1, pos) = (header(&drones[1]), drones[1].pos());
    let g = grid();
    // The corner farthest from drone 1, which said where it was after round 20.
    let far = Cell::new(
        if pos.x < 15 { 29 } else { 0 },
        if pos.y < 15 { 29 } else { 0 },
    );
    let delta = |cell: Cell, count| Envelope {
        header: h1,
        body: Body::Searched(Searched {
            seq: 99,
            round: 20,
            visits: vec![Visit {
                cell: g.index(cell) as u32,
                count,
            }],
        }),
    };
    let state = |round, cell: Cell| Envelope {
        header: h1,
        body: Body::State(State {
            round,
            x: cell.x as u16,
            y: cell.y as u16,
            ..match drones[1].state().body {
                Body::State(s) => s,
                _ => unreachable!("a state"),
            }
        }),
    };
    let reached = Envelope {
        header: h1,
        body: Body::Reached(swarm_proto::ClaimMsg {
            round: 20,
            cell: g.index(far) as u32,
        }),
    };
    for bad in [delta(far, 1), state(21, far), state(400, pos), reached] {
        assert_eq!(me.handle(bad, now), Err(DropReason::Implausible));
    }
    assert_eq!(me.map(), &before);
    // One more landing where it is, in the next round, is what it can fly.
    let count = me.map().count(1, g.index(pos)) + 1;
    assert_eq!(me.handle(delta(pos, count), now), Ok(()));
    assert_eq!(me.map().count(1, g.index(pos)), count);
}

#[test]
fn a_flood_from_one_id_is_rate_limited_and_changes_nothing() {
    let (drones, now) = flown_20();
    let mut me = drones[0].clone();
    let flood = drones[1].state();
    let accepted = (0..10_000)
        .filter(|_| me.handle(flood.clone(), now).is_ok())
        .count() as u64;
    assert!(accepted <= RATE_BURST, "{accepted} accepted");
    assert_eq!(me.dropped().rate_limited, 10_000 - accepted);
    let before = me.map().clone();
    // Its next (valid) delta is refused too, the map unchanged; another drone is unaffected.
    let g = grid();
    let landing = |me: &DroneCore, d: &DroneCore| Envelope {
        header: header(d),
        body: Body::Searched(Searched {
            seq: 99,
            round: 20,
            visits: vec![Visit {
                cell: g.index(d.pos()) as u32,
                count: me.map().count(d.config().id, g.index(d.pos())) + 1,
            }],
        }),
    };
    let (one, two) = (landing(&me, &drones[1]), landing(&me, &drones[2]));
    assert_eq!(me.handle(one.clone(), now), Err(DropReason::RateLimited));
    assert_eq!(me.map(), &before);
    assert_eq!(me.handle(two, now), Ok(()));
    // A second later its budget is back.
    assert_eq!(me.handle(one, now + 1000), Ok(()));
}

#[test]
fn a_late_joiner_never_bounds_growth_by_a_clock_it_cannot_know_but_checks_paths() {
    let (mut drones, now) = flown_20();
    // Drone 2 restarts at round 20: a new process, new incarnation, fresh clock.
    let (g, p) = (grid(), Arc::new(Policy::default()));
    drones[2] = DroneCore::new(cfg(2, 200), Arc::clone(&g), p);
    drones[2].joined_under_way();
    for j in [0, 1, 3] {
        drones[j].peer_gone(2, 102);
    }
    assert_eq!(drones[2].growth_bound(now), None);
    for j in [0, 1, 3] {
        // Its peers' tokens come first (a joiner takes whole maps only from token holders).
        let inc = header(&drones[j]).incarnation;
        drones[2].peer_alive(j as u16, inc, now).expect("token");
        let snap = drones[j].snapshot(now);
        assert_eq!(drones[2].handle(snap, now), Ok(()), "catch-up from {j}");
    }
    // The swarm flies on with it; nothing honest is refused, by it or by the others (`play` checks).
    play(&mut drones, 20, 40);
    assert_eq!(drones[2].growth_bound(40 * TICK), None, "20 rounds behind");
    assert!(drones[0].growth_bound(40 * TICK).is_some());
    let (h1, pos) = (header(&drones[1]), drones[1].pos());
    let far = Cell::new(
        if pos.x < 15 { 29 } else { 0 },
        if pos.y < 15 { 29 } else { 0 },
    );
    let jump = Envelope {
        header: h1,
        body: Body::Searched(Searched {
            seq: 99,
            round: 40,
            visits: vec![Visit {
                cell: g.index(far) as u32,
                count: 1,
            }],
        }),
    };
    assert_eq!(
        drones[2].handle(jump, 40 * TICK),
        Err(DropReason::Implausible)
    );
}

#[test]
fn a_hung_receivers_clock_runs_on() {
    let (mut drones, now) = flown_20();
    let before = drones[0].growth_bound(now).expect("bounded");
    // Hung for 3 s (past the 1 s lease): the peers flew 30 rounds meanwhile, and so did its clock.
    let t = drones[0].tick(now + 3000);
    assert!(t.rejoined);
    let after = drones[0].growth_bound(now + 3000).expect("bounded");
    assert!(after >= before + 30, "{before} -> {after}");
}

#[test]
fn a_late_joiner_its_shell_did_not_tell_finds_out_from_its_peers_rounds() {
    let (mut drones, now) = flown_20();
    let (g, p) = (grid(), Arc::new(Policy::default()));
    drones[2] = DroneCore::new(cfg(2, 200), g, p);
    for j in [0, 1, 3] {
        drones[j].peer_gone(2, 102);
        let inc = header(&drones[j]).incarnation;
        drones[2].peer_alive(j as u16, inc, now).expect("token");
        let snap = drones[j].snapshot(now);
        assert_eq!(drones[2].handle(snap, now), Ok(()));
    }
    // Its peers fly 20 rounds ahead of its own clock: more than the slack, so it bounds nothing.
    play(&mut drones, 20, 30);
    assert_eq!(drones[2].growth_bound(30 * TICK), None);
}

#[test]
fn a_joiner_takes_a_whole_map_only_from_a_token_holder() {
    let (mut drones, now) = flown_20();
    let (g, p) = (grid(), Arc::new(Policy::default()));
    drones[2] = DroneCore::new(cfg(2, 200), Arc::clone(&g), p);
    drones[2].joined_under_way();
    // Drone 3's words arrive before its token: a second process speaking first as drone 3 (a stolen
    // credential) would be taken for it, so its whole map is refused and takes no id.
    let snap = drones[3].snapshot(now);
    let before = drones[2].map().clone();
    assert_eq!(
        drones[2].handle(snap.clone(), now),
        Err(DropReason::Unvouched)
    );
    assert_eq!(drones[2].map(), &before);
    let inc = header(&drones[3]).incarnation;
    drones[2].peer_alive(3, inc, now).expect("token");
    assert_eq!(drones[2].handle(snap, now), Ok(()));
    assert!(drones[2].map().searched_count() > before.searched_count());
}

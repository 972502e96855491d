use super::*;
use proptest::prelude::*;
use swarm_proto::{
    Body, ClaimMsg, Digest, DroneCounts, DroneId, Envelope, Header, Mode, PROTOCOL_VERSION,
    Searched, Snapshot, State, Visit,
};

use crate::grid::{Cell, Grid};
use crate::policy::Policy;

const MISSION: u64 = 0xfeed;

fn grid() -> Arc<Grid> {
    let w: Vec<f32> = (0..100).map(|i| ((i * 7) % 11) as f32).collect();
    Arc::new(Grid::new(10, 10, w).expect("grid"))
}

fn cfg(id: DroneId) -> DroneConfig {
    DroneConfig {
        id,
        incarnation: 100 + id as u64,
        mission: MISSION,
        spawn: Cell::new(5, 5),
        target_found: 0.8,
        cap_rounds: 100,
        lease_ms: 1000,
        digest_every: 5,
        battery: None,
        agents: 8,
    }
}

fn swarm(n: u16) -> Vec<DroneCore> {
    let (g, t) = (grid(), Arc::new(Policy::default()));
    (0..n)
        .map(|id| DroneCore::new(cfg(id), Arc::clone(&g), Arc::clone(&t)))
        .collect()
}

/// Plays rounds in-process: every drone ticks, then every message reaches every other drone.
fn play(drones: &mut [DroneCore], rounds: u32) {
    for r in 0..rounds {
        let now = r as u64 * 100;
        let mut sent = Vec::new();
        for d in drones.iter_mut() {
            sent.extend(d.tick(now).out);
        }
        for d in drones.iter_mut() {
            for m in &sent {
                // Through the wire format, as the node does.
                let _ = d.handle_bytes(&m.encode(), now);
            }
        }
    }
}

/// `play`, but each drone's tick goes out packed into frames (`swarm_proto::frame::pack`) under the keys
/// the node publishes them under, and comes in through `decode_packet_from`, as on the network.
fn play_framed(drones: &mut [DroneCore], rounds: u32, tiled: bool) {
    use swarm_proto::frame::pack;
    for r in 0..rounds {
        let now = r as u64 * 100;
        let mut sent = Vec::new();
        for d in drones.iter_mut() {
            let (fp, id) = (d.config().mission, d.config().id);
            for p in pack(d.tick(now).out, tiled) {
                let key = match tiled && p.goes_under_tile() {
                    true => swarm_proto::topics::tiled(fp, p.kind(), (1, 2), id),
                    false => swarm_proto::topics::of(fp, p.kind(), id),
                };
                sent.push((key, p.encode()));
            }
        }
        for d in drones.iter_mut() {
            for (key, bytes) in &sent {
                for env in d
                    .decode_packet_from(key, bytes)
                    .expect("a packet of the swarm")
                    .into_envelopes()
                {
                    let _ = d.handle(env, now);
                }
            }
        }
    }
}

#[test]
fn a_swarm_flies_the_same_mission_with_its_ticks_framed() {
    let mut alone = swarm(4);
    play(&mut alone, 100);
    for tiled in [false, true] {
        let mut framed = swarm(4);
        play_framed(&mut framed, 100, tiled);
        for (a, f) in alone.iter().zip(&framed) {
            assert_eq!(f.map(), a.map(), "tiled {tiled}");
            assert_eq!((f.round(), f.pos()), (a.round(), a.pos()));
            assert_eq!(f.dropped().total(), 0);
        }
    }
}

#[test]
fn a_frame_is_bound_to_its_senders_tick_key() {
    use swarm_proto::frame::{TickFrame, pack};
    use swarm_proto::topics;
    let mut drones = swarm(2);
    let out = drones[1].tick(0).out;
    let fp = drones[1].config().mission;
    let frame = pack(out, false)
        .into_iter()
        .find(|p| p.kind() == "tick")
        .expect("a first tick frames its state with its move")
        .encode();
    let d = &mut drones[0];
    let got = d
        .decode_packet_from(&topics::of(fp, "tick", 1), &frame)
        .expect("its own key")
        .into_envelopes();
    assert!(got.len() >= 2 && got.iter().all(|e| e.header.sender == 1));
    assert!(
        d.decode_packet_from(&topics::tiled(fp, "tick", (3, 4), 1), &frame)
            .is_ok()
    );
    for key in [topics::of(fp, "tick", 0), topics::of(fp, "state", 1)] {
        assert!(d.decode_packet_from(&key, &frame).is_err(), "{key}");
    }
    assert_eq!(d.dropped().impersonation, 1, "the other sender's key");
    assert_eq!(d.dropped().undecodable, 1, "a frame is no single message");
    // A frame may carry only what is sent every tick.
    let digest = TickFrame {
        header: drones[1].digest().header,
        bodies: vec![drones[1].digest().body, drones[1].state().body],
    };
    let d = &mut drones[0];
    assert!(matches!(
        d.decode_packet_from(&topics::of(fp, "tick", 1), &digest.encode()),
        Err(DropReason::Undecodable(_))
    ));
    // Single messages still come through the same call.
    let state = drones[1].state();
    let got = drones[0].decode_packet_from(&topics::of(fp, "state", 1), &state.encode());
    assert_eq!(got, Ok(swarm_proto::frame::Packet::One(state)));
}

#[test]
fn in_process_swarm_completes_with_identical_maps() {
    let mut drones = swarm(4);
    play(&mut drones, 100);
    let h = drones[0].map().hash();
    for d in &drones {
        assert!(d.is_done(), "drone {} found {}", d.config().id, d.found());
        assert!(d.found() >= 0.8);
        assert_eq!(d.map().hash(), h);
        assert_eq!(d.dropped().total(), 0);
    }
    // Each drone searched something: the work was shared.
    assert!(drones.iter().all(|d| d.moves() > 0));
}

#[test]
fn claims_resolve_to_the_lower_id() {
    let mut drones = far_swarm(2);
    play(&mut drones, 1);
    // Both spawned on the same cell and picked the same target; drone 1 then heard drone 0's claim,
    // lost the conflict and re-picked.
    play(&mut drones, 1);
    let (a, b) = (drones[0].target(), drones[1].target());
    assert!(a.is_some() && b.is_some());
    assert_ne!(a, b);
}

/// A snapshot marking every cell searched, with these counters and claims.
fn snapshot(counts: Vec<DroneCounts>, claims: Vec<(DroneId, u64, u32, u32)>) -> Snapshot {
    Snapshot {
        round: 0,
        bits: vec![0xff; 13],
        counts,
        claims,
        update: None,
    }
}

/// A snapshot of round `round` in which `drone` searched cells `0..cells` once each, and nothing else.
fn flown(round: u32, drone: DroneId, cells: u32) -> Snapshot {
    let mut bits = vec![0u8; 13];
    for i in 0..cells.min(100) as usize {
        bits[i / 8] |= 1 << (i % 8);
    }
    Snapshot {
        round,
        bits,
        counts: vec![counts(drone, cells)],
        claims: vec![],
        update: None,
    }
}

/// A counter of `drone` with `cells` visits (cells 0, 1, ... wrapping on the 100-cell grid).
fn counts(drone: DroneId, cells: u32) -> DroneCounts {
    DroneCounts {
        drone,
        visits: (0..cells)
            .map(|i| Visit {
                cell: i % 100,
                count: 1,
            })
            .collect(),
    }
}

fn h(sender: DroneId, incarnation: u64) -> Header {
    Header {
        version: PROTOCOL_VERSION,
        mission: MISSION,
        sender,
        incarnation,
    }
}

/// A message from drone 7's first incarnation.
fn env(body: Body) -> Envelope {
    Envelope {
        header: h(7, 1),
        body,
    }
}

fn state(round: u32, x: u16) -> State {
    State {
        round,
        x,
        y: 0,
        battery: None,
        mode: Mode::Searching,
        target: None,
        update: 0,
    }
}

/// Every kind of bad input, each with the drop reason it must be counted under ("ok": accepted), in the
/// order they are fed: malformed or out-of-bounds messages first, then who-speaks-for-whom conflicts.
fn bad_inputs(d: &DroneCore) -> Vec<(Vec<u8>, &'static str)> {
    let mut all = malformed_inputs(d);
    all.extend(identity_inputs(d));
    all
}

/// Messages that cannot be decoded, belong elsewhere, or name cells, drones or sizes outside the mission.
fn malformed_inputs(d: &DroneCore) -> Vec<(Vec<u8>, &'static str)> {
    let mut other_version = env(Body::State(state(0, 0)));
    other_version.header.version = PROTOCOL_VERSION + 1;
    let mut other_mission = env(Body::State(state(0, 0)));
    other_mission.header.mission = 1;
    let zero_weight = (0..100u32)
        .find(|&i| d.grid.weights()[i as usize] == 0.0)
        .expect("a zero-weight cell");
    vec![
        (vec![0xff, 0xff, 0xff], "undecodable"),
        (Vec::new(), "undecodable"),
        (other_version.encode(), "version"),
        (other_mission.encode(), "mission"),
        (
            env(Body::Searched(Searched {
                seq: 1,
                round: 0,
                visits: vec![
                    Visit { cell: 0, count: 1 },
                    Visit {
                        cell: 100,
                        count: 1,
                    },
                ],
            }))
            .encode(),
            "off_grid",
        ),
        (env(Body::State(state(1, 10))).encode(), "off_grid"),
        (
            env(Body::Digest(Digest {
                round: 0,
                searched: 0,
                bits: vec![0xff; 3],
            }))
            .encode(),
            "off_grid",
        ),
        (
            env(Body::Snapshot(Snapshot {
                round: 0,
                bits: vec![0; 13],
                counts: vec![DroneCounts {
                    drone: 2,
                    visits: vec![Visit {
                        cell: 500,
                        count: 1,
                    }],
                }],
                claims: vec![],
                update: None,
            }))
            .encode(),
            "off_grid",
        ),
        (
            env(Body::Claim(ClaimMsg {
                round: 0,
                cell: 100,
            }))
            .encode(),
            "unknown_poi",
        ),
        (
            env(Body::Claim(ClaimMsg {
                round: 0,
                cell: zero_weight,
            }))
            .encode(),
            "unknown_poi",
        ),
        // Drone ids beyond the mission's 8, as sender, counter or claim holder.
        (
            Envelope {
                header: h(8, 1),
                body: Body::State(state(1, 1)),
            }
            .encode(),
            "unknown_drone",
        ),
        (
            env(Body::Snapshot(snapshot(vec![counts(500, 1)], vec![]))).encode(),
            "unknown_drone",
        ),
        (
            env(Body::Snapshot(snapshot(vec![], vec![(9, 1, 0, 1)]))).encode(),
            "unknown_drone",
        ),
        // More counters than drones, or a counter with more visits than cells.
        (
            env(Body::Snapshot(snapshot(vec![counts(2, 1); 9], vec![]))).encode(),
            "oversized",
        ),
        (
            env(Body::Snapshot(snapshot(vec![counts(2, 101)], vec![]))).encode(),
            "oversized",
        ),
    ]
}

/// Well-formed messages that contradict who drone 7 (or this drone) is.
fn identity_inputs(d: &DroneCore) -> Vec<(Vec<u8>, &'static str)> {
    vec![
        // Drone 7 announces itself at (1,0) in round 5, then at (2,0) in round 5: the second is dropped
        // (both lie within the 5 moves from the spawn at (5,5)).
        (env(Body::State(state(5, 1))).encode(), "ok"),
        (env(Body::State(state(5, 2))).encode(), "conflict"),
        // A second live incarnation of drone 7.
        (
            Envelope {
                header: h(7, 2),
                body: Body::Searched(Searched {
                    seq: 1,
                    round: 0,
                    visits: vec![Visit { cell: 1, count: 1 }],
                }),
            }
            .encode(),
            "conflict",
        ),
        // Someone else sending as this drone.
        (
            Envelope {
                header: h(d.config().id, 999),
                body: Body::Reached(ClaimMsg { round: 0, cell: 1 }),
            }
            .encode(),
            "conflict",
        ),
    ]
}

#[test]
fn every_bad_input_is_dropped_counted_and_harmless() {
    let mut d = swarm(1).remove(0);
    d.tick(0);
    let before = d.map().clone();
    let claims_before = d.claims().clone();
    let inputs = bad_inputs(&d);
    let mut expected = 0;
    for (bytes, what) in &inputs {
        let r = d.handle_bytes(bytes, 10);
        match r {
            Ok(()) => assert_eq!(*what, "ok"),
            Err(e) => {
                assert_eq!(e.name(), *what, "{e}");
                expected += 1;
            }
        }
    }
    assert_eq!(
        d.map(),
        &before,
        "a bad message never changes the merged map"
    );
    assert_eq!(d.claims(), &claims_before);
    let dr = d.dropped();
    assert_eq!(dr.total(), expected);
    assert_eq!(
        (
            dr.undecodable,
            dr.version,
            dr.mission,
            dr.off_grid,
            dr.unknown_poi,
            dr.conflict,
            dr.unknown_drone,
            dr.oversized
        ),
        (2, 1, 1, 4, 2, 3, 3, 2)
    );
}

#[test]
fn a_message_under_another_drones_key_is_impersonation() {
    let mut d = swarm(1).remove(0);
    d.tick(0);
    let before = d.map().clone();
    let fp = d.config().mission;
    let all = grid().len().div_ceil(8);
    let forged = Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: fp,
            sender: 5,
            incarnation: 1,
        },
        body: Body::Digest(Digest {
            round: 1,
            searched: (all * 8) as u32,
            bits: vec![0xff; all],
        }),
    }
    .encode();
    // Drone 3's credential may publish only under .../3: a header claiming drone 5 is refused.
    let key3 = swarm_proto::topics::of(fp, "digest", 3);
    assert_eq!(
        d.decode_from(&key3, &forged),
        Err(DropReason::Impersonation)
    );
    // The kind in the key must match the body too.
    let state5 = swarm_proto::topics::of(fp, "state", 5);
    assert_eq!(
        d.decode_from(&state5, &forged),
        Err(DropReason::Impersonation)
    );
    assert_eq!(d.dropped().impersonation, 2);
    assert_eq!(d.map(), &before);
    let key5 = swarm_proto::topics::of(fp, "digest", 5);
    assert!(d.decode_from(&key5, &forged).is_ok());
    assert_eq!(d.relabelled_keys(), 0);
    // Under a key zenoh relabelled (the receiver's own key with the true key's suffix), the tail
    // still names the sender: taken, and counted apart from the drops.
    let relabelled = format!("{}/digest/5", swarm_proto::topics::of(fp, "searched", 3));
    assert!(d.decode_from(&relabelled, &forged).is_ok());
    assert_eq!(d.relabelled_keys(), 1);
    let relabelled3 = format!("{}/digest/3", swarm_proto::topics::of(fp, "searched", 5));
    assert_eq!(
        d.decode_from(&relabelled3, &forged),
        Err(DropReason::Impersonation)
    );
    assert_eq!((d.dropped().impersonation, d.relabelled_keys()), (3, 1));
}

#[test]
fn a_late_joiner_catches_up_from_a_snapshot() {
    let mut drones = swarm(2);
    play(&mut drones, 10);
    let (g, t) = (grid(), Arc::new(Policy::default()));
    let mut late = DroneCore::new(cfg(9), g, t);
    // Its peers' tokens come first: a joiner takes whole maps only from token holders.
    late.peer_alive(0, cfg(0).incarnation, 1000).expect("token");
    late.handle(drones[0].snapshot(1000), 1000)
        .expect("snapshot");
    assert_eq!(late.map().searched_hash(), drones[0].map().searched_hash());
    assert_eq!(late.map(), drones[0].map());
}

/// All the weight lies in the east column, far from the spawn: no target is reached within 2 rounds.
fn far_swarm(n: u16) -> Vec<DroneCore> {
    let w: Vec<f32> = (0..100)
        .map(|i| if i % 10 == 9 { 5.0 } else { 0.0 })
        .collect();
    let g = Arc::new(Grid::new(10, 10, w).expect("grid"));
    let t = Arc::new(Policy::default());
    (0..n)
        .map(|id| DroneCore::new(cfg(id), Arc::clone(&g), Arc::clone(&t)))
        .collect()
}

#[test]
fn a_dead_holders_claim_lapses() {
    let mut drones = far_swarm(2);
    play(&mut drones, 1);
    let holder_target = drones[0].target().expect("target");
    let live_now = |d: &DroneCore, now| {
        let m = d.members();
        d.claims()
            .winner(d.grid.index(holder_target) as u32, |h| m.is_live(h, now))
    };
    assert_eq!(live_now(&drones[1], 0), Some(0));
    drones[1].peer_gone(0, 100);
    assert_eq!(live_now(&drones[1], 0), None);
}

#[test]
fn a_done_drone_waits_for_every_peer_to_hold_its_map_or_fall_silent() {
    let mut drones = swarm(4);
    play(&mut drones, 100);
    assert!(drones.iter().all(DroneCore::is_done));
    let now = 100 * 100;
    // Every message reached every drone: the maps agree and each holds the others' post-done snapshots.
    assert!(drones.iter().all(|d| d.may_stop(now)));
    assert_eq!(drones[0].stop_check(now), Some(StopReason::Synced));
    // Another drone was heard once and then went silent: it holds drone 0 back for the grace.
    let (g, t) = (grid(), Arc::new(Policy::default()));
    let silent = DroneCore::new(cfg(6), g, t);
    drones[0].handle(silent.state(), now).expect("a state");
    let grace = 1000 * STOP_GRACE_LEASES;
    assert!(!drones[0].may_stop(now + grace));
    assert_eq!(
        drones[0].stop_check(now + grace + 1),
        Some(StopReason::Grace)
    );
    // Drone 1's token goes and comes back: only a digest sent since then counts.
    drones[0].peer_gone(1, 101);
    drones[0].peer_alive(1, 101, now + 10).expect("token back");
    assert!(!drones[0].may_stop(now + grace + 1));
    let snap = drones[1].snapshot(now + 20);
    drones[0].handle(snap, now + 20).expect("snapshot");
    assert!(drones[0].may_stop(now + grace + 1));
}

/// Drones 1-3 of a done 4-drone swarm, and drone 0 done too, holding one landing of drone 1's that
/// none of them has (as if drone 1's delta reached drone 0 only and drone 1 then went quiet). Every
/// token is confirmed. Returns the swarm and the time of the last round.
fn swarm_with_a_counter_only_drone_0_has() -> (Vec<DroneCore>, u64) {
    let mut drones = swarm(4);
    play(&mut drones, 100);
    let now = 100 * 100;
    for d in drones.iter_mut() {
        for peer in 0..4u16 {
            d.peer_alive(peer, 100 + u64::from(peer), now)
                .expect("token");
        }
    }
    let cell = drones[0].grid.index(drones[1].pos()) as u32;
    let count = drones[1].map().count(1, cell as usize) + 1;
    let grown = Envelope {
        header: drones[1].header(),
        body: Body::Searched(Searched {
            seq: 999,
            round: drones[1].round(),
            visits: vec![Visit { cell, count }],
        }),
    };
    drones[0].handle(grown, now).expect("a delta");
    assert_ne!(drones[0].map(), drones[1].map());
    (drones, now)
}

/// Issue 15 under load: a done drone that did not tick for longer than the lease (hung, starved, or
/// blocked in a publish) heard nothing meanwhile, and its peers' messages may still wait in its inbox:
/// it must not take their silence for a departure and leave by the grace.
#[test]
fn a_drone_that_was_not_listening_does_not_count_its_peers_silence() {
    let (mut drones, now) = swarm_with_a_counter_only_drone_0_has();
    let grace = 1000 * STOP_GRACE_LEASES;
    // Every peer's token goes (as if each link had closed), so only silence could let drone 0 go.
    for peer in 1..4 {
        drones[0].peer_gone(peer, 100 + u64::from(peer));
    }
    drones[0].tick(now);
    assert!(!drones[0].may_stop(now));
    // Its next tick comes after a gap of more than the grace.
    let late = now + grace + 100;
    drones[0].tick(late);
    assert_eq!(drones[0].stop_check(late), None, "it was not listening");
    // Listening again for the grace, still without a word from them: now they count as silent.
    assert_eq!(
        drones[0].stop_check(late + grace + 1),
        Some(StopReason::Grace)
    );
}

/// Issue 15: a peer whose liveliness token is still held is reachable, so its silence never lets a done
/// drone leave with a map that differs from the peer's; once its token goes, the grace runs.
#[test]
fn a_silent_peer_whose_token_is_held_holds_a_done_drone_back() {
    let (mut drones, now) = swarm_with_a_counter_only_drone_0_has();
    let grace = 1000 * STOP_GRACE_LEASES;
    // Drone 0 keeps ticking; nothing arrives from anyone.
    for t in 0..=(grace / 100 + 5) {
        drones[0].tick(now + 100 * t);
    }
    let later = now + grace + 600;
    assert_eq!(drones[0].stop_check(later), None, "their tokens are held");
    for peer in 1..4 {
        drones[0].peer_gone(peer, 100 + u64::from(peer));
    }
    assert_eq!(drones[0].stop_check(later), Some(StopReason::Grace));
}

/// A done drone at which the stopping rule holds sends its summary at every tick, so peers that lost one
/// copy (or whose copy was still queued when its session closed) still confirm its final map.
#[test]
fn a_drone_about_to_leave_sends_its_map_at_every_tick() {
    let mut drones = swarm(4);
    play(&mut drones, 100);
    let now = 100 * 100;
    assert!(drones[0].may_stop(now));
    for t in 1..=3 {
        let out = drones[0].tick(now + 100 * t).out;
        assert!(
            out.iter().any(|e| matches!(e.body, Body::Summary(_))),
            "tick {t}: no summary"
        );
    }
}

/// Every drone's summary handed to every other drone at `now`.
fn exchange_summaries(drones: &mut [DroneCore], now: u64) {
    let all: Vec<Envelope> = drones.iter().map(DroneCore::summary).collect();
    for (i, d) in drones.iter_mut().enumerate() {
        for (j, s) in all.iter().enumerate() {
            if i != j {
                d.handle(s.clone(), now).expect("summary");
            }
        }
    }
}

/// Issue 15: a done peer whose searched set equals this drone's but whose counter is short is not synced,
/// neither on a digest, nor on a snapshot, nor on a summary; its summary is answered with the counters it
/// lacks, and once it holds the whole map it is.
#[test]
fn a_peer_with_equal_bits_but_a_smaller_counter_is_not_synced() {
    let mut drones = swarm(4);
    play(&mut drones, 100);
    assert!(drones.iter().all(DroneCore::is_done));
    let now = 100 * 100;
    assert!(drones[0].may_stop(now));
    // Drone 0 learns one more landing of drone 1's on a cell both already hold as searched, which drone
    // 1 itself never sent (as if its delta and snapshot were lost, and only drone 0's counter differs).
    let cell = drones[0].grid.index(drones[1].pos()) as u32;
    let count = drones[1].map().count(1, cell as usize) + 1;
    let header = drones[1].header();
    let grown = Envelope {
        header,
        body: Body::Searched(Searched {
            seq: 999,
            round: drones[1].round(),
            visits: vec![Visit { cell, count }],
        }),
    };
    drones[0].handle(grown, now).expect("a delta");
    assert_eq!(drones[0].map().bits(), drones[1].map().bits());
    assert_ne!(drones[0].map(), drones[1].map());
    assert!(!drones[0].may_stop(now), "drone 1's counter is short");
    // Drone 1's digest of the same bits does not sync it, nor its snapshot or summary with the short
    // counter (the summary's total of drone 1's landings is one short).
    let digest = drones[1].digest();
    drones[0].handle(digest, now).expect("digest");
    assert!(!drones[0].may_stop(now));
    let short = drones[1].snapshot(now);
    drones[0].handle(short, now).expect("snapshot");
    assert!(!drones[0].may_stop(now));
    exchange_summaries(&mut drones, now);
    assert!(!drones[0].may_stop(now));
    // The first exchange shows every drone drone 1's bucket hashed otherwise; the second details it
    // (each peer now holds drone 0's differing summary) and shows drone 0 the peers' totals of drone
    // 1 short, a second difference running (not deltas in flight): drone 0 answers with its summary,
    // which carries drone 1's counters.
    exchange_summaries(&mut drones, now);
    assert!(!drones[0].may_stop(now));
    let out = drones[0].tick(now + 100).out;
    let answer = out
        .into_iter()
        .find(|e| matches!(&e.body, Body::Summary(s) if s.counts.iter().any(|c| c.drone == 1)))
        .expect("drone 0 answers with drone 1's counters");
    for peer in 1..4 {
        drones[peer]
            .handle(answer.clone(), now + 100)
            .expect("summary");
        assert_eq!(drones[0].map(), drones[peer].map());
    }
    // Every map now hashes alike: one exchange of summaries confirms drone 0's map.
    exchange_summaries(&mut drones, now + 100);
    assert_eq!(drones[0].stop_check(now + 100), Some(StopReason::Synced));
}

/// The drones whose counters `d`'s next summary carries.
fn carried_in_summary(d: &DroneCore) -> Vec<DroneId> {
    let Body::Summary(s) = d.summary().body else {
        unreachable!("a summary")
    };
    s.counts.iter().map(|c| c.drone).collect()
}

/// A delta from drone `sender`, which no test drone flies: its first landing, on `cell`, at round 20
/// (late enough to reach any cell of the 10 x 10 grid from the spawn).
fn ghost_landing(sender: DroneId, cell: u32) -> Envelope {
    Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: MISSION,
            sender,
            incarnation: 100 + u64::from(sender),
        },
        body: Body::Searched(Searched {
            seq: 1,
            round: 20,
            visits: vec![Visit { cell, count: 1 }],
        }),
    }
}

/// Ticks every drone at `now` (a done drone only answers and keeps its peers' states fresh).
fn tick_all(drones: &mut [DroneCore], now: u64) {
    for d in drones.iter_mut() {
        d.tick(now);
    }
}

/// Session 12: a drone (here drone 5, heard once and never done) whose landings two done drones hold
/// as many of, but on different cells (each got one delta the other missed; the third drone, which has
/// none of drone 5's, stays out of the exchange so that its gap does not decide). Equal totals prove
/// nothing; the detailed entries' counters hashes differ, so both carry drone 5's counters in their
/// next summaries, and one more exchange leaves every map the same. Nothing is detailed while drone
/// 5 may still be flying (heard within the lease), and nothing is carried before a summary shows the
/// bucket differ a second time (the first may only be deltas still on their way).
#[test]
fn equal_totals_with_other_counters_are_carried_both_ways() {
    let mut drones = swarm(3);
    play(&mut drones, 100);
    assert!(drones.iter().all(DroneCore::is_done));
    let now = 100 * 100;
    let searched: Vec<u32> = (0..100u32)
        .filter(|&c| drones.iter().all(|d| d.map().is_searched(c as usize)))
        .collect();
    for (d, cell) in [(0, searched[0]), (1, searched[1])] {
        drones[d]
            .handle(ghost_landing(5, cell), now)
            .expect("a delta");
    }
    assert_eq!(
        drones[0].map().landings_of(5),
        drones[1].map().landings_of(5)
    );
    assert_ne!(
        drones[0].map().counters_hash(5),
        drones[1].map().counters_hash(5)
    );
    let detailed = |d: &DroneCore| match d.summary().body {
        Body::Summary(s) => s.detailed,
        _ => unreachable!("a summary"),
    };
    let carries_5 = |d: &DroneCore| carried_in_summary(d).contains(&5);
    exchange_summaries(&mut drones[..2], now);
    assert_eq!(detailed(&drones[0]), 0, "drone 5 may still be flying");
    assert!(!carries_5(&drones[0]) && !carries_5(&drones[1]));
    // A lease later drone 5 is silent: its landings are no longer on their way.
    let later = now + 1100;
    tick_all(&mut drones[..2], later);
    assert_ne!(detailed(&drones[0]), 0);
    assert!(!carries_5(&drones[0]) && !carries_5(&drones[1]));
    exchange_summaries(&mut drones[..2], later);
    assert!(carries_5(&drones[0]) && carries_5(&drones[1]));
    exchange_summaries(&mut drones[..2], later + 100);
    assert_eq!(drones[0].map().landings_of(5), 2);
    assert_eq!(drones[0].map(), drones[1].map());
}

/// Three drones done with the mission, the time after it, and a cell they searched.
fn finished_swarm() -> (Vec<DroneCore>, u64, u32) {
    let mut drones = swarm(3);
    play(&mut drones, 100);
    assert!(drones.iter().all(DroneCore::is_done));
    let cell = (0..100u32)
        .find(|&c| drones[0].map().is_searched(c as usize))
        .expect("a searched cell");
    (drones, 100 * 100, cell)
}

/// Session 14: a gap that a delta still on its way fills is never answered with counters. Drone 2
/// details drone 5's bucket (drone 0's summary hashed it otherwise) before drone 5's last delta
/// reaches it; drone 0, which has that delta, notes the gap but carries nothing, and drone 2's next
/// summary, once the delta is in, hashes the bucket alike.
#[test]
fn a_gap_the_deltas_in_flight_fill_is_not_carried() {
    let (mut drones, now, cell) = finished_swarm();
    let delta = ghost_landing(5, cell);
    drones[0].handle(delta.clone(), now).expect("a delta");
    let carried = |d: &DroneCore| carried_in_summary(d).len();
    let told = drones[0].summary();
    drones[2].handle(told, now).expect("summary");
    let short = drones[2].summary();
    assert!(matches!(&short.body, Body::Summary(s) if s.detailed != 0));
    drones[0].handle(short, now).expect("summary");
    assert_eq!(carried(&drones[0]), 0);
    drones[2].handle(delta, now).expect("the delta arrives");
    let whole = drones[2].summary();
    drones[0].handle(whole.clone(), now + 100).expect("summary");
    drones[0].handle(whole, now + 200).expect("summary");
    assert_eq!(carried(&drones[0]), 0, "no gap left to carry");
    assert_eq!(drones[0].map(), drones[2].map());
}

/// Session 15: a gap another drone already answered is not answered again. Drones 0 and 1 both hold
/// a landing of drone 5 that drone 2 lacks, and both owe drone 2 its counters; once drone 1's summary
/// carrying them reaches drone 0, drone 0 no longer carries them, until drone 2 (which missed drone
/// 1's answer) shows the gap again.
#[test]
fn a_gap_another_drone_answered_is_not_answered_again() {
    let (mut drones, now, cell) = finished_swarm();
    for d in &mut drones[..2] {
        d.handle(ghost_landing(5, cell), now).expect("a delta");
    }
    let told = drones[0].summary();
    drones[2].handle(told, now).expect("summary");
    let short = drones[2].summary();
    for d in &mut drones[..2] {
        for t in [now, now + 100] {
            d.handle(short.clone(), t).expect("summary");
        }
    }
    let carries_5 = |d: &DroneCore| carried_in_summary(d).contains(&5);
    assert!(carries_5(&drones[0]) && carries_5(&drones[1]));
    let answer = drones[1].summary();
    drones[0].handle(answer, now + 200).expect("summary");
    assert!(!carries_5(&drones[0]), "drone 1 answered it");
    drones[0].handle(short, now + 300).expect("the gap again");
    assert!(carries_5(&drones[0]));
}

/// Session 12: a summary carries the counters of at most `MAX_CARRIED_DRONES` drones; the rest stay
/// owed and go out in the next summaries (every other tick: answers are spaced at 40 drones) until
/// every gap shown is answered.
#[test]
fn a_summary_carries_a_bounded_number_of_drones_and_owes_the_rest() {
    // A mission of 40 drones (so ids up to 39 are known), three of which fly.
    let (g, t) = (grid(), Arc::new(Policy::default()));
    let mut drones: Vec<DroneCore> = (0..3)
        .map(|id| {
            let c = DroneConfig {
                agents: 40,
                ..cfg(id)
            };
            DroneCore::new(c, Arc::clone(&g), Arc::clone(&t))
        })
        .collect();
    play(&mut drones, 100);
    assert!(drones.iter().all(DroneCore::is_done));
    let now = 100 * 100;
    let ghosts: Vec<DroneId> = (10..30).collect();
    for &g in &ghosts {
        drones[0]
            .handle(ghost_landing(g, u32::from(g)), now)
            .expect("a delta");
    }
    // Drone 2 hears drone 0's summary, so its own details the buckets that differ.
    let told = drones[0].summary();
    drones[2].handle(told, now).expect("summary");
    let short = drones[2].summary();
    drones[0].handle(short.clone(), now).expect("summary");
    assert!(
        carried_in_summary(&drones[0]).is_empty(),
        "a gap shown once is not carried yet"
    );
    drones[0].handle(short, now).expect("the same gap again");
    let mut carried = Vec::new();
    let mut summaries = 0;
    for k in 1..=12 {
        for e in drones[0].tick(now + 100 * k).out {
            if let Body::Summary(s) = e.body {
                assert!(s.counts.len() <= super::summary::MAX_CARRIED_DRONES);
                summaries += usize::from(!s.counts.is_empty());
                carried.extend(s.counts.iter().map(|c| c.drone));
            }
        }
    }
    assert_eq!(carried, ghosts, "each ghost carried once, in id order");
    assert_eq!(
        summaries,
        ghosts.len().div_ceil(super::summary::MAX_CARRIED_DRONES)
    );
}

proptest! {
    /// Two drones that received the same messages in any order hold the same map and claims.
    #[test]
    fn same_messages_any_order_same_state(seed: u64, rounds in 1u32..25) {
        let mut drones = swarm(3);
        let mut all = Vec::new();
        for r in 0..rounds {
            for d in drones.iter_mut() {
                all.extend(d.tick(r as u64 * 100).out);
            }
        }
        let (g, t) = (grid(), Arc::new(Policy::default()));
        let mut a = DroneCore::new(cfg(8), Arc::clone(&g), Arc::clone(&t));
        let mut b = DroneCore::new(cfg(9), g, t);
        for m in &all {
            a.handle(m.clone(), 0).expect("valid");
        }
        let mut order = all.clone();
        let mut s = seed | 1;
        for i in (1..order.len()).rev() {
            s ^= s << 13; s ^= s >> 7; s ^= s << 17;
            order.swap(i, (s % (i as u64 + 1)) as usize);
        }
        for m in order {
            // Out of order, an older state is ignored rather than refused.
            b.handle(m, 0).expect("valid");
        }
        prop_assert_eq!(a.map(), b.map());
        prop_assert_eq!(a.claims(), b.claims());
        for cell in 0..100u32 {
            prop_assert_eq!(a.claims().winner(cell, |_| true), b.claims().winner(cell, |_| true));
        }
    }
}

#[test]
fn a_snapshot_under_a_live_drones_id_from_another_incarnation_is_a_conflict() {
    let mut drones = swarm(4);
    play(&mut drones, 3);
    let (me, real) = (&drones[0], &drones[3]);
    let mut me = me.clone();
    let before = me.map().clone();
    let forged = |incarnation| Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: MISSION,
            sender: 3,
            incarnation,
        },
        body: Body::Snapshot(snapshot(vec![counts(3, 100)], vec![])),
    };
    // A second process with drone 3's credential and a made-up incarnation, while drone 3 flies.
    let r = me.handle_bytes(&forged(5).encode(), 300);
    assert_eq!(r, Err(DropReason::Conflict));
    assert_eq!(me.dropped().conflict, 1);
    assert_eq!(me.map(), &before, "the forged snapshot changed the map");
    assert!(!me.is_done());
    // From drone 3's live incarnation, every cell at round 3 is more than it could have flown.
    let live = real.config().incarnation;
    let r = me.handle_bytes(&forged(live).encode(), 300);
    assert_eq!(r, Err(DropReason::Implausible));
    assert_eq!(
        me.map(),
        &before,
        "the implausible snapshot changed the map"
    );
    // What it could have flown still merges.
    let mut plausible = forged(live);
    plausible.body = Body::Snapshot(flown(3, 3, 4));
    assert_eq!(me.handle_bytes(&plausible.encode(), 300), Ok(()));
    assert_eq!(me.map().count(3, 2), 1);
    assert_eq!(me.dropped().total(), 2);
}

#[test]
fn a_snapshot_of_a_drone_whose_token_went_still_merges_its_map() {
    let mut drones = swarm(2);
    play(&mut drones, 3);
    let inc = drones[1].config().incarnation;
    let me = &mut drones[0];
    // A done drone's last answer can arrive after its token went: its map still counts.
    me.peer_gone(1, inc);
    let last = Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: MISSION,
            sender: 1,
            incarnation: inc,
        },
        body: Body::Snapshot(flown(3, 1, 4)),
    };
    assert_eq!(me.handle(last, 310), Ok(()));
    assert!((0..4).all(|i| me.map().is_searched(i)));
    assert_eq!(me.map().count(1, 3), 1);
    assert!(
        !me.members().is_live(1, 310),
        "a snapshot does not revive a gone drone"
    );
}

#[test]
fn a_token_under_an_id_outside_the_mission_makes_no_peer() {
    let mut d = swarm(1).remove(0);
    // `cfg` has 8 agents: ids 0..=7.
    assert_eq!(d.peer_alive(8, 7, 10), Err(DropReason::UnknownDrone));
    assert_eq!(d.peer_alive(u16::MAX, 7, 10), Err(DropReason::UnknownDrone));
    assert_eq!(d.live_peers(10), 0);
    assert_eq!(d.dropped().unknown_drone, 2);
    d.peer_alive(7, 7, 10).expect("an id of the mission");
    assert_eq!(d.live_peers(10), 1);
}

#[test]
fn only_the_token_holders_incarnation_is_vouched_for() {
    let mut d = swarm(1).remove(0);
    // A message alone (a second process speaking first) is no token.
    let mut e = env(Body::State(state(5, 5)));
    e.header = h(1, 7);
    d.handle(e, 10).expect("a first word");
    assert!(!d.vouched(1, 7));
    d.peer_alive(2, 9, 10).expect("token");
    assert!(d.vouched(2, 9));
    assert!(!d.vouched(2, 10), "another incarnation of a token holder");
    assert!(!d.vouched(3, 9), "an id never heard of");
    d.peer_gone(2, 9);
    assert!(!d.vouched(2, 9), "a withdrawn token");
}

/// A catch-up asks at most `CATCH_UP_PEERS` peers, the next live token holders that spoke after its
/// own id (wrapping), never a message alone, a withdrawn token or a peer silent past the lease.
#[test]
fn a_catch_up_asks_the_next_live_token_holders_after_its_own_id() {
    let mut drones = swarm(8);
    let mut d = drones.remove(5);
    assert!(d.catch_up_sources(0).is_empty(), "no peer heard yet");
    for peer in drones.iter() {
        let id = peer.config().id;
        if id != 7 {
            d.peer_alive(id, 100 + u64::from(id), 0).expect("token");
        }
        if id != 0 {
            // Drone 0 holds a token but never spoke; drone 7 spoke without a token.
            d.handle(peer.state(), 0).expect("state");
        }
    }
    assert_eq!(d.catch_up_sources(0), vec![6, 1], "wraps past 7 and 0");
    assert_eq!(CATCH_UP_PEERS, 2);
    d.peer_gone(6, 106);
    assert_eq!(d.catch_up_sources(0), vec![1, 2], "a withdrawn token");
    // Past the lease only drone 3 was heard again.
    d.handle(drones[3].state(), 1500).expect("state");
    assert_eq!(d.catch_up_sources(1500), vec![3], "the others are silent");
}

/// A drone whose mission ends at its first round (the round cap), so it is done after two ticks.
fn done_at_once(id: DroneId, expected: usize) -> DroneCore {
    let c = DroneConfig {
        cap_rounds: 1,
        ..cfg(id)
    };
    DroneCore::new(c, grid(), Arc::new(Policy::default())).expecting(expected)
}

/// Issue 15, `--netns` at 30% loss: a peer heard at the start barrier (its token and waiting state)
/// whose link then closed was still flying when this drone was done; its silence since the barrier
/// must not count as a departure, however long. Once heard while flying, the grace runs as before.
#[test]
fn a_peer_heard_only_at_the_barrier_holds_a_done_drone_back() {
    let peer = done_at_once(1, 2);
    let mut d = done_at_once(0, 2);
    d.peer_alive(1, 101, 0).expect("token");
    d.handle(peer.waiting_state(true), 0)
        .expect("waiting state");
    d.peer_gone(1, 101);
    // The barrier ran out; the mission starts at 10 s.
    let grace = 1000 * STOP_GRACE_LEASES;
    d.tick(10_000);
    d.tick(10_100);
    assert!(d.is_done());
    assert_eq!(
        d.stop_check(10_100 + grace + 1),
        None,
        "heard only at the barrier"
    );
    // Heard while flying (its link came up), then silent again for the grace: it may go.
    d.peer_alive(1, 101, 10_200).expect("token back");
    d.handle(peer.state(), 10_200).expect("state");
    d.peer_gone(1, 101);
    assert_eq!(d.stop_check(10_200 + grace), None);
    assert_eq!(d.stop_check(10_200 + grace + 1), Some(StopReason::Grace));
}

/// Issue 15: a drone the mission expects and that was never heard at all (its links never came up)
/// holds a done drone back; a drone told to expect nobody else does not wait for it.
#[test]
fn an_expected_drone_never_heard_holds_a_done_drone_back() {
    let mut d = done_at_once(0, 2);
    let mut alone = done_at_once(0, 1);
    for t in [0, 100] {
        d.tick(t);
        alone.tick(t);
    }
    assert!(d.is_done() && alone.is_done());
    assert_eq!(alone.stop_check(100), Some(StopReason::Synced));
    assert_eq!(d.stop_check(100 + 60_000), None, "drone 1 was never heard");
    // Heard once, then gone and silent for the grace: the grace rule applies.
    d.handle(done_at_once(1, 2).state(), 200).expect("state");
    let grace = 1000 * STOP_GRACE_LEASES;
    assert_eq!(d.stop_check(200 + grace + 1), Some(StopReason::Grace));
}

/// A peer silent here whose landings still reach this drone through another drone's snapshot is still
/// spreading its map: its silence is counted from the last such landing, not from its last message.
#[test]
fn landings_relayed_by_another_drone_restart_a_silent_peers_grace() {
    let mut d = done_at_once(0, 3);
    let mut relay = done_at_once(2, 3);
    let peer = done_at_once(1, 3);
    relay.peer_alive(0, 100, 0).expect("token");
    d.peer_alive(2, 102, 0).expect("token");
    for t in [0, 100] {
        d.tick(t);
        relay.tick(t);
    }
    // Drone 1 is heard once while flying, then its link to drone 0 closes.
    d.handle(peer.state(), 100).expect("state");
    d.peer_gone(1, 101);
    // Drone 2 is done and synced with drone 0 both ways, and carries a landing of drone 1's.
    let cell = d.grid.index(Cell::new(5, 6)) as u32;
    let landed = Envelope {
        header: peer.header(),
        body: Body::Searched(Searched {
            seq: 1,
            round: 0,
            visits: vec![Visit { cell, count: 1 }],
        }),
    };
    relay.handle(landed, 2000).expect("a delta");
    relay.handle(d.snapshot(2000), 2000).expect("snapshot");
    d.handle(relay.state(), 2000).expect("state");
    d.handle(relay.snapshot(2000), 2000).expect("snapshot");
    assert_eq!(d.map(), relay.map());
    let grace = 1000 * STOP_GRACE_LEASES;
    assert_eq!(
        d.stop_check(100 + grace + 1),
        None,
        "drone 1's map still arrives"
    );
    assert_eq!(d.stop_check(2000 + grace + 1), Some(StopReason::Grace));
}

/// Issue 15, `--netns` at 30% loss (seed 6): a peer whose token went a whole lease after its last
/// message had its link time out, and may still be flying; one whose token went with its last message
/// closed its links (killed, or it left), and the grace applies to it.
#[test]
fn a_peer_whose_link_timed_out_holds_a_done_drone_back() {
    let mut d = done_at_once(0, 3);
    let (cut, killed) = (done_at_once(1, 3), done_at_once(2, 3));
    for t in [0, 100] {
        d.tick(t);
    }
    for p in [&cut, &killed] {
        d.peer_alive(p.config().id, p.config().incarnation, 100)
            .expect("token");
        d.handle(p.state(), 100).expect("state");
    }
    d.peer_gone_at(1, 101, 1100);
    d.peer_gone_at(2, 102, 120);
    let grace = 1000 * STOP_GRACE_LEASES;
    assert_eq!(d.stop_check(100 + 60_000), None, "drone 1 may still fly");
    // Drone 1 is heard again (its link came back) and then leaves, closing its link.
    d.peer_alive(1, 101, 2000).expect("token back");
    d.handle(cut.state(), 2000).expect("state");
    d.peer_gone_at(1, 101, 2010);
    assert_eq!(d.stop_check(2000 + grace), None);
    assert_eq!(d.stop_check(2000 + grace + 1), Some(StopReason::Grace));
}

/// Issue 16 at 128 drones: a done drone answered every differing snapshot or digest at once, so in a
/// large swarm each sent its whole snapshot at nearly every tick. Below 32 drones it still answers at
/// once; at 128 at most once every 5 ticks (besides its periodic one). Answers are summaries since
/// session 9, and no answer is a snapshot.
#[test]
fn a_done_drone_in_a_large_swarm_spaces_its_answers() {
    for (agents, fewest, most) in [(8usize, 20, 20), (128, 1, 9)] {
        let mut c = cfg(0);
        c.agents = agents;
        c.target_found = 0.0;
        let mut d = DroneCore::new(c, grid(), Arc::new(Policy::default()));
        d.peer_alive(1, 101, 0).expect("token");
        let (mut answers, mut snapshots) = (0, 0);
        for t in 1..=20u64 {
            // A peer that never holds this map: every tick owes it an answer.
            let digest = Digest {
                round: 0,
                searched: 0,
                bits: vec![0; 13],
            };
            let env = Envelope {
                header: h(1, 101),
                body: Body::Digest(digest),
            };
            let _ = d.handle(env, t * 100);
            let out = d.tick(t * 100).out;
            answers += out
                .iter()
                .filter(|e| matches!(e.body, Body::Summary(_)))
                .count();
            snapshots += out
                .iter()
                .filter(|e| matches!(e.body, Body::Snapshot(_)))
                .count();
        }
        assert!(d.is_done());
        assert!(
            (fewest..=most).contains(&answers),
            "{agents} drones: {answers} summaries in 20 done ticks"
        );
        assert_eq!(snapshots, 0, "{agents} drones");
    }
}

/// Issue 16, the late-joiner hole: a peer heard all along whose snapshots this drone always refuses
/// (here this drone joined under way and the peer's token never reached it, so its whole map is
/// unvouched) can never confirm this drone's map. It holds the node's cap only for the grace after
/// the first refusal, not until `--max-seconds`; a snapshot of it taken since restarts the wait.
#[test]
fn a_peer_whose_snapshots_are_always_refused_holds_the_cap_only_for_the_grace() {
    refused_maps_hold_the_cap_only_for_the_grace(|peer, t| peer.snapshot(t));
}

#[test]
fn a_peer_whose_summaries_are_always_refused_holds_the_cap_only_for_the_grace() {
    // A done drone confirms by summary now; one carrying unlanded cells (the spawn) hands over a map.
    refused_maps_hold_the_cap_only_for_the_grace(|peer, _| peer.summary());
}

/// A drone that joined under way refuses `map_of(peer)` (unvouched) while taking the peer's states:
/// the peer holds the cap for the grace only, and again once its token arrives and a map is taken.
fn refused_maps_hold_the_cap_only_for_the_grace(map_of: impl Fn(&DroneCore, u64) -> Envelope) {
    let mut d = done_at_once(0, 2);
    d.joined_under_way();
    let mut peer = done_at_once(1, 2);
    for t in [0, 100] {
        d.tick(t);
        peer.tick(t);
    }
    assert!(d.is_done() && peer.is_done());
    let grace = 1000 * STOP_GRACE_LEASES;
    for t in (200..=3 * grace).step_by(500) {
        d.tick(t);
        peer.tick(t);
        d.handle(peer.state(), t).expect("its state is taken");
        assert_eq!(
            d.handle(map_of(&peer, t), t),
            Err(DropReason::Unvouched),
            "at {t}"
        );
        // Refused since t = 200: heard and unconfirmed, it holds the cap for the grace only.
        assert_eq!(d.hears_unconfirmed(t), t - 200 <= grace, "at {t}");
    }
    // Its token arrives and its next map is taken (it lacks this drone's landings): it holds again.
    let t = 3 * grace + 500;
    d.peer_alive(1, 101, t).expect("token");
    d.handle(peer.state(), t).expect("state");
    assert_eq!(d.handle(map_of(&peer, t), t), Ok(()));
    assert!(d.hears_unconfirmed(t + 500));
}

proptest! {
    /// `check_done` rules the target out by a running sum in marking order, and the exact share (in
    /// cell order) decides near it: with the target set to exactly the share of the first `k` cells
    /// of a random order, as the exact pass sums it, the drone is done just when that share reaches
    /// the target, before an operator's layer changes the prior and after it.
    #[test]
    fn done_comes_just_when_the_exact_found_share_reaches_the_target(
        order in Just((0..100u32).collect::<Vec<_>>()).prop_shuffle(),
        k in 2usize..100,
        with_layer in any::<bool>(),
    ) {
        let (g, t) = (grid(), Arc::new(Policy::default()));
        let clue = swarm_proto::Clue { x: 3, y: 6, radius: 2, weight: 9.0 };
        let update = swarm_proto::MapUpdate {
            version: 1,
            layer: swarm_proto::Layer::Clues(vec![clue]),
            signature: vec![],
        };
        let layer = crate::map_layer::MapLayer::new(&g, update).expect("layer");
        let mut reference = MergedMap::new(g.len());
        if with_layer {
            reference.merge_layer(&layer);
        }
        for &c in &order[..k] {
            reference.mark(c as usize);
        }
        let mut c = cfg(1);
        c.target_found = reference.found(&g);
        let mut d = DroneCore::new(c, Arc::clone(&g), t);
        // One cell summed under the mission's grid first, so a layer makes the sum start again.
        d.map.mark(order[0] as usize);
        d.check_done();
        prop_assume!(!d.is_done());
        if with_layer {
            d.map.merge_layer(&layer);
        }
        for &cell in &order[1..] {
            d.map.mark(cell as usize);
            d.check_done();
            prop_assert_eq!(d.is_done(), d.found() >= d.cfg.target_found, "cell {}", cell);
        }
        prop_assert!(d.is_done(), "every cell searched reaches any target");
    }
}

//! The operator's map updates at one drone: who may send one, what a bad one costs (nothing), how a
//! drone re-plans on a good one, and how a late joiner gets it from a snapshot.

use super::*;
use swarm_proto::{
    Body, Clue, Envelope, Header, Layer, MapUpdate, OPERATOR_ID, PROTOCOL_VERSION, Snapshot,
};

use crate::grid::Grid;
use crate::policy::Policy;

const MISSION: u64 = 0xfeed;

fn grid() -> Arc<Grid> {
    // All the weight in the west half: an update can move it east.
    let w: Vec<f32> = (0..100)
        .map(|i| if i % 10 < 5 { 1.0 } else { 0.0 })
        .collect();
    Arc::new(Grid::new(10, 10, w).expect("grid"))
}

fn drone(id: DroneId) -> DroneCore {
    let cfg = DroneConfig {
        id,
        incarnation: 100 + id as u64,
        mission: MISSION,
        spawn: Cell::new(2, 5),
        target_found: 0.9,
        cap_rounds: 100,
        lease_ms: 1000,
        digest_every: 5,
        battery: None,
        agents: 4,
    };
    DroneCore::new(cfg, grid(), Arc::new(Policy::default()))
}

fn message(sender: DroneId, body: Body) -> Vec<u8> {
    Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: MISSION,
            sender,
            incarnation: 1,
        },
        body,
    }
    .encode()
}

/// The east half weighted only: a whole new heatmap.
fn east(version: u64) -> MapUpdate {
    let w = (0..100)
        .map(|i| if i % 10 >= 5 { 3.0 } else { 0.0 })
        .collect();
    MapUpdate {
        version,
        layer: Layer::Heatmap(w),
        signature: vec![],
    }
}

fn clue(x: u16, y: u16, radius: u16, weight: f32) -> Layer {
    Layer::Clues(vec![Clue {
        x,
        y,
        radius,
        weight,
    }])
}

#[test]
fn only_the_operator_may_update_and_bad_updates_change_nothing() {
    let mut d = drone(1);
    d.tick(0);
    let before = d.map().clone();
    let bad = |version, layer| {
        Body::MapUpdate(MapUpdate {
            version,
            layer,
            signature: vec![],
        })
    };
    let inputs = [
        // A drone (or anyone with a drone's credential) cannot re-task the swarm.
        (message(2, Body::MapUpdate(east(9))), "unauthorised"),
        (message(7, Body::MapUpdate(east(9))), "unauthorised"),
        (
            message(OPERATOR_ID, bad(5, Layer::Heatmap(vec![1.0; 99]))),
            "oversized",
        ),
        (
            message(OPERATOR_ID, bad(5, clue(10, 0, 1, 2.0))),
            "off_grid",
        ),
        (
            message(OPERATOR_ID, bad(5, clue(0, 0, 1, f32::NAN))),
            "bad_update",
        ),
        (
            message(OPERATOR_ID, bad(5, clue(0, 0, 99, 0.0))),
            "bad_update",
        ),
        (
            message(OPERATOR_ID, bad(0, clue(0, 0, 1, 2.0))),
            "bad_update",
        ),
    ];
    for (bytes, what) in &inputs {
        let e = d.handle_bytes(bytes, 10).expect_err(what);
        assert_eq!(e.name(), *what, "{e}");
    }
    assert_eq!(d.map(), &before, "a refused update never changes the map");
    assert_eq!((d.updates_applied(), d.update_version()), (0, 0));
    let dr = d.dropped();
    assert_eq!(
        (dr.unauthorised, dr.bad_update, dr.oversized, dr.off_grid),
        (2, 3, 1, 1)
    );
    assert_eq!(dr.total(), inputs.len() as u64);
}

#[test]
fn a_drone_re_plans_on_the_next_tick_and_reports_the_version() {
    let mut d = drone(0);
    let t = d.tick(0);
    let west = t.target.expect("a target in the west");
    assert!(west.x < 5, "{west}");
    let found_before = d.found();
    d.handle_bytes(&message(OPERATOR_ID, Body::MapUpdate(east(3))), 50)
        .expect("the operator's update");
    assert_eq!((d.updates_applied(), d.update_version()), (1, 3));
    // The found share is now a share of the east's mass, of which nothing is searched yet.
    assert!(d.found() < found_before && d.found() == 0.0);
    let t = d.tick(100);
    let new = t.target.expect("a target in the east");
    assert!(new.x >= 5, "re-planned to {new}");
    assert_eq!(d.replan(), (Some(1), Some((1, Some(new)))));
    let Body::State(s) = d.state().body else {
        panic!("a state")
    };
    assert_eq!(s.update, 3, "the state acknowledges the version");
    // The same update again, or an older one, changes nothing.
    d.handle_bytes(&message(OPERATOR_ID, Body::MapUpdate(east(3))), 150)
        .expect("idempotent");
    let older = MapUpdate {
        version: 2,
        layer: clue(1, 1, 1, 5.0),
        signature: vec![],
    };
    let e = d
        .handle_bytes(&message(OPERATOR_ID, Body::MapUpdate(older)), 150)
        .expect_err("older");
    assert_eq!(e.name(), "stale");
    assert_eq!(d.updates_applied(), 1);
}

#[test]
fn a_late_joiner_takes_the_update_from_a_snapshot() {
    let mut a = drone(0);
    a.tick(0);
    a.handle_bytes(&message(OPERATOR_ID, Body::MapUpdate(east(4))), 10)
        .expect("update");
    let snap = a.snapshot(20);
    let Body::Snapshot(s) = &snap.body else {
        panic!("a snapshot")
    };
    assert_eq!(s.update.as_ref().map(|u| u.version), Some(4));
    let mut late = drone(1);
    late.peer_alive(0, 100, 20).expect("token");
    late.handle_bytes(&snap.encode(), 30).expect("snapshot");
    assert_eq!(late.update_version(), 4);
    assert_eq!(
        late.map().hash(),
        a.map().hash(),
        "the same map, layer included"
    );
    // A snapshot carrying a malformed update is dropped whole.
    let mut forged: Snapshot = s.clone();
    forged.update = Some(MapUpdate {
        version: 9,
        layer: Layer::Heatmap(vec![1.0; 3]),
        signature: vec![],
    });
    let e = late
        .handle_bytes(&message(0, Body::Snapshot(forged)), 40)
        .expect_err("malformed");
    assert_eq!(e.name(), "oversized");
    assert_eq!(late.update_version(), 4);
}

/// A drone of a secure mission: it knows the operator's public key.
fn secure_drone(id: DroneId, key: &crate::operator_key::OperatorKey) -> DroneCore {
    drone(id).with_operator_key(key.clone())
}

#[test]
fn a_secure_drone_takes_only_updates_the_operator_signed() {
    use crate::operator_key::tests::{key_pair, public, sign};
    let pair = key_pair();
    let key = public(&pair);
    let mut d = secure_drone(1, &key);
    d.tick(0);
    let before = d.map().clone();
    let signed = sign(&pair, MISSION, east(5));
    let mut tampered = signed.clone();
    tampered.layer = clue(0, 0, 2, 50.0);
    let other_mission = sign(&pair, MISSION + 1, east(5));
    let other_key = sign(&key_pair(), MISSION, east(5));
    for (u, what) in [
        (east(5), "unsigned"),
        (tampered, "tampered layer"),
        (other_mission, "signed for another mission"),
        (other_key, "signed by another key"),
    ] {
        let e = d
            .handle_bytes(&message(OPERATOR_ID, Body::MapUpdate(u)), 10)
            .expect_err(what);
        assert_eq!(e.name(), "bad_signature", "{what}: {e}");
    }
    assert_eq!(d.map(), &before, "a refused update never changes the map");
    assert_eq!(d.dropped().bad_signature, 4);
    d.handle_bytes(&message(OPERATOR_ID, Body::MapUpdate(signed)), 20)
        .expect("the operator's signed update");
    assert_eq!((d.updates_applied(), d.update_version()), (1, 5));
}

/// A snapshot of drone 0 (incarnation 100, the one `drone(0)` has) that relays `update`.
fn relaying(update: MapUpdate) -> Vec<u8> {
    let mut a = drone(0);
    a.tick(0);
    let Body::Snapshot(mut s) = a.snapshot(20).body else {
        panic!("a snapshot")
    };
    s.update = Some(update);
    Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: MISSION,
            sender: 0,
            incarnation: 100,
        },
        body: Body::Snapshot(s),
    }
    .encode()
}

#[test]
fn a_late_joiner_refuses_a_forged_or_tampered_update_relayed_in_a_snapshot() {
    use crate::operator_key::tests::{key_pair, public, sign};
    let pair = key_pair();
    let key = public(&pair);
    // What a stolen drone credential can hand a joiner: a snapshot under its own id, from the
    // incarnation whose token the joiner holds, relaying an update the operator never signed.
    let forged = MapUpdate {
        signature: vec![0x30; 70],
        ..east(u64::MAX)
    };
    let mut tampered = sign(&pair, MISSION, east(6));
    tampered.layer = clue(9, 9, 3, 1000.0);
    // The control: a drone without the key (open mode) adopts the forgery, so the check is what stops it.
    let mut open = drone(1);
    open.peer_alive(0, 100, 20).expect("token");
    open.handle_bytes(&relaying(forged.clone()), 30)
        .expect("open mode takes the relayed update");
    assert_eq!(open.update_version(), u64::MAX);
    for (u, what) in [(forged, "forged"), (tampered, "tampered")] {
        let mut late = secure_drone(1, &key);
        late.peer_alive(0, 100, 20).expect("token");
        let before = late.map().clone();
        let e = late.handle_bytes(&relaying(u), 30).expect_err(what);
        assert_eq!(e.name(), "bad_signature", "{what}: {e}");
        assert_eq!(
            late.map(),
            &before,
            "{what}: nothing of the snapshot merged"
        );
        assert_eq!(
            (late.update_version(), late.dropped().bad_signature),
            (0, 1)
        );
    }
    // The operator's own update, relayed by a peer, is taken.
    let mut late = secure_drone(1, &key);
    late.peer_alive(0, 100, 20).expect("token");
    late.handle_bytes(&relaying(sign(&pair, MISSION, east(6))), 30)
        .expect("a signed relayed update");
    assert_eq!(late.update_version(), 6);
}

//! A forged liveliness token in open mode (issue 14, item 7): a token under drone 2's id with a made-up
//! incarnation (the greatest), seen by drones 0 and 1 before drone 2 starts and never withdrawn. Drone 2,
//! started two leases later, must be heard: every message of it merged, the maps identical at the end.

use std::sync::Arc;

use coordinator_free::drone::{DroneConfig, DroneCore};
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::policy::Policy;

const MISSION: u64 = 0xf0e;
const LEASE_MS: u64 = 1000;
const TICK_MS: u64 = 100;

fn core(id: u16, g: &Arc<Grid>, p: &Arc<Policy>) -> DroneCore {
    let cfg = DroneConfig {
        id,
        incarnation: 100 + id as u64,
        mission: MISSION,
        spawn: Cell::new(5, 5),
        target_found: 0.8,
        cap_rounds: 200,
        lease_ms: LEASE_MS,
        digest_every: 5,
        battery: None,
        agents: 3,
    };
    DroneCore::new(cfg, Arc::clone(g), Arc::clone(p))
}

#[test]
fn a_forged_token_held_before_a_drone_starts_does_not_lock_it_out() {
    let w: Vec<f32> = (0..100).map(|i| ((i * 7) % 11) as f32).collect();
    let g = Arc::new(Grid::new(10, 10, w).expect("grid"));
    let p = Arc::new(Policy::default());
    let mut drones: Vec<DroneCore> = (0..2).map(|id| core(id, &g, &p)).collect();
    for d in &mut drones {
        d.peer_alive(2, u64::MAX, 0)
            .expect("the forged token is the first of id 2");
    }
    // Drone 2 starts two leases later: its token, then its messages, every tick.
    let start = 2 * LEASE_MS;
    drones.push(core(2, &g, &p));
    for d in &mut drones[..2] {
        assert_eq!(
            d.peer_alive(2, 102, start),
            Ok(()),
            "the real token takes the id"
        );
    }
    for r in 0..150u64 {
        let now = start + r * TICK_MS;
        let sent: Vec<_> = drones.iter_mut().flat_map(|d| d.tick(now).out).collect();
        for d in &mut drones {
            for m in &sent {
                let _ = d.handle_bytes(&m.encode(), now);
            }
        }
    }
    for d in &drones[..2] {
        assert_eq!(
            d.dropped().total(),
            0,
            "drone 2's messages dropped: {:?}",
            d.dropped()
        );
        assert!(d.members().is_live(2, start + 149 * TICK_MS));
        assert!(d.is_done());
        assert_eq!(d.map(), drones[2].map(), "final maps differ");
    }
    assert!(drones[2].moves() > 0);
    let landed: u32 = (0..100usize).map(|c| drones[0].map().count(2, c)).sum();
    assert!(landed > 0, "none of drone 2's landings reached drone 0");
}

//! What a done drone spends on each snapshot it hears, at 128 drones on a 128 x 128 grid (issue 16).
//!
//! In the confirmation before drones stop, each of N drones hears each of the N - 1 others' snapshots
//! several times. Judging whether a snapshot carried exactly the receiver's map once rebuilt the
//! peer's map: a dense counter array per drone, 64 KiB each on 128 x 128, so 8 MB allocated, zeroed,
//! compared and hashed per snapshot at 128 drones. On 2 cores that outlasted the node's 60 s cap and
//! every drone left by the cap (docs/benchmarks.md, session 8). Counted here with an allocator that
//! tallies bytes: one test in this binary, so nothing else allocates meanwhile.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use coordinator_free::drone::{DroneConfig, DroneCore};
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::merged_map::MergedMap;
use coordinator_free::policy::Policy;
use swarm_proto::{Body, Envelope, Header, PROTOCOL_VERSION, Snapshot, Visit};

/// The system allocator, counting the bytes it hands out.
struct Counting;

static ALLOCATED: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded unchanged to `System`; the counter has no bearing on memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATED.fetch_add(layout.size() as u64, Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc` is passed on as is.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATED.fetch_add(layout.size() as u64, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATED.fetch_add(new_size as u64, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

const MISSION: u64 = 0x5ca1e;
const DRONES: u16 = 128;
const SIDE: usize = 128;
/// Landings per drone: about what 128 drones flew on ring-128 before the target (69 rounds).
const LANDINGS: u32 = 70;

fn envelope(sender: u16, body: Body) -> Envelope {
    Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: MISSION,
            sender,
            incarnation: 1000 + u64::from(sender),
        },
        body,
    }
}

#[test]
fn a_snapshot_of_128_drones_is_judged_without_rebuilding_the_map() {
    let grid = Arc::new(Grid::new(SIDE, SIDE, vec![1.0; SIDE * SIDE]).expect("grid"));
    let cfg = DroneConfig {
        id: 0,
        incarnation: 1000,
        mission: MISSION,
        spawn: Cell::new(64, 64),
        target_found: 0.8,
        cap_rounds: 1000,
        lease_ms: 6000,
        digest_every: 10,
        battery: None,
        agents: DRONES as usize,
    };
    let mut core = DroneCore::new(cfg, grid, Arc::new(Policy::default()));
    for id in 1..DRONES {
        core.peer_alive(id, 1000 + u64::from(id), 0).expect("token");
    }
    // The swarm's map at the end: every drone's landings, spread over the grid.
    let mut swarm = MergedMap::new(SIDE * SIDE);
    for d in 0..DRONES {
        for k in 0..LANDINGS {
            let cell = (u32::from(d) * 97 + k * 131) % (SIDE * SIDE) as u32;
            swarm.merge_visit(d, Visit { cell, count: 1 });
        }
    }
    let snapshot = Snapshot {
        round: LANDINGS,
        bits: swarm.bits(),
        counts: swarm.drone_counts(),
        claims: vec![],
        update: None,
    };
    core.handle(envelope(1, Body::Snapshot(snapshot.clone())), 1)
        .expect("the first snapshot");
    let more: Vec<Envelope> = (2..12)
        .map(|id| envelope(id, Body::Snapshot(snapshot.clone())))
        .collect();
    let count = more.len() as u64;
    let before = ALLOCATED.load(Ordering::Relaxed);
    for env in more {
        core.handle(env, 2).expect("a snapshot");
    }
    let per_snapshot = (ALLOCATED.load(Ordering::Relaxed) - before) / count;
    // Rebuilding allocated 128 x 16,384 x 4 bytes = 8 MiB per snapshot; merging and judging it whole
    // takes far less than one drone's dense counters.
    assert!(
        per_snapshot < 256 * 1024,
        "{per_snapshot} bytes allocated per snapshot of {DRONES} drones"
    );
    eprintln!("{per_snapshot} bytes allocated per snapshot of {DRONES} drones");
}

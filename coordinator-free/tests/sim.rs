//! Deterministic simulation of the coordinator-free swarm: many `DroneCore`s exchanging real wire bytes
//! over a simulated network that drops, duplicates, delays, reorders and partitions messages, while
//! drones are killed, hung, restarted under the same id or join late. Every schedule comes from one seed.
//!
//! Invariants checked on every schedule:
//! 1. no searched cell is ever lost: a drone's searched set never shrinks, and every cell published by a
//!    survivor or delivered to one is in every survivor's final map;
//! 2. after the network heals, every live drone holds every cell any live drone held at the heal within
//!    a bounded number of ticks, and at the end all survivors hold the same map (searched set and counters);
//! 3. once leases settle after the heal, no two live searching drones hold the same target;
//! 4. the mission ends: every survivor stops (target or cap);
//! 5. no drone ever drops an input as `implausible` or `rate_limited` (honest swarms stay within the
//!    growth, path and rate bounds).
//!
//! A failing schedule prints its seed; `SIM_SEED=<seed> cargo test --release -p coordinator-free --test
//! sim replay -- --nocapture` replays exactly that schedule. `SIM_SCHEDULES=<n>` changes how many run.

use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap};
use std::sync::Arc;

use coordinator_free::drone::{DroneConfig, DroneCore, StopReason, catch_up_picks};
use coordinator_free::grid::{Cell, Grid};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use swarm_proto::{Body, Envelope};

/// The simulated radio: range-limited, moving links and multi-hop (issue 15).
#[path = "radio/mod.rs"]
mod radio;

const TICK_MS: u64 = 100;
const LEASE_MS: u64 = 1000;
const DIGEST_EVERY: u32 = 5;
const MISSION: u64 = 0x51u64;

/// The faults of one schedule, all drawn from its seed.
#[derive(Clone, Debug)]
struct Plan {
    width: usize,
    height: usize,
    drones: usize,
    /// Every fault ends before this tick; afterwards the network is perfect.
    heal: u64,
    loss: f64,
    dup: f64,
    max_delay_ms: u64,
    /// (members of side A as a bit mask, from tick, to tick).
    partition: Option<(u32, u64, u64)>,
    /// (drone, tick).
    kills: Vec<(usize, u64)>,
    /// (drone, tick): a killed drone starts again under the same id, a new incarnation.
    restart: Option<(usize, u64)>,
    /// (drone, from tick, to tick): SIGSTOP then SIGCONT.
    hang: Option<(usize, u64, u64)>,
    /// (drone, tick): one more drone joins the mission under way.
    late: Option<(usize, u64)>,
}

impl Plan {
    /// A map's shape and its drones, with no fault at all.
    fn fault_free(width: usize, height: usize, drones: usize) -> Plan {
        Plan {
            width,
            height,
            drones,
            heal: 0,
            loss: 0.0,
            dup: 0.0,
            max_delay_ms: 0,
            partition: None,
            kills: Vec::new(),
            restart: None,
            hang: None,
            late: None,
        }
    }

    fn draw(rng: &mut Xoshiro256PlusPlus) -> Plan {
        let drones = rng.random_range(2..=6usize);
        let heal = rng.random_range(10..70u64);
        let mut p = Plan {
            width: rng.random_range(8..=14),
            height: rng.random_range(8..=14),
            drones,
            heal,
            loss: [0.0, 0.05, 0.1, 0.3, 0.6][rng.random_range(0..5)],
            dup: [0.0, 0.1, 0.3][rng.random_range(0..3)],
            max_delay_ms: [0, 50, 150, 400][rng.random_range(0..4)],
            partition: None,
            kills: Vec::new(),
            restart: None,
            hang: None,
            late: None,
        };
        if rng.random_bool(0.5) {
            let mask = rng.random_range(1..(1u32 << drones) - 1);
            let from = rng.random_range(0..heal - 5);
            p.partition = Some((mask, from, rng.random_range(from + 1..heal)));
        }
        // Kill up to drones - 1, never all of them.
        let kills = rng.random_range(0..drones.min(3));
        let mut ids: Vec<usize> = (0..drones).collect();
        for _ in 0..kills {
            let d = ids.swap_remove(rng.random_range(0..ids.len()));
            p.kills.push((d, rng.random_range(0..heal)));
        }
        if let Some(&(d, t)) = p.kills.first()
            && t + 1 < heal
            && rng.random_bool(0.5)
        {
            p.restart = Some((d, rng.random_range(t + 1..heal)));
        }
        if !ids.is_empty() && rng.random_bool(0.3) {
            let d = ids[rng.random_range(0..ids.len())];
            let from = rng.random_range(0..heal - 3);
            p.hang = Some((d, from, rng.random_range(from + 1..heal)));
        }
        if rng.random_bool(0.3) {
            p.late = Some((drones, rng.random_range(1..heal)));
        }
        p
    }
}

struct Proc {
    core: DroneCore,
    alive: bool,
    /// Cells this process ever published in a searched delta.
    published: BTreeSet<u32>,
    /// Cells delivered to this process (any message kind).
    delivered: BTreeSet<u32>,
    searched_before: u32,
}

/// A message in flight: (due ms, random order key) -> (to, bytes).
type InFlight = BinaryHeap<Reverse<(u64, u64, usize, Vec<u8>)>>;

#[derive(Default, Debug)]
struct Stats {
    faults: u64,
    messages: u64,
    lost: u64,
    repair_ticks: u64,
}

fn grid(plan: &Plan, rng: &mut Xoshiro256PlusPlus) -> Arc<Grid> {
    let n = plan.width * plan.height;
    let mut w: Vec<f32> = (0..n)
        .map(|_| {
            if rng.random_bool(0.4) {
                0.0
            } else {
                rng.random_range(1..=10) as f32
            }
        })
        .collect();
    w[n - 1] = 5.0;
    Arc::new(Grid::new(plan.width, plan.height, w).expect("grid"))
}

fn cells_of(env: &Envelope) -> Vec<u32> {
    match &env.body {
        Body::Searched(s) => s.visits.iter().map(|v| v.cell).collect(),
        Body::Reached(c) => vec![c.cell],
        Body::Digest(d) => bits(&d.bits),
        Body::Snapshot(s) => bits(&s.bits),
        _ => Vec::new(),
    }
}

fn bits(b: &[u8]) -> Vec<u32> {
    (0..b.len() * 8)
        .filter(|&i| b[i / 8] & (1 << (i % 8)) != 0)
        .map(|i| i as u32)
        .collect()
}

fn searched(core: &DroneCore) -> BTreeSet<u32> {
    (0..core.map().len() as u32)
        .filter(|&i| core.map().is_searched(i as usize))
        .collect()
}

/// Runs one schedule; `Err` says which invariant broke.
#[allow(clippy::needless_range_loop)]
fn run(seed: u64) -> Result<Stats, String> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let plan = Plan::draw(&mut rng);
    let g = grid(&plan, &mut rng);
    let policy = Arc::new(swarm_assets::policy().map_err(|e| e.to_string())?.0);
    let spawn = Cell::new(
        rng.random_range(0..plan.width as i32),
        rng.random_range(0..plan.height as i32),
    );
    let cap = (plan.width * plan.height) as u32;
    let total = plan.drones + usize::from(plan.late.is_some());
    let new_core = |id: usize, incarnation: u64| {
        DroneCore::new(
            DroneConfig {
                id: id as u16,
                incarnation,
                mission: MISSION,
                spawn,
                target_found: 0.8,
                cap_rounds: cap,
                lease_ms: LEASE_MS,
                digest_every: DIGEST_EVERY,
                battery: None,
                agents: total,
            },
            Arc::clone(&g),
            Arc::clone(&policy),
        )
    };
    let mut procs: Vec<Proc> = (0..total)
        .map(|id| Proc {
            core: new_core(id, 1000 + id as u64),
            alive: id < plan.drones,
            published: BTreeSet::new(),
            delivered: BTreeSet::new(),
            searched_before: 0,
        })
        .collect();
    let mut stats = Stats {
        faults: plan.kills.len() as u64
            + u64::from(plan.partition.is_some())
            + u64::from(plan.restart.is_some())
            + u64::from(plan.hang.is_some())
            + u64::from(plan.late.is_some()),
        ..Stats::default()
    };
    let hung = |d: usize, t: u64| plan.hang.is_some_and(|(h, a, b)| h == d && t >= a && t < b);
    let split = |a: usize, b: usize, t: u64| {
        plan.partition.is_some_and(|(mask, from, to)| {
            t >= from && t < to && ((mask >> a) & 1) != ((mask >> b) & 1)
        })
    };
    // Who sees whose liveliness token: seen[j][i] = incarnation of i that j believes in.
    let mut seen: Vec<Vec<Option<u64>>> = vec![vec![None; total]; total];
    // Ticks since the link i-j was cut (partition or hang); the token goes after the lease.
    let mut cut_since: Vec<Vec<Option<u64>>> = vec![vec![None; total]; total];
    let mut net: InFlight = BinaryHeap::new();
    let mut heal_union: Option<BTreeSet<u32>> = None;
    let mut pending_gone: Vec<(usize, usize, u64)> = Vec::new();
    let repair_bound = 2 * DIGEST_EVERY as u64 + 3;
    let mut repaired_at: Option<u64> = None;
    let mut all_done_at: Option<u64> = None;
    let max_ticks = plan.heal + 4 * cap as u64 + 200;
    let mut t = 0u64;
    loop {
        let now = t * TICK_MS;
        let faulty = t < plan.heal;
        // Process events: kills, restarts, late joins.
        for &(d, kt) in &plan.kills {
            if kt == t && procs[d].alive {
                procs[d].alive = false;
                let inc = procs[d].core.config().incarnation;
                for j in 0..total {
                    if j != d && procs[j].alive {
                        // A hung process reads the token's loss after the messages buffered before it.
                        if hung(j, t) {
                            pending_gone.push((j, d, inc));
                        } else if seen[j][d] == Some(inc) {
                            procs[j].core.peer_gone(d as u16, inc);
                        }
                        seen[j][d] = None;
                    }
                }
            }
        }
        let joins: Vec<usize> = plan
            .restart
            .iter()
            .chain(plan.late.iter())
            .filter(|&&(_, jt)| jt == t)
            .map(|&(d, _)| d)
            .collect();
        for d in joins {
            if procs[d].alive {
                continue;
            }
            let inc = procs[d].core.config().incarnation + 1;
            procs[d].core = new_core(d, inc);
            // As the node's start barrier finds peers flying and says so.
            procs[d].core.joined_under_way();
            procs[d].alive = true;
            procs[d].searched_before = 0;
            // What the dead incarnation published but nobody received died with it.
            procs[d].published.clear();
            // The new process has seen no token yet.
            for v in seen[d].iter_mut() {
                *v = None;
            }
            procs[d].delivered.clear();
            // Before its first move it queries the snapshots of two peers, picked as the core picks
            // them from the ones the shell's barrier heard: the reachable ones.
            let heard = (0..total)
                .filter(|&j| j != d && procs[j].alive && !hung(j, t) && !split(d, j, t))
                .map(|j| j as u16);
            for j in catch_up_picks(d as u16, heard) {
                let snap = procs[usize::from(j)].core.snapshot(now).encode();
                let _ = procs[d].core.handle_bytes(&snap, now);
            }
        }
        // Liveliness, as zenoh reports it: a killed peer goes at once, a cut-off one after the lease,
        // and a token comes back when the link does.
        for j in 0..total {
            for i in 0..total {
                if i == j || !procs[i].alive || !procs[j].alive {
                    cut_since[j][i] = None;
                    continue;
                }
                let cut = split(i, j, t) || hung(i, t) || hung(j, t);
                let inc = procs[i].core.config().incarnation;
                if cut {
                    let since = *cut_since[j][i].get_or_insert(t);
                    if (t - since) * TICK_MS >= LEASE_MS && seen[j][i] == Some(inc) && !hung(j, t) {
                        procs[j].core.peer_gone(i as u16, inc);
                        seen[j][i] = None;
                    }
                } else {
                    cut_since[j][i] = None;
                    if seen[j][i] != Some(inc) {
                        if let Some(old) = seen[j][i] {
                            procs[j].core.peer_gone(i as u16, old);
                        }
                        let _ = procs[j].core.peer_alive(i as u16, inc, now);
                        seen[j][i] = Some(inc);
                    }
                }
            }
        }
        // Deliveries due.
        let mut kept = Vec::new();
        while let Some(Reverse((due, _, _, _))) = net.peek() {
            if *due > now {
                break;
            }
            let Some(Reverse((due, key, to, bytes))) = net.pop() else {
                break;
            };
            if !procs[to].alive {
                continue;
            }
            if hung(to, t) {
                // A stopped process's socket buffers; it reads them when it resumes.
                kept.push(Reverse((due, key, to, bytes)));
                continue;
            }
            stats.messages += 1;
            if procs[to].core.handle_bytes(&bytes, now).is_ok()
                && let Ok(env) = Envelope::decode(&bytes, MISSION)
            {
                procs[to].delivered.extend(cells_of(&env));
            }
        }
        net.extend(kept);
        pending_gone.retain(|&(j, d, inc)| {
            if hung(j, t) {
                return true;
            }
            procs[j].core.peer_gone(d as u16, inc);
            false
        });
        // Ticks.
        let mut order: Vec<usize> = (0..total).collect();
        for i in (1..order.len()).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        for &d in &order {
            if !procs[d].alive || hung(d, t) {
                continue;
            }
            let tick = procs[d].core.tick(now);
            if tick.rejoined {
                // Told it was presumed dead: it catches up from two peers' snapshots before moving on
                // (a source hung or cut off does not answer).
                for j in procs[d].core.catch_up_sources(now) {
                    let j = usize::from(j);
                    if procs[j].alive && !hung(j, t) && !split(d, j, t) {
                        let snap = procs[j].core.snapshot(now).encode();
                        let _ = procs[d].core.handle_bytes(&snap, now);
                    }
                }
            }
            for env in &tick.out {
                if let Body::Searched(s) = &env.body {
                    procs[d].published.extend(s.visits.iter().map(|v| v.cell));
                }
                let bytes = env.encode();
                for to in 0..total {
                    if to == d || !procs[to].alive || split(d, to, t) {
                        continue;
                    }
                    let (loss, dup, delay) = if faulty {
                        (plan.loss, plan.dup, plan.max_delay_ms)
                    } else {
                        (0.0, 0.0, 0)
                    };
                    if rng.random_bool(loss) {
                        stats.lost += 1;
                        continue;
                    }
                    let copies = if rng.random_bool(dup) { 2 } else { 1 };
                    for _ in 0..copies {
                        let due = now + rng.random_range(0..=delay);
                        net.push(Reverse((due, rng.random(), to, bytes.clone())));
                    }
                }
            }
        }
        // Invariant 1: no drone's searched set ever shrinks.
        for (d, p) in procs.iter_mut().enumerate() {
            let n = p.core.map().searched_count();
            if p.alive && n < p.searched_before {
                return Err(format!("drone {d}'s searched set shrank at tick {t}"));
            }
            p.searched_before = n;
            // Invariant 5: honest drones never look implausible or flood one another, whatever the
            // network and the faults do (checked every tick: a restart replaces the core).
            let dr = p.core.dropped();
            if dr.implausible + dr.rate_limited > 0 {
                return Err(format!(
                    "drone {d} dropped honest input at tick {t}: {} implausible, {} rate_limited",
                    dr.implausible, dr.rate_limited
                ));
            }
        }
        let live: Vec<usize> = (0..total).filter(|&d| procs[d].alive).collect();
        // Invariant 2: after the heal, every live drone catches up with what any held at the heal.
        if t == plan.heal {
            let mut u = BTreeSet::new();
            for &d in &live {
                u.extend(searched(&procs[d].core));
            }
            heal_union = Some(u);
        }
        if let Some(u) = &heal_union
            && repaired_at.is_none()
        {
            if live
                .iter()
                .all(|&d| searched(&procs[d].core).is_superset(u))
            {
                repaired_at = Some(t);
                stats.repair_ticks = t - plan.heal;
            } else if t > plan.heal + repair_bound {
                return Err(format!(
                    "maps not repaired {repair_bound} ticks after the heal at tick {}",
                    plan.heal
                ));
            }
        }
        // Invariant 3a: a killed or hung drone's claim counts nowhere once its lease ran out.
        // Its last message may arrive up to the network's delay after it went silent.
        let lease_ticks = (LEASE_MS + plan.max_delay_ms) / TICK_MS + 1;
        let silenced = plan
            .kills
            .iter()
            .map(|&(d, k)| (d, k))
            .chain(plan.hang.iter().map(|&(d, a, _)| (d, a)))
            .filter(|&(d, k)| k + lease_ticks == t && (hung(d, t) || !procs[d].alive));
        for (d, _) in silenced.collect::<Vec<_>>() {
            let inc = procs[d].core.config().incarnation;
            // A receiver hung meanwhile reads the silent drone's last messages only when it resumes.
            let was_hung =
                |j: usize, k: u64| plan.hang.is_some_and(|(h, a, b)| h == j && a <= t && b > k);
            for &j in live
                .iter()
                .filter(|&&j| j != d && !was_hung(j, t - lease_ticks))
            {
                let c = &procs[j].core;
                let holds = c.claims().entries().any(|(h, e)| {
                    h == d as u16
                        && e.incarnation == inc
                        && e.claimed().is_some_and(|cell| {
                            c.claims().winner(cell, |x| c.members().is_live(x, now)) == Some(h)
                        })
                });
                if holds {
                    return Err(format!(
                        "drone {j} still honours silent drone {d}'s claim at tick {t}: {:?}",
                        c.members().all().find(|(i, _)| *i == d as u16)
                    ));
                }
            }
        }
        // Invariant 3: once leases settled after the heal, one live holder per target.
        if t > plan.heal + LEASE_MS / TICK_MS + 2 {
            let mut held = BTreeSet::new();
            for &d in &live {
                let c = &procs[d].core;
                if let Some(tg) = c.target().filter(|_| !c.is_done())
                    && !held.insert((tg.x, tg.y))
                {
                    return Err(format!("two live drones hold target {tg:?} at tick {t}"));
                }
            }
        }
        if live.iter().all(|&d| procs[d].core.is_done()) && t >= plan.heal {
            let at = *all_done_at.get_or_insert(t);
            if t >= at + 2 * DIGEST_EVERY as u64 + 2 {
                break;
            }
        } else {
            all_done_at = None;
        }
        if t >= max_ticks {
            return Err(format!(
                "mission did not end within {max_ticks} ticks (invariant 4)"
            ));
        }
        t += 1;
    }
    // Invariants 1 and 2 at the end.
    let live: Vec<usize> = (0..total).filter(|&d| procs[d].alive).collect();
    let mut required = BTreeSet::new();
    for &d in &live {
        required.extend(procs[d].published.iter().copied());
        required.extend(procs[d].delivered.iter().copied());
    }
    let first = &procs[live[0]].core;
    for &d in &live {
        let s = searched(&procs[d].core);
        if let Some(c) = required.difference(&s).next() {
            return Err(format!("survivor {d} lost searched cell {c}"));
        }
        if procs[d].core.map() != first.map() {
            return Err(format!(
                "survivors {} and {d} ended with different maps",
                live[0]
            ));
        }
    }
    Ok(stats)
}

fn check(seed: u64) -> Result<Stats, String> {
    match std::panic::catch_unwind(|| run(seed)) {
        Ok(r) => r,
        Err(e) => Err(format!(
            "panicked: {}",
            e.downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        )),
    }
}

/// The count in environment variable `name` (a longer run's `SIM_SCHEDULES=20000`, say), else `default`.
fn env_count(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

#[test]
fn thousands_of_faulty_schedules_keep_every_invariant() {
    let n: u64 = env_count("SIM_SCHEDULES", 2000);
    let base: u64 = env_count("SIM_BASE", 0);
    let started = std::time::Instant::now();
    let mut failures = Vec::new();
    let mut totals = Stats::default();
    let mut max_repair = 0;
    for seed in base..base + n {
        match check(seed) {
            Ok(s) => {
                totals.faults += s.faults;
                totals.messages += s.messages;
                totals.lost += s.lost;
                max_repair = max_repair.max(s.repair_ticks);
            }
            Err(e) => {
                eprintln!(
                    "schedule failed: seed {seed}: {e}\n  replay: SIM_SEED={seed} cargo test --release -p coordinator-free --test sim replay -- --nocapture"
                );
                failures.push(seed);
            }
        }
    }
    eprintln!(
        "{n} schedules in {:.1} s: {} faults injected (kills, restarts, hangs, partitions, late joins), {} messages delivered, {} dropped by the network, longest repair {} ticks after the heal, {} failed",
        started.elapsed().as_secs_f64(),
        totals.faults,
        totals.messages,
        totals.lost,
        max_repair,
        failures.len()
    );
    assert!(failures.is_empty(), "failing seeds: {failures:?}");
}

#[test]
fn replay() {
    let Some(seed) = std::env::var("SIM_SEED").ok().and_then(|s| s.parse().ok()) else {
        return;
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    eprintln!("seed {seed}: {:?}", Plan::draw(&mut rng));
    let a = check(seed);
    let b = check(seed);
    eprintln!("{a:?}");
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "a replay is exact");
    assert!(a.is_ok(), "{a:?}");
}

#[test]
fn one_schedule_replays_exactly() {
    for seed in [1, 7, 42] {
        let (a, b) = (check(seed), check(seed));
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }
}

/// How a done drone decides to leave, in [`stall_mission`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StopRule {
    /// The rule `swarm-node run` had until 2026-12-13: every peer it considers live reports done for
    /// `LINGER` ticks in a row (a peer that lapsed no longer holds it back).
    LivePeersDone,
    /// [`DroneCore::may_stop`] at a tick after `MIN_LINGER` ticks done, as `swarm-node run` did until
    /// 2026-12-15: it often left at the first tick the rule held, so the snapshot of that tick was its
    /// only confirmation, and it was lost when the session closed.
    CoreOnce,
    /// [`DroneCore::may_stop`] held at more than `MIN_LINGER` ticks in a row, as `swarm-node run` does
    /// now: the core sends its snapshot at each, so its peers get the final map before it leaves. Its
    /// cap waits while some peer it still hears has not confirmed its map
    /// ([`DroneCore::hears_unconfirmed`]).
    Core,
    /// [`StopRule::Core`] with the cap `swarm-node run` had until session 8: done for the cap, a drone
    /// left whoever it still heard.
    CoreBlindCap,
}

/// What [`stall_mission`] saw.
#[derive(Debug, Default)]
struct StallStats {
    /// Cells published by some drone but missing from some drone's map when it left.
    lost: usize,
    /// Drones that left on the node's hard cap rather than on their stopping rule.
    capped: usize,
    /// The tick at which the last drone left.
    ended: u64,
    /// Drones whose map when they left differs from the first drone's, counters included.
    maps_differ: usize,
    /// Drones that left by the grace ([`StopReason::Grace`]): some peer never confirmed its map.
    graced: usize,
    /// Messages put on the network (one per receiver) and their bytes.
    sent: u64,
    bytes: u64,
    /// Snapshots published (once per sender, whatever the receivers).
    snapshots: u64,
}

/// The network of [`stall_mission`].
#[derive(Clone, Copy, Debug)]
enum Faults {
    /// One drone's links stall past the lease (drawn from the seed), with some loss besides.
    Stall,
    /// No stall: `drones` drones and this share of the messages lost, as `swarm-tests::chaos
    /// ten_percent_loss` injects in the nodes.
    Loss { drones: usize, loss: f64 },
    /// The start barrier ran out (as under 30% loss with `--netns`) with one drone connected to nobody,
    /// or to one peer only (its relay): its other links come up only 6 to 10 leases into the mission,
    /// past the grace. With `at_barrier` it and they heard each other's token and waiting state at
    /// the barrier and the links then closed; without, they never heard each other at all. The rest
    /// is a full mesh.
    Unheard { at_barrier: bool },
    /// No loss; what one drone sends at tick t reaches its peers at tick (1 + `slowdown`) t + 1: a
    /// backlog that grows as the mission goes on, as the messages of 256 drones on 2 cores fell 23-59 s
    /// behind at 2000 ms ticks (issue 16). The drone is heard all along, later and later.
    Backlog { slowdown: u64 },
    /// A flat mesh that stayed partial, as 128 flat drones on 2 cores did (issue 16: each heard 12 to
    /// 124 of its 127 peers directly, median 61): `drones` drones, each pair linked with probability
    /// `link` (redrawn until the links connect the swarm), and an unlinked pair never hears each
    /// other, neither token nor message, for the whole mission. No loss. What a drone learns of a
    /// drone it is not linked to comes through the others' digests and summaries.
    Partial { drones: usize, link: f64 },
}

/// The links of [`Faults::Partial`]: each pair with probability `link`, drawn again until every drone
/// reaches every other through them.
#[allow(clippy::needless_range_loop)]
fn partial_links(rng: &mut Xoshiro256PlusPlus, drones: usize, link: f64) -> Vec<Vec<bool>> {
    loop {
        let mut linked = vec![vec![false; drones]; drones];
        for a in 0..drones {
            for b in a + 1..drones {
                let l = rng.random_bool(link);
                (linked[a][b], linked[b][a]) = (l, l);
            }
        }
        let mut reached = vec![false; drones];
        let mut next = vec![0];
        reached[0] = true;
        while let Some(a) = next.pop() {
            for b in 0..drones {
                if linked[a][b] && !reached[b] {
                    reached[b] = true;
                    next.push(b);
                }
            }
        }
        if reached.iter().all(|&r| r) {
            return linked;
        }
    }
}

/// How long the start barrier of [`Faults::Unheard`] lasted before the first tick, ms (the node's
/// `--wait-ms` default).
const BARRIER_MS: u64 = 10_000;

/// The failure of the `--netns` runs, scripted: real loss made one drone's TCP links stall past zenoh's
/// lease. For the lease the messages it sends and receives queue up; then zenoh closes the links (what was
/// queued is lost) and each side sees the other's liveliness token go; `back` ticks after the stall began
/// the links reconnect and the tokens return (the same incarnation). Meanwhile the others reach the target
/// and become done. Every drone leaves when its stopping rule says so (or on the node's hard cap), and
/// then closes its session: its token goes at once for everyone. No drone is killed, so every cell any
/// drone published must be in every drone's map when it leaves.
#[allow(clippy::needless_range_loop)]
fn stall_mission(seed: u64, rule: StopRule, faults: Faults) -> StallStats {
    const LINGER: u32 = 10;
    const MIN_LINGER: u32 = 2;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x57a11);
    let mut drones = rng.random_range(3..=5usize);
    if let Faults::Loss { drones: n, .. } | Faults::Partial { drones: n, .. } = faults {
        drones = n;
    }
    let (w, h) = (rng.random_range(8..=12), rng.random_range(8..=12));
    let plan = Plan::fault_free(w, h, drones);
    let g = grid(&plan, &mut rng);
    let policy = Arc::new(swarm_assets::policy().expect("policy").0);
    let spawn = Cell::new(rng.random_range(0..w as i32), rng.random_range(0..h as i32));
    let stalled = rng.random_range(0..drones);
    let mut from = rng.random_range(3..20u64);
    let lease_ticks = LEASE_MS / TICK_MS;
    // Back after 1.2 to 4 leases: longer than the lease, shorter than the grace.
    let mut back = from + rng.random_range(lease_ticks + 2..=lease_ticks * 4);
    let mut loss = [0.0, 0.05, 0.1][rng.random_range(0..3)];
    if let Faults::Loss { loss: l, .. } = faults {
        (back, loss) = (from, l);
    }
    // Under `Partial`: no stall, no loss; who is linked to whom, for the whole mission.
    let mut linked = vec![vec![true; drones]; drones];
    if let Faults::Partial { link, .. } = faults {
        (back, loss) = (from, 0.0);
        linked = partial_links(&mut rng, drones, link);
    }
    let unlinked = |a: usize, b: usize| !linked[a][b];
    // Under `Unheard`: the drone `stalled` hears nobody, or `relay` only, from the barrier on until
    // `back`, and the mission starts after the barrier.
    let (mut relay, mut start) = (None, 0);
    if let Faults::Unheard { .. } = faults {
        let r = (stalled + rng.random_range(1..drones)) % drones;
        relay = rng.random_bool(0.5).then_some(r);
        (start, from) = (BARRIER_MS, 0);
        back = rng.random_range(6 * lease_ticks..=10 * lease_ticks);
    }
    // Under `Backlog`: the late drone's messages, each with the tick it is delivered at.
    let mut late: Vec<(u64, usize, usize, Vec<u8>)> = Vec::new();
    let backlog = match faults {
        Faults::Backlog { slowdown } => {
            (back, loss) = (from, 0.0);
            Some(slowdown)
        }
        _ => None,
    };
    let mut cores: Vec<DroneCore> = (0..drones)
        .map(|id| {
            DroneCore::new(
                DroneConfig {
                    id: id as u16,
                    incarnation: 1000 + id as u64,
                    mission: MISSION,
                    spawn,
                    target_found: 0.8,
                    cap_rounds: (w * h) as u32,
                    lease_ms: LEASE_MS,
                    digest_every: DIGEST_EVERY,
                    battery: None,
                    agents: drones,
                },
                Arc::clone(&g),
                Arc::clone(&policy),
            )
            .expecting(drones)
        })
        .collect();
    let inc = |d: usize| 1000 + d as u64;
    let cut = |a: usize, b: usize, t: u64| {
        let split = (a == stalled) != (b == stalled) && relay.is_none_or(|r| a != r && b != r);
        split && t >= from && t < back
    };
    barrier(&mut cores, faults, |a, b| cut(a, b, 0), |a, b| linked[a][b]);
    let mut left: Vec<Option<coordinator_free::merged_map::MergedMap>> = vec![None; drones];
    let mut published = BTreeSet::new();
    let mut linger = vec![0u32; drones];
    let mut settled = vec![0u32; drones];
    let mut held = vec![0u32; drones];
    // Messages in flight, one tick of latency: (to, from, bytes); a stalled link's wait in `queued`.
    let mut inflight: Vec<(usize, usize, Vec<u8>)> = Vec::new();
    let mut queued: Vec<(usize, usize, Vec<u8>)> = Vec::new();
    let mut stats = StallStats::default();
    let cap_ms = (u64::from(LINGER) * 10 * TICK_MS)
        .max(2 * LEASE_MS * coordinator_free::drone::STOP_GRACE_LEASES);
    for t in 0..2000u64 {
        let now = start + t * TICK_MS;
        // The stalled links: at the lease zenoh closes them (the queue is lost, the tokens go); at `back`
        // they reconnect and the tokens come back.
        if t == from + lease_ticks {
            queued.clear();
            for j in 0..drones {
                for i in (0..drones).filter(|&i| cut(i, j, t) && left[i].is_none()) {
                    cores[j].peer_gone_at(i as u16, inc(i), now);
                }
            }
        }
        if t == back {
            for j in (0..drones).filter(|&j| left[j].is_none()) {
                for i in (0..drones).filter(|&i| cut(i, j, from) && left[i].is_none()) {
                    let _ = cores[j].peer_alive(i as u16, inc(i), now);
                }
            }
        }
        let due: Vec<_> = late
            .extract_if(.., |m| m.0 <= t)
            .map(|m| (m.1, m.2, m.3))
            .collect();
        for (to, from_d, bytes) in due.into_iter().chain(std::mem::take(&mut inflight)) {
            if left[to].is_some() || unlinked(from_d, to) {
                continue;
            }
            if cut(from_d, to, t) {
                if t < from + lease_ticks {
                    queued.push((to, from_d, bytes));
                }
                continue;
            }
            let _ = cores[to].handle_bytes(&bytes, now);
        }
        if t == back {
            // Nothing queued survives the closed links.
            queued.clear();
        }
        for d in 0..drones {
            if left[d].is_some() {
                continue;
            }
            let tick = cores[d].tick(now);
            // What this tick sends is still in zenoh's queues if the drone leaves right after it.
            let unsent = inflight.len();
            for env in &tick.out {
                if let Body::Searched(s) = &env.body {
                    published.extend(s.visits.iter().map(|v| v.cell));
                }
                stats.snapshots += u64::from(matches!(env.body, Body::Snapshot(_)));
                let bytes = env.encode();
                for to in
                    (0..drones).filter(|&to| to != d && left[to].is_none() && !unlinked(d, to))
                {
                    stats.sent += 1;
                    stats.bytes += bytes.len() as u64;
                    if let Some(slowdown) = backlog.filter(|_| d == stalled) {
                        // Queued in the routers: delivered late, even after the sender left.
                        late.push(((1 + slowdown) * t + 1, to, d, bytes.clone()));
                    } else if !rng.random_bool(loss) {
                        inflight.push((to, d, bytes.clone()));
                    }
                }
            }
            let c = &cores[d];
            if !c.is_done() {
                continue;
            }
            linger[d] += 1;
            let stop = match rule {
                StopRule::LivePeersDone => {
                    let all_done = c
                        .members()
                        .live(now)
                        .all(|(_, p)| p.state.is_some_and(|s| s.mode == swarm_proto::Mode::Done));
                    settled[d] = if all_done { settled[d] + 1 } else { 0 };
                    settled[d] > LINGER
                }
                StopRule::CoreOnce => c.may_stop(now) && linger[d] > MIN_LINGER,
                StopRule::Core | StopRule::CoreBlindCap => {
                    held[d] = if c.may_stop(now) { held[d] + 1 } else { 0 };
                    held[d] > MIN_LINGER
                }
            };
            let waits = rule == StopRule::Core && c.hears_unconfirmed(now);
            let capped = c.done_for(now).is_some_and(|x| x >= cap_ms) && !waits;
            if c.stop_check(now) == Some(StopReason::Synced) {
                // "Synced" says every peer confirmed holding exactly this map (by snapshot or by
                // summary): maps only grow, so every drone still flying or waiting holds all of it.
                for j in (0..drones).filter(|&j| j != d && left[j].is_none()) {
                    let mut both = cores[j].map().clone();
                    both.merge(c.map());
                    assert!(
                        both == *cores[j].map(),
                        "seed {seed}: drone {d} is synced at tick {t} but drone {j} lacks some of its map"
                    );
                }
            }
            if stop || capped {
                stats.capped += usize::from(!stop);
                stats.graced += usize::from(stop && c.stop_check(now) == Some(StopReason::Grace));
                left[d] = Some(c.map().clone());
                // Closing the session loses what it had not sent yet: this tick's messages.
                inflight.truncate(unsent);
                // Its session closes: every peer linked to it sees its token go.
                for j in (0..drones).filter(|&j| j != d && left[j].is_none() && !unlinked(d, j)) {
                    cores[j].peer_gone(d as u16, inc(d));
                }
            }
        }
        if left.iter().all(Option::is_some) {
            stats.ended = t;
            break;
        }
    }
    assert!(
        left.iter().all(Option::is_some),
        "seed {seed}: the mission did not end"
    );
    for (d, c) in cores.iter().enumerate() {
        let dr = c.dropped();
        assert_eq!(
            (dr.implausible, dr.rate_limited),
            (0, 0),
            "seed {seed}: drone {d} dropped honest input"
        );
    }
    let maps: Vec<_> = left.into_iter().flatten().collect();
    for m in &maps {
        let s: BTreeSet<u32> = (0..m.len() as u32)
            .filter(|&i| m.is_searched(i as usize))
            .collect();
        stats.lost = stats.lost.max(published.difference(&s).count());
    }
    stats.maps_differ = maps.iter().filter(|m| *m != &maps[0]).count();
    stats
}

/// The start of a [`stall_mission`]: every drone's token reaches every other at time 0. Under
/// [`Faults::Unheard`] the barrier also carries the waiting states, except between the `split` pairs,
/// which heard each other only `at_barrier`, and whose links then closed before the first tick. Only
/// `linked` pairs hear each other at all ([`Faults::Partial`]).
fn barrier(
    cores: &mut [DroneCore],
    faults: Faults,
    split: impl Fn(usize, usize) -> bool,
    linked: impl Fn(usize, usize) -> bool,
) {
    let inc = |d: usize| 1000 + d as u64;
    let heard = |a, b| {
        linked(a, b)
            && match faults {
                Faults::Unheard { at_barrier } => at_barrier || !split(a, b),
                _ => true,
            }
    };
    let waiting: Vec<Envelope> = cores.iter().map(|c| c.waiting_state(true)).collect();
    let n = cores.len();
    for (j, c) in cores.iter_mut().enumerate() {
        for i in (0..n).filter(|&i| i != j && heard(i, j)) {
            c.peer_alive(i as u16, inc(i), 0).expect("token");
            if let Faults::Unheard { .. } = faults {
                c.handle(waiting[i].clone(), 0).expect("a waiting state");
            }
        }
        for i in (0..n).filter(|&i| i != j && split(i, j)) {
            // The pair's link closed during the barrier: the token went.
            c.peer_gone(i as u16, inc(i));
        }
    }
}

/// Issue 6's invariant across a link stall past the lease while the others finish: with the old rule
/// (stop once every *live* peer is done) survivors leave without cells the stalled drone searched; with
/// `DroneCore::may_stop` none is ever lost, and no drone needs the hard cap.
#[test]
fn a_link_stalled_past_the_lease_while_peers_finish_loses_no_cell() {
    // Seed 4 is the schedule named in docs/reliability.md: the old rule loses 13 cells in it.
    let old = stall_mission(4, StopRule::LivePeersDone, Faults::Stall);
    assert!(old.lost > 0, "seed 4 reproduces the loss: {old:?}");
    let n: u64 = env_count("SIM_STALLS", 100);
    let (mut old_lost, mut longest) = (0, 0);
    for seed in 0..n {
        let s = stall_mission(seed, StopRule::Core, Faults::Stall);
        assert_eq!(s.lost, 0, "seed {seed}: {s:?}");
        assert_eq!(s.capped, 0, "seed {seed}: {s:?}");
        assert_eq!(s.maps_differ, 0, "seed {seed}: {s:?}");
        let o = stall_mission(seed, StopRule::LivePeersDone, Faults::Stall);
        old_lost += usize::from(o.lost > 0);
        longest = longest.max(s.ended.saturating_sub(o.ended));
    }
    eprintln!(
        "{n} stall schedules: the old stopping rule lost cells in {old_lost}, the core's in none \
         (at most {longest} ticks longer)"
    );
}

/// Issue 15: under 10% loss a done drone must not leave while a peer's map differs from its own, visit
/// counters included. The old rule counted a done peer as synced on a digest, which carries only the
/// searched set, so a drone left with a peer's counter short of the truth.
#[test]
fn under_loss_drones_leave_with_identical_maps_counters_included() {
    let n: u64 = env_count("SIM_LOSSY", 200);
    let (mut failed, mut sent, mut bytes, mut ended) = (Vec::new(), 0, 0, 0);
    for seed in 0..n {
        let s = stall_mission(
            seed,
            StopRule::Core,
            Faults::Loss {
                drones: 4,
                loss: 0.1,
            },
        );
        if (s.lost, s.maps_differ, s.capped) != (0, 0, 0) {
            failed.push((seed, s));
            continue;
        }
        (sent, bytes, ended) = (sent + s.sent, bytes + s.bytes, ended + s.ended);
    }
    eprintln!(
        "{n} 4-drone missions at 10% loss: {} left with differing maps; the others {sent} messages, \
         {bytes} bytes, last drone left at tick {ended} in sum",
        failed.len()
    );
    assert!(failed.is_empty(), "{failed:?}");
}

/// Issue 15, the wall time: at 10% loss the last drone of `chaos ten_percent_loss` waited out the 5 s
/// grace in 8 of 10 runs, because its peers left at the first tick the rule held and the snapshot of
/// that tick, the one that would have confirmed their map, was still queued when their session closed.
/// Leaving only once the rule held for a few ticks (the core sends its snapshot at each) ends nearly
/// every mission synced.
#[test]
fn under_loss_drones_confirm_each_other_before_leaving() {
    let n: u64 = env_count("SIM_LOSSY", 200);
    let loss = Faults::Loss {
        drones: 4,
        loss: 0.1,
    };
    let (mut once, mut held, mut ended_once, mut ended_held) = (0, 0, 0, 0);
    for seed in 0..n {
        let o = stall_mission(seed, StopRule::CoreOnce, loss);
        let h = stall_mission(seed, StopRule::Core, loss);
        assert_eq!(
            (h.lost, h.maps_differ, h.capped),
            (0, 0, 0),
            "seed {seed}: {h:?}"
        );
        once += usize::from(o.graced > 0);
        held += usize::from(h.graced > 0);
        (ended_once, ended_held) = (ended_once + o.ended, ended_held + h.ended);
    }
    eprintln!(
        "{n} 4-drone missions at 10% loss: some drone left by the grace in {once} leaving at the \
         first tick the rule held (last drone left at tick {ended_once} in sum), in {held} once it \
         held 3 ticks in a row (tick {ended_held})"
    );
    assert!(
        once > n as usize / 4,
        "the old node rule waits the grace often: {once} of {n}"
    );
    assert!(
        held * 10 <= once,
        "{held} of {n} missions still waited the grace (old rule {once})"
    );
}

/// Issue 15, `--netns` at 30% loss (seed 8): the start barrier ran out with links not up, and a drone
/// left by the grace 5.2 s into the mission without the last 12 landings of a peer it had not heard
/// since the barrier, which was still flying. Silence before a drone's first tick,
/// or from a drone the mission expects and that was never heard, is no departure: such a peer holds a
/// done drone until it is synced, or until the node's cap (when the link never comes up, its map still
/// arrives through the others' snapshots). With the rule before the fix, 98 of these 200 schedules of
/// each kind ended with differing maps (heard at the barrier: every drone that left early left by the
/// grace; never heard: by "synced", the unheard drone not being a peer at all).
#[test]
fn a_peer_not_heard_since_the_barrier_holds_a_done_drone_back() {
    let n: u64 = env_count("SIM_UNHEARD", 200);
    for at_barrier in [true, false] {
        let (mut failed, mut capped, mut graced) = (Vec::new(), 0, 0);
        for seed in 0..n {
            let s = stall_mission(seed, StopRule::Core, Faults::Unheard { at_barrier });
            capped += usize::from(s.capped > 0);
            graced += usize::from(s.graced > 0);
            if (s.lost, s.maps_differ) != (0, 0) {
                failed.push((seed, s));
            }
        }
        eprintln!(
            "{n} missions with a drone unconnected after the barrier (heard there: {at_barrier}): {} \
             left with differing maps, {capped} with a drone on the cap, {graced} with one by the grace",
            failed.len()
        );
        assert!(failed.is_empty(), "at_barrier {at_barrier}: {failed:?}");
    }
}

/// Issue 16, 256 drones at 2000 ms ticks: messages ran 23-59 s behind on 2 shared cores, and every
/// drone left by the node's cap (done for 60 s) while its map still differed from peers it heard. A
/// peer whose messages keep arriving, however late, is no silent one: the cap must wait for it. With
/// the cap blind to that, drones leave without the late drone's last cells; with the cap waiting while
/// [`DroneCore::hears_unconfirmed`], none is lost and every drone leaves with the same map.
#[test]
fn a_peer_heard_late_past_the_cap_holds_a_done_drone_back() {
    let n: u64 = env_count("SIM_BACKLOG", 100);
    // By the time the drones are done (20-40 ticks in), the late one's messages run 80-160 ticks
    // behind: past the grace (50 ticks) and the cap (100 ticks) of `stall_mission`.
    let late = Faults::Backlog { slowdown: 4 };
    let (mut blind, mut failed, mut capped) = (0, Vec::new(), 0);
    for seed in 0..n {
        let b = stall_mission(seed, StopRule::CoreBlindCap, late);
        blind += usize::from(b.lost > 0 || b.maps_differ > 0);
        let s = stall_mission(seed, StopRule::Core, late);
        capped += s.capped;
        if (s.lost, s.maps_differ) != (0, 0) {
            failed.push((seed, s));
        }
    }
    eprintln!(
        "{n} missions with one drone heard later and later: the blind cap left with cells lost or \
         maps differing in {blind}, the waiting cap in {} ({capped} drones left by the cap)",
        failed.len()
    );
    assert!(blind > 0, "the blind cap loses cells here");
    assert!(failed.is_empty(), "{failed:?}");
}

/// Issue 16, the flat mesh at 128 drones: it stayed partial (each drone heard 12 to 124 of its 127
/// peers directly), and until session 9 the maps converged through done drones' snapshots, each
/// holding every drone's counters. Done drones send summaries now (`drone/summary.rs`): a drone's
/// counters must still travel, hop by hop, to drones that never hear it. Every drone waits for the
/// drones the mission expects, so none is ever synced and each leaves by the cap, which waits while a
/// linked peer has not confirmed its map; none may leave with a cell or a counter missing.
#[test]
fn a_partial_mesh_converges_through_summaries() {
    let n: u64 = env_count("SIM_PARTIAL", 60);
    let (mut failed, mut capped, mut bytes, mut ended) = (Vec::new(), 0, 0, 0);
    for seed in 0..n {
        let mesh = Faults::Partial {
            drones: 12,
            link: 0.3,
        };
        let s = stall_mission(seed, StopRule::Core, mesh);
        (capped, bytes, ended) = (capped + s.capped, bytes + s.bytes, ended + s.ended);
        if (s.lost, s.maps_differ) != (0, 0) {
            failed.push((seed, s));
        }
    }
    eprintln!(
        "{n} 12-drone missions on partial meshes (30% of the pairs linked): {} left with differing \
         maps, {capped} drones left by the cap, {bytes} bytes, last drone left at tick {ended} in sum",
        failed.len()
    );
    assert!(failed.is_empty(), "{failed:?}");
}

/// What the stopping rule costs on a fault-free 4-drone mission: messages, bytes and the tick the last
/// drone left, summed over 100 seeds (printed; `--nocapture`).
#[test]
fn a_fault_free_mission_ends_synced_and_its_cost_is_printed() {
    let (mut sent, mut bytes, mut ended, mut snapshots) = (0, 0, 0, 0);
    for seed in 0..100 {
        let s = stall_mission(
            seed,
            StopRule::Core,
            Faults::Loss {
                drones: 4,
                loss: 0.0,
            },
        );
        assert_eq!(
            (s.lost, s.maps_differ, s.capped),
            (0, 0, 0),
            "seed {seed}: {s:?}"
        );
        (sent, bytes, ended) = (sent + s.sent, bytes + s.bytes, ended + s.ended);
        snapshots += s.snapshots;
    }
    eprintln!(
        "100 fault-free 4-drone missions: {sent} messages, {bytes} bytes, {snapshots} snapshots sent, \
         last drone left at tick {ended} in sum"
    );
}

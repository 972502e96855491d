//! The simulated radio: the same `DroneCore`s as the rest of the simulation, over a moving,
//! range-limited topology. A link between two drones is up only while they are within `R` cells of
//! each other (Euclidean, from the positions their cores hold now); a message reaches a drone only over a
//! link that is up when it is sent and when it lands, with loss, duplicates and delay on top. Nothing is
//! relayed by the network (zenoh 1.9+ peers do not route): what crosses several hops does so in the CRDT
//! itself, in the digests (the whole searched set) and the done drones' snapshots (every drone's visit
//! counters), which each drone rebroadcasts from its merged map.
//!
//! Liveliness follows the links as zenoh reports it between peers: a token is seen while the link is up,
//! goes a lease after the link was cut (at once when the process dies), and comes back with the link.
//!
//! Invariants checked on every radio schedule, besides the simulation's own (no searched cell lost, maps
//! only grow, no honest input dropped as implausible or rate-limited, the mission ends, identical final
//! maps counters included, one live holder per target once the links are back):
//! - a claim counts at a drone only while that drone heard its holder within the lease: a claim relayed
//!   by someone else's snapshot, or one by a drone out of everyone's range, lapses;
//! - a drone out of everyone's range keeps searching alone (its rounds go on), and once the links are all
//!   back every drone holds every cell any drone held then, within the repair bound.
//!
//! `SIM_RADIO_SCHEDULES=<n>` changes how many radio schedules CI runs (2000); the `#[ignore]`d
//! `twenty_thousand_radio_schedules` runs 20,000 (`cargo test --release -p coordinator-free --test sim
//! twenty_thousand -- --ignored --nocapture`). `SIM_RADIO_SEED=<seed>` replays one (`radio_replay`).

use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap};
use std::sync::Arc;

use coordinator_free::drone::{DroneConfig, DroneCore};
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::radio::in_range;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use swarm_proto::{Body, Envelope};

use super::{DIGEST_EVERY, LEASE_MS, MISSION, Plan, TICK_MS, cells_of, grid, searched};

/// Which links are up.
#[derive(Clone, Copy, Debug)]
pub enum Topology {
    /// Within `range` cells of each other, until tick `until`; every link is up from then on.
    Range { range: f64, until: u64 },
    /// Drone `i` hears only `i - 1` and `i + 1`, for the whole mission: everything crosses hops.
    Chain,
    /// Every link is up but `drone`'s, which are all down from tick `from` to tick `to`.
    Isolated { drone: usize, from: u64, to: u64 },
}

impl Topology {
    /// Whether drones `a` and `b`, at `pa` and `pb`, hear each other at tick `t`.
    fn up(&self, t: u64, (a, pa): (usize, Cell), (b, pb): (usize, Cell)) -> bool {
        match *self {
            Topology::Range { range, until } => t >= until || in_range(pa, pb, range),
            Topology::Chain => a.abs_diff(b) == 1,
            Topology::Isolated { drone, from, to } => {
                !((a == drone || b == drone) && (from..to).contains(&t))
            }
        }
    }

    /// The tick from which every link is up for good, if there is one.
    fn whole_from(&self) -> Option<u64> {
        match *self {
            Topology::Range { until, .. } => Some(until),
            Topology::Chain => None,
            Topology::Isolated { to, .. } => Some(to),
        }
    }
}

/// One radio schedule, all drawn from its seed.
#[derive(Clone, Debug)]
pub struct RadioPlan {
    width: usize,
    height: usize,
    drones: usize,
    topology: Topology,
    /// Loss, duplicates and delay stop at this tick.
    faults_until: u64,
    loss: f64,
    dup: f64,
    max_delay_ms: u64,
    /// (drone, tick): the process dies.
    kill: Option<(usize, u64)>,
}

impl RadioPlan {
    /// A schedule: 2 to 6 drones on an 8x8 to 14x14 map, a range of 1.5 to 6 cells that holds for up
    /// to 150 ticks, loss up to 40% (heavy loss is normal near the edge of range), and maybe a death.
    pub fn draw(rng: &mut Xoshiro256PlusPlus) -> RadioPlan {
        let drones = rng.random_range(2..=6usize);
        let until = rng.random_range(20..150u64);
        let range = [1.5, 2.5, 4.0, 6.0][rng.random_range(0..4)];
        let kill = (drones > 2 && rng.random_bool(0.3))
            .then(|| (rng.random_range(0..drones), rng.random_range(0..until)));
        RadioPlan {
            width: rng.random_range(8..=14),
            height: rng.random_range(8..=14),
            drones,
            topology: Topology::Range { range, until },
            faults_until: until,
            loss: [0.0, 0.1, 0.2, 0.3, 0.4][rng.random_range(0..5)],
            dup: [0.0, 0.1][rng.random_range(0..2)],
            max_delay_ms: [0, 50, 150][rng.random_range(0..3)],
            kill,
        }
    }

    /// A fault-free schedule on a `width` x `height` map over `topology`.
    pub fn perfect(width: usize, height: usize, drones: usize, topology: Topology) -> RadioPlan {
        RadioPlan {
            width,
            height,
            drones,
            topology,
            faults_until: 0,
            loss: 0.0,
            dup: 0.0,
            max_delay_ms: 0,
            kill: None,
        }
    }
}

/// What one radio schedule did.
#[derive(Clone, Debug, Default)]
pub struct RadioStats {
    /// Links raised or cut during the mission.
    pub link_changes: u64,
    /// Messages handled, and lost (dropped by loss or by a link that went down in flight).
    pub messages: u64,
    pub lost: u64,
    /// Moves made by a searching drone that had no link up.
    pub isolated_moves: u64,
    /// Drone-ticks at which a drone held a claim register of a peer it no longer heard, which did not count.
    pub lapsed_claims: u64,
    /// Ticks after the links were all back until every drone held every cell any held then.
    pub repair_ticks: u64,
    /// Cells of `watch` (see [`fly`]) that were in every survivor's map at the end.
    pub watched_cells: usize,
    /// The tick the mission ended.
    pub ended: u64,
    /// Every survivor's searched set at the end.
    pub maps: Vec<BTreeSet<u32>>,
}

/// A message in flight: (due ms, random order key, from, to, bytes).
type Air = BinaryHeap<Reverse<(u64, u64, usize, usize, Vec<u8>)>>;

/// One radio mission under way.
struct Radio {
    plan: RadioPlan,
    cores: Vec<DroneCore>,
    alive: Vec<bool>,
    /// Cells each drone published in a searched delta, and cells delivered to it in any message.
    published: Vec<BTreeSet<u32>>,
    delivered: Vec<BTreeSet<u32>>,
    searched_before: Vec<u32>,
    /// links[a][b]: whether a and b hear each other now.
    links: Vec<Vec<bool>>,
    /// seen[j][i]: the incarnation of i whose token j holds; cut_since[j][i]: since when their link is down.
    seen: Vec<Vec<Option<u64>>>,
    cut_since: Vec<Vec<Option<u64>>>,
    /// contact[j][i]: when (ms) j last heard i directly (a message handled, or its token appearing).
    contact: Vec<Vec<Option<u64>>>,
    air: Air,
    rng: Xoshiro256PlusPlus,
    stats: RadioStats,
}

impl Radio {
    fn new(seed: u64, plan: RadioPlan) -> Result<Radio, String> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let shape = Plan::fault_free(plan.width, plan.height, plan.drones);
        let g: Arc<Grid> = grid(&shape, &mut rng);
        let policy = Arc::new(swarm_assets::policy().map_err(|e| e.to_string())?.0);
        let spawn = Cell::new(
            rng.random_range(0..plan.width as i32),
            rng.random_range(0..plan.height as i32),
        );
        let n = plan.drones;
        let cores = (0..n)
            .map(|id| {
                let cfg = DroneConfig {
                    id: id as u16,
                    incarnation: 1000 + id as u64,
                    mission: MISSION,
                    spawn,
                    target_found: 0.8,
                    cap_rounds: g.len() as u32,
                    lease_ms: LEASE_MS,
                    digest_every: DIGEST_EVERY,
                    battery: None,
                    agents: n,
                };
                DroneCore::new(cfg, Arc::clone(&g), Arc::clone(&policy))
            })
            .collect();
        Ok(Radio {
            plan,
            cores,
            alive: vec![true; n],
            published: vec![BTreeSet::new(); n],
            delivered: vec![BTreeSet::new(); n],
            searched_before: vec![0; n],
            links: vec![vec![false; n]; n],
            seen: vec![vec![None; n]; n],
            cut_since: vec![vec![None; n]; n],
            contact: vec![vec![None; n]; n],
            air: BinaryHeap::new(),
            rng,
            stats: RadioStats::default(),
        })
    }

    fn n(&self) -> usize {
        self.plan.drones
    }

    fn live(&self) -> Vec<usize> {
        (0..self.n()).filter(|&d| self.alive[d]).collect()
    }

    /// The process dies: every peer holding its token sees it go at once.
    fn kill(&mut self, t: u64) {
        let Some((d, _)) = self.plan.kill.filter(|&(_, k)| k == t) else {
            return;
        };
        self.alive[d] = false;
        let inc = self.cores[d].config().incarnation;
        for j in (0..self.n()).filter(|&j| j != d) {
            if self.seen[j][d].take() == Some(inc) {
                self.cores[j].peer_gone(d as u16, inc);
            }
        }
    }

    /// Raises and cuts links from where the drones are now (a dead drone's radio is off).
    fn move_links(&mut self, t: u64) {
        let pos: Vec<Cell> = self.cores.iter().map(DroneCore::pos).collect();
        for a in 0..self.n() {
            for b in a + 1..self.n() {
                let up = self.alive[a]
                    && self.alive[b]
                    && self.plan.topology.up(t, (a, pos[a]), (b, pos[b]));
                if up != self.links[a][b] {
                    self.stats.link_changes += u64::from(t > 0);
                    self.links[a][b] = up;
                    self.links[b][a] = up;
                }
            }
        }
    }

    /// Tokens over the links: seen while the link is up, gone a lease after it was cut.
    fn liveliness(&mut self, t: u64) {
        let now = t * TICK_MS;
        for j in self.live() {
            for i in self.live().into_iter().filter(|&i| i != j) {
                let inc = self.cores[i].config().incarnation;
                if self.links[j][i] {
                    self.cut_since[j][i] = None;
                    if self.seen[j][i] != Some(inc) {
                        let _ = self.cores[j].peer_alive(i as u16, inc, now);
                        self.seen[j][i] = Some(inc);
                        self.contact[j][i] = Some(now);
                    }
                    continue;
                }
                let since = *self.cut_since[j][i].get_or_insert(t);
                if (t - since) * TICK_MS >= LEASE_MS && self.seen[j][i].take() == Some(inc) {
                    self.cores[j].peer_gone(i as u16, inc);
                }
            }
        }
    }

    /// Hands over every message due, if its link is still up when it lands.
    fn deliver(&mut self, t: u64) {
        let now = t * TICK_MS;
        while self.air.peek().is_some_and(|Reverse(m)| m.0 <= now) {
            let Some(Reverse((_, _, from, to, bytes))) = self.air.pop() else {
                break;
            };
            if !self.alive[to] {
                continue;
            }
            if !self.links[from][to] {
                self.stats.lost += 1;
                continue;
            }
            self.stats.messages += 1;
            if self.cores[to].handle_bytes(&bytes, now).is_ok()
                && let Ok(env) = Envelope::decode(&bytes, MISSION)
            {
                self.delivered[to].extend(cells_of(&env));
                self.contact[to][from] = Some(now);
            }
        }
    }

    /// Every live drone ticks, in a random order, and broadcasts over the links that are up.
    fn tick(&mut self, t: u64) {
        let now = t * TICK_MS;
        let mut order = self.live();
        for i in (1..order.len()).rev() {
            order.swap(i, self.rng.random_range(0..=i));
        }
        let faulty = t < self.plan.faults_until;
        for d in order {
            let (round, done) = (self.cores[d].round(), self.cores[d].is_done());
            let tick = self.cores[d].tick(now);
            let alone = (0..self.n()).all(|j| !self.links[d][j]);
            if alone && !done && self.cores[d].round() > round {
                self.stats.isolated_moves += u64::from(tick.action.is_some());
            }
            for env in &tick.out {
                if let Body::Searched(s) = &env.body {
                    self.published[d].extend(s.visits.iter().map(|v| v.cell));
                }
                let bytes = env.encode();
                let heard: Vec<usize> = (0..self.n()).filter(|&to| self.links[d][to]).collect();
                for to in heard {
                    self.send(now, faulty, d, to, &bytes);
                }
            }
        }
    }

    fn send(&mut self, now: u64, faulty: bool, from: usize, to: usize, bytes: &[u8]) {
        let (loss, dup, delay) = if faulty {
            (self.plan.loss, self.plan.dup, self.plan.max_delay_ms)
        } else {
            (0.0, 0.0, 0)
        };
        if self.rng.random_bool(loss) {
            self.stats.lost += 1;
            return;
        }
        let copies = if self.rng.random_bool(dup) { 2 } else { 1 };
        for _ in 0..copies {
            let due = now + self.rng.random_range(0..=delay);
            let key = self.rng.random();
            self.air.push(Reverse((due, key, from, to, bytes.to_vec())));
        }
    }

    /// Maps only grow; honest drones never look implausible or flood one another.
    fn check_growth(&mut self, t: u64) -> Result<(), String> {
        for d in self.live() {
            let n = self.cores[d].map().searched_count();
            if n < self.searched_before[d] {
                return Err(format!("drone {d}'s searched set shrank at tick {t}"));
            }
            self.searched_before[d] = n;
            let dr = self.cores[d].dropped();
            if dr.implausible + dr.rate_limited > 0 {
                return Err(format!(
                    "drone {d} dropped honest input at tick {t}: {} implausible, {} rate_limited",
                    dr.implausible, dr.rate_limited
                ));
            }
        }
        Ok(())
    }

    /// A claim counts at drone `j` only while `j` heard its holder within the lease.
    fn check_lapse(&mut self, t: u64) -> Result<(), String> {
        let now = t * TICK_MS;
        for j in self.live() {
            let c = &self.cores[j];
            for (h, e) in c.claims().entries() {
                let d = h as usize;
                let Some(cell) = e.claimed() else {
                    continue;
                };
                let heard = self.contact[j][d].is_some_and(|at| now - at <= LEASE_MS);
                if heard || d == j {
                    continue;
                }
                if c.claims().winner(cell, |x| c.members().is_live(x, now)) == Some(h) {
                    return Err(format!(
                        "drone {j} honours drone {d}'s claim on cell {cell} at tick {t}, unheard since {:?} ms",
                        self.contact[j][d]
                    ));
                }
                self.stats.lapsed_claims += 1;
            }
        }
        Ok(())
    }

    /// Once every link is back for a lease: one live searching holder per target.
    fn check_targets(&self, t: u64) -> Result<(), String> {
        let Some(whole) = self.plan.topology.whole_from() else {
            return Ok(());
        };
        if t <= whole + LEASE_MS / TICK_MS + 2 {
            return Ok(());
        }
        let mut held = BTreeSet::new();
        for d in self.live() {
            let c = &self.cores[d];
            if let Some(tg) = c.target().filter(|_| !c.is_done())
                && !held.insert((tg.x, tg.y))
            {
                return Err(format!("two live drones hold target {tg:?} at tick {t}"));
            }
        }
        Ok(())
    }

    /// Every survivor holds every cell a survivor published or was handed, and all hold one map.
    fn check_end(&self) -> Result<(), String> {
        let live = self.live();
        let mut required = BTreeSet::new();
        for &d in &live {
            required.extend(self.published[d].iter().copied());
            required.extend(self.delivered[d].iter().copied());
        }
        let first = self.cores[live[0]].map();
        for &d in &live {
            if let Some(c) = required.difference(&searched(&self.cores[d])).next() {
                return Err(format!("survivor {d} lost searched cell {c}"));
            }
            if self.cores[d].map() != first {
                return Err(format!(
                    "survivors {} and {d} ended with different maps",
                    live[0]
                ));
            }
        }
        Ok(())
    }
}

/// Flies one radio mission; `watch` names a drone whose published cells are counted in every survivor's
/// final map (`RadioStats::watched_cells`). `Err` says which invariant broke.
pub fn fly(seed: u64, plan: RadioPlan, watch: Option<usize>) -> Result<RadioStats, String> {
    let mut r = Radio::new(seed, plan)?;
    let cap = r.cores[0].config().cap_rounds as u64;
    let whole = r.plan.topology.whole_from();
    let settle_from = whole.unwrap_or(0).max(r.plan.faults_until);
    let max_ticks = settle_from + 4 * cap + 200;
    let repair_bound = 2 * DIGEST_EVERY as u64 + 3;
    let mut whole_union: Option<BTreeSet<u32>> = None;
    let mut all_done_at: Option<u64> = None;
    let mut t = 0u64;
    loop {
        r.kill(t);
        r.move_links(t);
        r.liveliness(t);
        r.deliver(t);
        r.tick(t);
        r.check_growth(t)?;
        r.check_lapse(t)?;
        r.check_targets(t)?;
        let live = r.live();
        if whole == Some(t) {
            whole_union = Some(live.iter().flat_map(|&d| searched(&r.cores[d])).collect());
        }
        if let Some(u) = whole_union.take() {
            if live.iter().all(|&d| searched(&r.cores[d]).is_superset(&u)) {
                r.stats.repair_ticks = t - whole.unwrap_or(t);
            } else if t > whole.unwrap_or(t) + repair_bound {
                return Err(format!(
                    "maps not repaired {repair_bound} ticks after the links came back"
                ));
            } else {
                whole_union = Some(u);
            }
        }
        if live.iter().all(|&d| r.cores[d].is_done()) && t >= settle_from {
            let at = *all_done_at.get_or_insert(t);
            if t >= at + 2 * DIGEST_EVERY as u64 + 2 && whole_union.is_none() {
                break;
            }
        } else {
            all_done_at = None;
        }
        if t >= max_ticks {
            return Err(format!("mission did not end within {max_ticks} ticks"));
        }
        t += 1;
    }
    r.check_end()?;
    r.stats.ended = t;
    r.stats.maps = r.live().iter().map(|&d| searched(&r.cores[d])).collect();
    if let Some(w) = watch {
        r.stats.watched_cells = r.published[w]
            .iter()
            .filter(|c| r.stats.maps.iter().all(|m| m.contains(c)))
            .count();
    }
    Ok(r.stats)
}

fn check(seed: u64) -> Result<RadioStats, String> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x7ad10);
    let plan = RadioPlan::draw(&mut rng);
    std::panic::catch_unwind(|| fly(seed, plan, None)).unwrap_or_else(|e| {
        Err(format!(
            "panicked: {}",
            e.downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        ))
    })
}

/// Runs `n` radio schedules from seed `base`; fails on any broken invariant, or if the schedules never
/// once cut a drone off from everyone or let a claim lapse (then they tested nothing of the radio).
fn schedules(base: u64, n: u64) {
    let started = std::time::Instant::now();
    let (mut failures, mut totals) = (Vec::new(), RadioStats::default());
    for seed in base..base + n {
        match check(seed) {
            Ok(s) => {
                totals.link_changes += s.link_changes;
                totals.messages += s.messages;
                totals.lost += s.lost;
                totals.isolated_moves += s.isolated_moves;
                totals.lapsed_claims += s.lapsed_claims;
                totals.repair_ticks = totals.repair_ticks.max(s.repair_ticks);
            }
            Err(e) => {
                eprintln!(
                    "radio schedule failed: seed {seed}: {e}\n  replay: SIM_RADIO_SEED={seed} cargo test --release -p coordinator-free --test sim radio_replay -- --nocapture"
                );
                failures.push(seed);
            }
        }
    }
    eprintln!(
        "{n} radio schedules in {:.1} s: {} link changes, {} messages delivered, {} lost, {} moves by drones out of everyone's range, {} lapsed claims seen, longest repair {} ticks, {} failed",
        started.elapsed().as_secs_f64(),
        totals.link_changes,
        totals.messages,
        totals.lost,
        totals.isolated_moves,
        totals.lapsed_claims,
        totals.repair_ticks,
        failures.len()
    );
    assert!(failures.is_empty(), "failing radio seeds: {failures:?}");
    assert!(
        totals.isolated_moves > 0 && totals.lapsed_claims > 0,
        "{totals:?}"
    );
}

#[test]
fn thousands_of_radio_schedules_keep_every_invariant() {
    let n = std::env::var("SIM_RADIO_SCHEDULES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    schedules(0, n);
}

#[test]
#[ignore = "the longer run: 20,000 radio schedules, minutes on one core"]
fn twenty_thousand_radio_schedules() {
    schedules(0, 20_000);
}

#[test]
fn radio_replay() {
    let Some(seed) = std::env::var("SIM_RADIO_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
    else {
        return;
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x7ad10);
    eprintln!("seed {seed}: {:?}", RadioPlan::draw(&mut rng));
    let (a, b) = (check(seed), check(seed));
    eprintln!("{a:?}");
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "a replay is exact");
    assert!(a.is_ok(), "{a:?}");
}

/// Multi-hop in the CRDT: on a chain 0 - 1 - 2 - 3 where only neighbours ever hear each other, every
/// cell drone 0 searched reaches drone 3 through the others' digests and snapshots, and all four end
/// with one map, counters included (`check_end`).
#[test]
fn the_crdt_carries_the_map_across_hops_of_a_chain() {
    for seed in 0..20 {
        let plan = RadioPlan::perfect(12, 12, 4, Topology::Chain);
        let s = fly(seed, plan, Some(0)).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert!(
            s.watched_cells > 1,
            "seed {seed}: drone 0 searched nothing? {s:?}"
        );
        assert_eq!(s.maps.len(), 4);
        assert_eq!(s.link_changes, 0, "a chain's links never change");
    }
}

/// A drone cut off from everyone for 40 ticks keeps searching alone, and once back every drone holds
/// what it searched meanwhile (the repair bound is checked in `fly`).
#[test]
fn a_drone_out_of_everyones_range_searches_alone_and_merges_when_back() {
    let (mut alone, mut lapsed, mut cut_with_a_claim) = (0, 0, 0);
    for seed in 0..20 {
        let topology = Topology::Isolated {
            drone: 2,
            from: 5,
            to: 45,
        };
        let plan = RadioPlan::perfect(14, 14, 4, topology);
        let s = fly(seed, plan, Some(2)).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        alone += s.isolated_moves;
        lapsed += s.lapsed_claims;
        // A drone cut off while it holds no claim (its target just reached) leaves nothing to lapse.
        cut_with_a_claim += u64::from(s.lapsed_claims > 0);
        assert!(s.repair_ticks <= 2 * DIGEST_EVERY as u64 + 3, "{s:?}");
    }
    assert!(
        alone >= 20 * 10,
        "the cut-off drone made only {alone} moves alone in 20 missions"
    );
    // `check_lapse` fails a mission in which a peer honours the unheard claim; this makes sure the
    // missions put it to the test.
    assert!(
        cut_with_a_claim >= 15,
        "a claim lapsed in only {cut_with_a_claim} of 20 missions ({lapsed} lapsed registers)"
    );
}

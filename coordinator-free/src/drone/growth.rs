//! How much a message may grow the map: no more than its sender (or the drone whose counters it relays)
//! could have flown in the rounds the mission has played, one landing a round.
//!
//! The receiver's mission clock counts rounds by its own ticks: the ticks it played, or the time since
//! its first tick divided by the shortest gap between two of its ticks (which is never longer than the
//! tick, so a hang or a late tick only makes the clock run ahead, never behind). Rounds are counted per
//! drone from its own start, so the drones that start together agree within the start barrier's skew.
//! The slack, [`SLACK_ROUNDS`] plus one round in [`SLACK_SHARE`], covers that skew, peers that started
//! a tick or two earlier, and ticks the receiver's scheduler delayed.
//!
//! Until a drone has heard one flying (not done: a done drone's round stopped) peer and ticked once
//! more, it bounds nothing by the clock and lets every accepted message show how many rounds were
//! played (the sender's round, every landing count it carries). If that is within the slack of its
//! own ticks, it flew from the mission's start and its own clock bounds everything from then on.
//! Otherwise it joined late or restarted (which its shell can also say, [`DroneCore::joined_under_way`]):
//! it cannot tell the mission's age from what its peers say
//! (a restarted or partitioned peer honestly shows fewer rounds than the mission played, a liar more),
//! so it never bounds growth by the clock; its peers' paths, ids, sizes and rates are still checked.
//!
//! Bounded by the clock `R` (with the slack): every round a message carries; each drone's landings
//! (the sum of its counters, after the merge) at most `R`; the searched set at most `agents x R + 1`
//! (the spawn). Each landing of a sender's own delta (and its reached cell and state) must also lie
//! within its moves from the newest position it reported (see `path`).

use std::collections::BTreeSet;

use swarm_proto::{Body, DroneCounts, DroneId, Header, Mode, Visit};

use super::{DroneCore, DropReason};
use crate::grid::Cell;

/// Rounds of slack on the mission clock (start skew, a peer that ticked first, scheduler delays).
pub const SLACK_ROUNDS: u64 = 5;

/// One more round of slack for every this many rounds elapsed (ticks delayed on a busy machine).
pub const SLACK_SHARE: u64 = 8;

/// The receiver's count of the rounds the mission can have played.
#[derive(Clone, Debug, Default)]
pub(super) struct MissionClock {
    ticks: u64,
    first_tick: Option<u64>,
    last_tick: Option<u64>,
    /// The shortest gap (ms) between two consecutive ticks no further apart than the lease.
    tick_ms: Option<u64>,
    /// Rounds credited from what peers showed while learning the mission's age.
    offset: u64,
    /// Not (yet) known to have flown from the mission's start: nothing is bounded by the clock.
    learning: bool,
    /// A flying peer was heard while learning.
    heard: bool,
    /// Joined a mission under way: it never bounds growth by its clock.
    late: bool,
}

impl MissionClock {
    /// A clock that has yet to learn the mission's age.
    pub(super) fn new() -> Self {
        MissionClock {
            learning: true,
            ..MissionClock::default()
        }
    }

    /// One tick of this drone at `now`; `rejoined` when it had been presumed dead.
    pub(super) fn on_tick(&mut self, now: u64, lease_ms: u64, rejoined: bool) {
        if let Some(gap) = self.last_tick.map(|t| now.saturating_sub(t))
            && gap > 0
            && gap <= lease_ms
        {
            self.tick_ms = Some(self.tick_ms.map_or(gap, |t| t.min(gap)));
        }
        self.first_tick.get_or_insert(now);
        self.last_tick = Some(now);
        self.ticks += 1;
        if rejoined && self.tick_ms.is_none() {
            // Hung before it could time its ticks: its tick count fell behind the mission.
            self.learning = true;
            self.heard = false;
        } else if self.learning && self.heard && self.offset <= SLACK_ROUNDS {
            // It has flown since (about) the mission's start: its own clock is the mission's.
            self.learning = false;
        }
    }

    /// Rounds elapsed by this drone's own clock.
    fn elapsed(&self, now: u64) -> u64 {
        let by_time = match (self.first_tick, self.tick_ms) {
            (Some(f), Some(t)) => now.saturating_sub(f) / t + 1,
            _ => 0,
        };
        self.ticks.max(by_time)
    }

    /// The most rounds any drone can have played at `now`, slack included; `None` while learning.
    pub(super) fn bound(&self, now: u64) -> Option<u64> {
        if self.learning || self.late {
            return None;
        }
        let r = self.elapsed(now) + self.offset;
        Some(r + SLACK_ROUNDS + r / SLACK_SHARE)
    }

    /// This drone joined a mission under way.
    pub(super) fn joined_late(&mut self) {
        self.late = true;
    }

    /// While learning, an accepted message showed `rounds` played (and came from a flying peer if
    /// `flying`): the clock moves forward to it.
    pub(super) fn learn(&mut self, rounds: u64, flying: bool, now: u64) {
        if self.learning {
            self.offset = self.offset.max(rounds.saturating_sub(self.elapsed(now)));
            self.heard |= flying;
        }
    }
}

/// How much `visits` grow `drone`'s landings (a cell named twice counts twice: stricter, never laxer).
fn grown(core: &DroneCore, drone: DroneId, visits: &[Visit]) -> u64 {
    visits
        .iter()
        .map(|v| {
            u64::from(
                v.count
                    .saturating_sub(core.map.count(drone, v.cell as usize)),
            )
        })
        .sum()
}

/// A drone's landings once `visits` are merged into its counters.
fn landings_after(core: &DroneCore, drone: DroneId, visits: &[Visit]) -> u64 {
    core.map.landings_of(drone) + grown(core, drone, visits)
}

/// The cells `counts` name with a landing, which merging marks searched (repeats included).
fn counted_cells(counts: &[DroneCounts]) -> impl Iterator<Item = u32> + '_ {
    counts
        .iter()
        .flat_map(|d| d.visits.iter())
        .filter(|v| v.count > 0)
        .map(|v| v.cell)
}

/// Every drone's landings once a snapshot's `counts` are merged (entries naming one drone summed).
fn snapshot_landings(core: &DroneCore, counts: &[DroneCounts]) -> impl Iterator<Item = u64> {
    counts.iter().enumerate().filter_map(move |(i, d)| {
        // Once per drone, at its first entry.
        if counts[..i].iter().any(|e| e.drone == d.drone) {
            return None;
        }
        let more: u64 = counts
            .iter()
            .filter(|e| e.drone == d.drone)
            .map(|e| grown(core, d.drone, &e.visits))
            .sum();
        Some(core.map.landings_of(d.drone) + more)
    })
}

impl DroneCore {
    /// The most rounds any drone of the mission can have played at `now`, slack included, by this
    /// drone's clock; `None` while it is still learning the mission's age (see `growth`).
    pub fn growth_bound(&self, now: u64) -> Option<u64> {
        self.clock.bound(now)
    }

    /// Tells the drone it joined a mission already under way (a late joiner or a restart: the shell's
    /// start barrier found peers flying). It cannot know the mission's age, so it never bounds growth
    /// by its clock; without this call it still finds out when the first flying peers it hears show more
    /// rounds than the slack, but not when those peers restarted or joined late themselves.
    pub fn joined_under_way(&mut self) {
        self.clock.joined_late();
    }

    fn cell_at(&self, i: u32) -> Cell {
        self.grid.cell(i as usize)
    }

    /// The searched count once the bitset `bits` and the cells of `counts` (which mark theirs searched
    /// too) are merged.
    fn searched_after(&self, bits: &[u8], counts: &[DroneCounts]) -> u64 {
        let set = |i: usize| bits.get(i / 8).is_some_and(|b| b & (1 << (i % 8)) != 0);
        let new = (0..self.map.len())
            .filter(|&i| set(i) && !self.map.is_searched(i))
            .count();
        let extra: BTreeSet<usize> = counted_cells(counts)
            .map(|c| c as usize)
            .filter(|&i| !set(i) && !self.map.is_searched(i))
            .collect();
        u64::from(self.map.searched_count()) + new as u64 + extra.len() as u64
    }

    /// The searched count once the cells `cells` and those of `counts` are merged (a summary's).
    fn searched_after_cells(&self, cells: &[u32], counts: &[DroneCounts]) -> u64 {
        let new: BTreeSet<u32> = cells
            .iter()
            .copied()
            .chain(counted_cells(counts))
            .filter(|&i| !self.map.is_searched(i as usize))
            .collect();
        u64::from(self.map.searched_count()) + new.len() as u64
    }

    /// Checks a validated message against what its sender, and every drone whose counters it relays,
    /// could have flown by `now`. Changes nothing.
    pub(super) fn check_growth(&self, h: &Header, body: &Body, now: u64) -> Result<(), DropReason> {
        let bound = self.clock.bound(now);
        let within = |x: u64| bound.is_none_or(|b| x <= b);
        let agents = self.cfg.agents as u64;
        let set_within = |x: u64| bound.is_none_or(|b| x <= agents.saturating_mul(b) + 1);
        let reach =
            |round: u32, cell: Cell| self.paths.reachable(h.sender, h.incarnation, round, cell);
        let ok = match body {
            Body::State(s) => {
                let same = self.paths.is_newest_round(h.sender, h.incarnation, s.round);
                within(u64::from(s.round))
                    && (same || reach(s.round, Cell::new(i32::from(s.x), i32::from(s.y))))
            }
            Body::Searched(s) => {
                // The landing of the move made in round r is the position after r + 1 rounds.
                let after = s.round.saturating_add(1);
                let new = s
                    .visits
                    .iter()
                    .filter(|v| !self.map.is_searched(v.cell as usize))
                    .count() as u64;
                within(u64::from(after))
                    && s.visits.iter().all(|v| reach(after, self.cell_at(v.cell)))
                    && within(landings_after(self, h.sender, &s.visits))
                    && set_within(u64::from(self.map.searched_count()) + new)
            }
            Body::Reached(c) => {
                let after = c.round.saturating_add(1);
                within(u64::from(after))
                    && reach(after, self.cell_at(c.cell))
                    && set_within(
                        u64::from(self.map.searched_count())
                            + u64::from(!self.map.is_searched(c.cell as usize)),
                    )
            }
            Body::Claim(_) | Body::Release(_) | Body::MapUpdate(_) => true,
            Body::Digest(d) => {
                within(u64::from(d.round)) && set_within(self.searched_after(&d.bits, &[]))
            }
            Body::Snapshot(s) => {
                within(u64::from(s.round))
                    && set_within(self.searched_after(&s.bits, &s.counts))
                    && snapshot_landings(self, &s.counts).all(within)
            }
            Body::Summary(s) => {
                within(u64::from(s.round))
                    && set_within(self.searched_after_cells(&s.unlanded, &s.counts))
                    && snapshot_landings(self, &s.counts).all(within)
            }
        };
        if ok {
            Ok(())
        } else {
            Err(DropReason::Implausible)
        }
    }

    /// What an accepted message tells about its sender's path and the mission's age; `body` is what
    /// was merged.
    pub(super) fn note_growth(&mut self, h: &Header, body: &GrowthNote, now: u64) {
        let (id, inc) = (h.sender, h.incarnation);
        if let Some((round, cell)) = body.position {
            self.paths.note(id, inc, round, cell);
        }
        // Rounds the message shows: its own, and the landings of every drone it names, after the merge;
        // the searched set, shared by the mission's drones.
        let landings = body
            .drones
            .iter()
            .map(|&d| self.map.landings_of(d))
            .max()
            .unwrap_or(0);
        let agents = self.cfg.agents.max(1) as u64;
        let set = u64::from(self.map.searched_count()).saturating_sub(1) / agents;
        let rounds = u64::from(body.round).max(landings).max(set);
        self.clock.learn(rounds, body.flying, now);
    }
}

/// What an accepted message tells the growth bound, taken before the body is merged.
#[derive(Clone, Debug, Default)]
pub(super) struct GrowthNote {
    /// The sender's position after this many rounds.
    position: Option<(u32, Cell)>,
    /// The round the message carries (rounds played, for a state; the round of a move otherwise).
    round: u32,
    /// The drones whose counters the message carries.
    drones: Vec<DroneId>,
    /// Sent by a drone past the start barrier.
    flying: bool,
}

impl GrowthNote {
    /// The note of `body`, from `sender`, on a grid whose cells `cell` names.
    pub(super) fn of(body: &Body, sender: DroneId, cell: impl Fn(u32) -> Cell) -> Self {
        // Only a drone still flying keeps counting rounds: a done drone's round stopped when it did,
        // so a late joiner that heard only done drones has not yet heard the mission's age. Digests and
        // snapshots come from done drones too; deltas, reached notices and claims only from flying ones.
        let flying = true;
        match body {
            Body::State(s) => GrowthNote {
                position: Some((s.round, Cell::new(i32::from(s.x), i32::from(s.y)))),
                round: s.round,
                drones: Vec::new(),
                flying: !matches!(s.mode, Mode::Waiting | Mode::Ready | Mode::Done),
            },
            Body::Searched(s) => GrowthNote {
                position: s
                    .visits
                    .last()
                    .map(|v| (s.round.saturating_add(1), cell(v.cell))),
                round: s.round.saturating_add(1),
                drones: vec![sender],
                flying,
            },
            Body::Reached(c) => GrowthNote {
                position: Some((c.round.saturating_add(1), cell(c.cell))),
                round: c.round.saturating_add(1),
                drones: Vec::new(),
                flying,
            },
            Body::Claim(c) => GrowthNote {
                round: c.round,
                flying,
                ..GrowthNote::default()
            },
            Body::Release(c) => GrowthNote {
                round: c.round,
                ..GrowthNote::default()
            },
            Body::Digest(d) => GrowthNote {
                round: d.round,
                ..GrowthNote::default()
            },
            Body::Snapshot(s) => GrowthNote {
                round: s.round,
                drones: s.counts.iter().map(|d| d.drone).collect(),
                ..GrowthNote::default()
            },
            Body::Summary(s) => GrowthNote {
                round: s.round,
                drones: s.counts.iter().map(|d| d.drone).collect(),
                ..GrowthNote::default()
            },
            // The operator flies nothing.
            Body::MapUpdate(_) => GrowthNote::default(),
        }
    }
}

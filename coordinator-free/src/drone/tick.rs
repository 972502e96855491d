//! One tick: the round of [`crate::round`] played from this drone's merged map, or what a done drone
//! (or one back from a hang) sends instead.

use swarm_proto::{Body, ClaimMsg, Envelope, Mode, Searched, Visit};

use super::DroneCore;
use crate::action::{Action, step};
use crate::battery::Decision;
use crate::claims::{ClaimEntry, ClaimKind};
use crate::grid::Cell;
use crate::plan::{self, ClaimOrder};
use crate::round::{self, Claimant};

/// A done drone answers a change of its map or a differing peer at most once every 1 + N / this many
/// ticks in an N-drone swarm (every tick below 32 drones). Until session 9 each answer was a whole
/// snapshot (every drone's counters) that every peer received; at 128 drones, with messages up to 2 s
/// late, some peer's snapshot nearly always differed, so every done drone sent one at nearly every
/// tick and the routers' backlog kept the confirmation from completing (docs/benchmarks.md, session
/// 8). Answers are summaries now (`summary.rs`), ~4 bytes a drone, and stay spaced: each drone's
/// summary still reaches all N.
pub const ANSWER_SPACING_DRONES: usize = 32;

/// What one tick decided.
#[derive(Clone, Debug, Default)]
pub struct Tick {
    /// The move taken, if any.
    pub action: Option<Action>,
    /// The target this round was guided by, claimed at its start (even if the move reached it).
    pub target: Option<Cell>,
    /// Messages to publish, in order.
    pub out: Vec<Envelope>,
    /// More than a lease passed since the previous tick (the process was hung or cut off), so the peers
    /// presumed it dead: this tick announced it again without moving, and the caller should fetch the
    /// peers' snapshots before the next one.
    pub rejoined: bool,
}

impl DroneCore {
    /// Plays one round: returns the move taken (if any) and the messages to publish.
    pub fn tick(&mut self, now: u64) -> Tick {
        let gap = self.last_tick.map(|t| now.saturating_sub(t));
        self.flying_since.get_or_insert(now);
        self.last_tick = Some(now);
        let deaf = gap.is_some_and(|g| g > self.cfg.lease_ms);
        if deaf {
            // Hung, starved or blocked: it heard nothing meanwhile (see `may_stop`).
            self.awake_since = now;
        }
        let rejoined = deaf && !self.done;
        self.clock.on_tick(now, self.cfg.lease_ms, rejoined);
        if rejoined {
            return self.rejoin();
        }
        self.check_done();
        if !self.done && self.round >= self.cfg.cap_rounds {
            // The cap ends the mission for this drone, short of the target.
            self.done = true;
        }
        if self.done {
            return self.idle(now);
        }
        let mut out = Vec::new();
        self.claim_target(now, &mut out);
        let target = self.target;
        let values = round::map_values_with(self.detection, &self.grid, &self.map, self.cfg.spawn);
        let decision = self.decide(&values, now);
        let action = round::decided_move(&self.grid, self.pos, decision);
        if let Some(a) = action {
            self.make_move(a, &mut out);
        }
        self.round += 1;
        self.check_done();
        out.push(self.state());
        if self.periodic_due(self.round, now) {
            out.push(self.digest());
        }
        Tick {
            action,
            target,
            out,
            rejoined: false,
        }
    }

    /// Hung (or cut off) for longer than the lease: every peer presumed this drone dead and may have
    /// taken its targets. Announce it again (state and digest) and stay this tick; the peers accept it
    /// back, and the caller merges their snapshots before it moves on.
    fn rejoin(&mut self) -> Tick {
        self.rejoins += 1;
        Tick {
            action: None,
            target: None,
            out: vec![self.state(), self.digest()],
            rejoined: true,
        }
    }

    /// The tick of a done drone: it no longer moves, and keeps its peers' maps whole.
    fn idle(&mut self, now: u64) -> Tick {
        let mut out = Vec::new();
        self.done_at.get_or_insert(now);
        if !self.finished {
            // Once, on stopping: give the claim up and send the summary of the map. Peers whose
            // summaries show a gap get what they lack in the answers (`summary.rs`), so the final
            // maps agree.
            self.finished = true;
            if let Some(t) = self.target.take() {
                out.push(self.release(t));
            }
            out.push(self.summary());
        } else {
            // A stopped drone keeps its peers' maps whole through summaries (`summary.rs`): a peer
            // whose summary shows fewer landings of some drone gets that drone's counters in the next
            // one, a peer with a lower layer a whole snapshot. It sends one periodically (a peer cut
            // off when it stopped, or that missed its summary, still hears it), and at once when its
            // map grew since its last one (a counter too), when a peer's digest, snapshot or summary
            // differed from its map, or when a peer came back:
            // that is what lets two done drones confirm they hold the same map (see `may_stop`).
            // And it sends one on every tick at which it may leave: the caller leaves only after
            // a few such ticks, so its peers get the final summary more than once (one copy can be
            // lost, and what is queued when the session closes often is), and can confirm it in turn.
            // In a large swarm those answers are spaced (see `ANSWER_SPACING_DRONES`): what is owed
            // stays owed, and one summary then answers every change and peer since the last.
            self.idle_ticks += 1;
            let periodic = self.periodic_due(self.idle_ticks, now);
            let leaving = self.stop_check(now).is_some();
            let owed = self.answer || Some(self.map_mark()) != self.sent_mark;
            let spacing = 1 + (self.cfg.agents / ANSWER_SPACING_DRONES) as u32;
            let spaced = self.idle_ticks.saturating_sub(self.snapshot_tick) >= spacing;
            if !(periodic || leaving || (owed && spaced)) {
                out.push(self.state());
                return Tick {
                    out,
                    ..Tick::default()
                };
            }
            if self.owe_snapshot {
                out.push(self.snapshot(now));
            } else if self.owe_digest {
                out.push(self.digest());
            }
            out.push(self.summary());
        }
        self.snapshot_tick = self.idle_ticks;
        let carried = self.carried_now();
        self.carry.retain(|d| !carried.contains(d));
        // Counters still owed keep the next summary owed.
        self.answer = !self.carry.is_empty();
        self.owe_snapshot = false;
        self.owe_digest = false;
        self.sent_mark = Some(self.map_mark());
        out.push(self.state());
        Tick {
            action: None,
            target: None,
            out,
            rejoined: false,
        }
    }

    /// Picks this round's target (the round rule's claim order, replayed from the merged map) and
    /// announces a change.
    fn claim_target(&mut self, now: u64, out: &mut Vec<Envelope>) {
        let (map, det) = (&self.map, self.detection);
        // Claims read the prior through the operator's update, as values do (`round::map_values_with`).
        let grid = map.prior(&self.grid);
        // At P = 1 claims read weights alone; below it, what is left of each cell.
        let remaining = if det.is_certain() {
            Vec::new()
        } else {
            round::map_remaining(det, grid, map, self.cfg.spawn)
        };
        let candidates = round::claim_candidates_with(det, grid, |i| map.is_searched(i));
        let (order, mine) = self.claim_order(now);
        let scorer = &self.scorer;
        let view = round::ClaimView {
            detection: det,
            scorer,
            grid,
            remaining: &remaining,
            candidates: &candidates,
        };
        let target = view.target_near(&order, mine);
        if self.update_round.is_some() && self.replanned.is_none() {
            self.replanned = Some((self.round, target));
        }
        if target != self.target {
            if let Some(old) = self.target {
                out.push(self.release(old));
            }
            if let Some(t) = target {
                out.push(self.envelope(Body::Claim(ClaimMsg {
                    round: self.round,
                    cell: self.grid.index(t) as u32,
                })));
            }
            self.target = target;
        }
    }

    /// The live drones this one knows, in id order, itself included, and its own place in that order:
    /// the order in which the round's targets are claimed.
    ///
    /// The simulator's round lets drones claim in id order, each seeing the claims made before it in the
    /// same round. A claim message arrives one tick late, so instead each drone replays that order itself:
    /// for every live drone whose position it knows, it computes the pick that drone makes from the same
    /// merged map (the same deterministic rule, so the same answer wherever maps agree). A drone whose
    /// position is unknown yet is represented by the claim it announced. Under the id order only the
    /// lower ids can change this drone's pick, so the higher ones are left out. Which of these enter the
    /// replay (the near ones) is the round's rule, applied by `round::ClaimView::target_near`.
    fn claim_order(&self, now: u64) -> (Vec<Claimant>, usize) {
        let me = self.cfg.id;
        let all = plan::DEFAULT_RULE.order != ClaimOrder::Ids;
        let mut order: Vec<Claimant> = Vec::new();
        let mut mine = None;
        for (id, peer) in self.members.live(now).filter(|&(id, _)| id != me) {
            if id > me && mine.is_none() {
                mine = Some(order.len());
                order.push(Claimant::At(self.pos));
            }
            if id > me && !all {
                break;
            }
            order.push(match peer.state {
                Some(s) if s.mode == Mode::Done => Claimant::Out,
                Some(s) => Claimant::At(Cell::new(s.x as i32, s.y as i32)),
                None => Claimant::Announced(
                    self.claims.claim_of(id).map(|c| self.grid.cell(c as usize)),
                ),
            });
        }
        let mine = mine.unwrap_or_else(|| {
            order.push(Claimant::At(self.pos));
            order.len() - 1
        });
        (order, mine)
    }

    /// The policy's move from the merged map and the live peers' positions, then the battery's say.
    fn decide(&mut self, values: &[f32], now: u64) -> Decision {
        let others: Vec<Cell> = self
            .members
            .live(now)
            .filter_map(|(_, p)| p.state)
            .map(|s| Cell::new(s.x as i32, s.y as i32))
            .collect();
        let map = &self.map;
        let (proposed, _lookup) = round::propose(
            &self.policy,
            &self.grid,
            values,
            |i| map.is_searched(i),
            self.pos,
            self.target,
            others,
            &mut self.rng,
        );
        let battery = self.cfg.battery.as_ref().zip(self.battery.as_mut());
        round::battery_decision(
            battery,
            &self.grid,
            values,
            self.pos,
            self.cfg.spawn,
            proposed,
        )
    }

    /// Makes move `a`: lands, publishes the visit, accounts the battery, and reports a reached target.
    fn make_move(&mut self, a: Action, out: &mut Vec<Envelope>) {
        let me = self.cfg.id;
        self.pos = step(self.pos, a);
        self.moves += 1;
        let i = self.grid.index(self.pos);
        let count = self.map.land(me, i);
        self.seq += 1;
        out.push(self.envelope(Body::Searched(Searched {
            seq: self.seq,
            round: self.round,
            visits: vec![Visit {
                cell: i as u32,
                count,
            }],
        })));
        if let (Some(cfg), Some(b)) = (self.cfg.battery, self.battery.as_mut())
            && b.after_move(&cfg, self.pos, self.cfg.spawn)
        {
            self.dead = true;
        }
        if self.target == Some(self.pos) {
            self.target = None;
            let reached = ClaimMsg {
                round: self.round,
                cell: i as u32,
            };
            self.claims.apply(
                me,
                ClaimEntry {
                    incarnation: self.cfg.incarnation,
                    round: self.round,
                    kind: ClaimKind::Reached,
                    cell: i as u32,
                },
            );
            out.push(self.envelope(Body::Reached(reached)));
        }
    }
}

//! Confirming a done peer's map from its summary (`Body::Summary`), without its whole snapshot.
//!
//! Until session 9 a done drone confirmed a peer only by merging the peer's snapshot (every drone's
//! counters: ~29 KB at 128 drones) and finding its map unchanged (`confirm.rs`), so every done drone
//! sent its snapshot to the whole swarm, several times: O(N^2) bytes received per drone (issue 16).
//! A summary carries the searched count, the layer's rank and each drone's landings total, about
//! 4 bytes a drone, and only the counters a total alone cannot settle.
//!
//! **Why equal summaries mean equal maps.** Let `A` send a summary and `B` judge it. Every counter a
//! map holds for drone `d` is a count `d` itself published: `d` is the only drone that raises its
//! counters (`MergedMap::land`), each counter only grows, and merging takes the pointwise maximum. So
//! every map's counters of `d` are pointwise at most `d`'s own counters `C_d`, provided the counts
//! under `d`'s id all come from the process that holds `C_d`. That is what `d` vouches for in its own
//! summary's entry ([`Landings::vouched`]): it flew from the mission's start (it did not join under
//! way) and no peer's message ever raised one of its own counters (no earlier incarnation's count
//! reached it). A done drone never lands again, so `C_d` is final and so is its total `K_d`. Then:
//!
//! 1. For a drone `d` whose own word `K_d` someone holds (`A`, which marks the entry vouched, or `B`
//!    itself): if `A`'s and `B`'s totals of `d` both equal `K_d`, each map's counters of `d` are at
//!    most `C_d` and sum to `C_d`'s sum, so both are exactly `C_d`.
//! 2. For any other drone `d` (killed before it was done, restarted, or not vouching for itself), `A`'s
//!    entry carries a hash of its counters of `d` ([`Landings::counters_hash`], kept by the map as
//!    counters grow): if `B`'s counters of `d` hash the same, they are `A`'s, but for a 2^-64 chance
//!    per comparison of honest maps. Or `A` put its whole counters of `d` in the summary
//!    ([`Summary::counts`]) and `B` merged them first: `B`'s counters of `d` are then at least `A`'s,
//!    pointwise, and with equal totals they are equal (the argument `confirm.rs` makes for a whole
//!    snapshot). Until session 12 a summary carried the whole counters of every drone that will not
//!    vouch for itself, whether the receiver lacked them or not: at 256 drones on 2 cores, where
//!    drones hung past their leases and so were not live at their peers, summaries averaged 59 KB
//!    and were 85-92% of what a drone received (docs/benchmarks.md).
//! 3. Every searched cell of a map either carries some drone's landing or is in the summary's
//!    `unlanded` list, which `B` merges first. Once every counter agrees (1, 2), `B`'s searched set
//!    holds all of `A`'s, and with equal searched counts the two sets are equal.
//! 4. The layer is a register ordered by its rank (version, content hash): equal ranks, equal layers,
//!    as `confirm.rs` compares them for snapshots.
//!
//! A drone whose entry is neither vouched (by `A` or `B`) nor carried, and whose counters hash
//! otherwise at `A` and `B`, is a drone whose landings the two maps do not yet agree on (one still
//! flying, or one whose deltas reached one map and not the other): `B` does not confirm `A` yet, and
//! judges again (lazily, at each stop check) as summaries arrive. What it needs still comes: a done
//! drone sends its summary when it stops, when its map grows, when a peer's summary differs from its
//! map or brings a drone's word it lacked, and at each tick at which it may leave.
//!
//! **Where it can fail.** A restarted drone that neither found its peers flying (the shell's
//! `joined_under_way`) nor got a count of its own from any peer, while some count of its earlier
//! incarnation is still held by a peer, vouches wrongly. Its predecessor's counts must then have
//! reached some drone that never passed them on; the simulation's restarts (`tests/sim.rs`) query the
//! peers' snapshots first, as the node does, and take those counts back. A lying drone can claim any
//! summary, as it could claim any snapshot (docs/security.md).
//!
//! **What is sent to close a gap.** A summary whose total for some drone is lower than the receiver's,
//! or equal with counters that hash otherwise, makes the receiver carry that drone's counters in its
//! next summary (with equal totals both sides do, and each then holds the pointwise maximum), at most
//! [`MAX_CARRIED_DRONES`] drones a summary and the rest in the next ones; one whose layer ranks lower
//! makes it send a whole snapshot (which carries the update). Late joiners still get whole snapshots
//! by query (the node), and a snapshot still confirms as before (`confirm.rs`).

use std::collections::BTreeSet;

use swarm_proto::{DroneId, Envelope, Header, Landings, Summary};

use super::DroneCore;
use crate::merged_map::MergedMap;

/// Most drones whose whole counters one summary carries (`carry` beyond them waits for the next).
///
/// Every done drone holding more of some drone's landings than a peer's summary shows answers that gap,
/// so with no bound one short summary drew the same counters from most of the swarm. At 256 drones on
/// 2 cores, where messages ran 15 s late and most summaries looked short, summaries averaged 20-40 KB
/// (~100 drones' counters each) and were 81-95% of what a drone received: the load that made messages late
/// (docs/benchmarks.md, "Summaries at 256 drones"). Bounded, a summary stays O(N) in its landings
/// entries, the answers of different drones cover different gaps (`carried_now`), and one that lost its
/// copy is answered again at the next summary.
pub const MAX_CARRIED_DRONES: usize = 8;

/// A peer's latest summary, kept to judge lazily (the receiver's map and the drones' words change
/// after it arrives).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct PeerSummary {
    incarnation: u64,
    round: u32,
    searched: u32,
    layer: Option<(u64, u64)>,
    landings: Vec<Landings>,
    /// The drones whose whole counters it carried (merged here on arrival), in increasing order.
    carried: Vec<DroneId>,
}

/// A drone's own word on its landings, from its own summary: `total` is `None` when it does not vouch
/// for its counters (see [`Landings::vouched`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct OwnWord {
    incarnation: u64,
    total: Option<u64>,
}

impl DroneCore {
    /// Whether every count under this drone's id comes from this process: it flew from the mission's
    /// start and no peer's message raised one of its own counters (see the module doc).
    pub(super) fn sole_source(&self) -> bool {
        !self.clock.is_late() && !self.own_learned
    }

    /// Whether this drone holds drone `d`'s own final word on its landings (from `d`'s current
    /// incarnation) and its map's landings of `d` match it: then its counters of `d` are `d`'s own.
    fn vouches(&self, d: DroneId) -> bool {
        if d == self.cfg.id {
            return self.done && self.sole_source();
        }
        let current = self.members.peer(d).map(|p| p.incarnation);
        self.words.get(&d).is_some_and(|w| {
            Some(w.incarnation) == current && w.total == Some(self.map.landings_of(d))
        })
    }

    /// This done drone's summary: its map's searched count, layer and landings per drone (with a hash
    /// of the counters it does not vouch for), and the whole counters of some of the drones a peer
    /// lacked ([`DroneCore::carried_now`]).
    pub fn summary(&self) -> Envelope {
        let carried = self.carried_now();
        let s = summarise(
            &self.map,
            self.round,
            |d| self.vouches(d),
            |d| carried.contains(&d),
        );
        self.envelope(swarm_proto::Body::Summary(s))
    }

    /// The drones of `carry` whose counters the next summary carries: at most [`MAX_CARRIED_DRONES`],
    /// in id order from this drone's own (wrapping), so the many drones that answer one short summary
    /// carry different drones' counters. The rest stay owed for the next summary.
    pub(super) fn carried_now(&self) -> BTreeSet<DroneId> {
        let me = self.cfg.id;
        self.carry
            .range(me..)
            .chain(self.carry.range(..me))
            .take(MAX_CARRIED_DRONES)
            .copied()
            .collect()
    }

    /// Merges what a summary carries into the map: its unlanded cells and the counters it carried.
    pub(super) fn merge_summary_map(&mut self, h: Header, s: &Summary, now: u64) {
        for &c in &s.unlanded {
            self.map.mark(c as usize);
        }
        for d in &s.counts {
            let before = self.map.landings_of(d.drone);
            for &v in &d.visits {
                self.map.merge_visit(d.drone, v);
            }
            let grew = self.map.landings_of(d.drone) > before;
            if grew && d.drone == self.cfg.id {
                self.own_learned = true;
            } else if grew && d.drone != h.sender {
                // As for a snapshot: this drone's map still reaches here through others.
                self.relayed.insert(d.drone, now);
            }
        }
    }

    /// A live peer's summary: merged, its word kept, its gaps noted, and the summary kept to judge.
    pub(super) fn take_summary(&mut self, h: Header, s: Summary, now: u64) {
        self.merge_summary_map(h, &s, now);
        if self.members.peer(h.sender).map(|p| p.incarnation) != Some(h.incarnation) {
            return;
        }
        let own = s.landings.iter().find(|l| l.drone == h.sender);
        let word = OwnWord {
            incarnation: h.incarnation,
            total: match own {
                Some(l) => l.vouched.then_some(l.total),
                None => Some(0),
            },
        };
        if self.words.insert(h.sender, word) != Some(word) {
            // A word this drone lacked: its next summary can vouch for that drone.
            self.answer = true;
        }
        self.note_gaps(h.sender, &s);
        let newer = self.summaries.get(&h.sender).is_none_or(|p| {
            p.incarnation != h.incarnation || (s.round, s.searched) >= (p.round, p.searched)
        });
        if newer {
            let carried = s.counts.iter().map(|d| d.drone).collect::<BTreeSet<_>>();
            self.summaries.insert(
                h.sender,
                PeerSummary {
                    incarnation: h.incarnation,
                    round: s.round,
                    searched: s.searched,
                    layer: s.layer,
                    landings: s.landings,
                    carried: carried.into_iter().collect(),
                },
            );
        }
    }

    /// Compares peer `peer`'s summary (already merged) with this map: a drone of which it holds fewer
    /// landings is carried in this drone's next summary if the peer's previous summary showed that gap
    /// too, a lower layer is answered with a snapshot, and any difference is answered (the peer must
    /// see this map's totals to send what it has more of).
    ///
    /// Why a gap waits for a second summary: drones reach the target in the same few rounds, so most
    /// first summaries leave while the swarm's last deltas are still on their way, and show a few
    /// drones short that the deltas then fill in. Carried at once, those gaps made every done drone
    /// carry up to [`MAX_CARRIED_DRONES`] drones' counters: summaries of 1.0-1.7 KB at 128 drones,
    /// 40-55% of what a drone received (docs/benchmarks.md, "Tick frames"). A gap that is real (a
    /// lost delta) is still there at the peer's next summary, which the answer this one draws makes it
    /// send (this map's totals differ from its own), and is carried then.
    fn note_gaps(&mut self, peer: DroneId, s: &Summary) {
        let mine: Vec<(DroneId, u64)> = self.map.landings_by_drone().collect();
        let theirs = |d: DroneId| s.landings.iter().find(|l| l.drone == d);
        let mut differs = false;
        for &(d, n) in &mine {
            let entry = theirs(d);
            let t = entry.map_or(0, |l| l.total);
            // Equal totals with other counters (each missed a different landing): both carry theirs.
            let other_counters = entry
                .and_then(|l| l.counters_hash)
                .is_some_and(|h| t == n && h != self.map.counters_hash(d));
            if t < n || other_counters {
                if !self.gaps.insert((peer, d)) {
                    self.carry.insert(d);
                }
            } else {
                self.gaps.remove(&(peer, d));
            }
            differs |= t != n || other_counters;
        }
        differs |= s
            .landings
            .iter()
            .any(|l| l.total > 0 && self.map.landings_of(l.drone) == 0);
        let layer = self.map.layer().map(|l| l.rank());
        if s.layer < layer {
            self.owe_snapshot = true;
        }
        differs |= s.layer != layer || s.searched != self.map.searched_count();
        if differs {
            self.answer = true;
        }
    }

    /// Whether peer `id`'s latest summary, from `incarnation` and of round `round` or later, shows
    /// exactly this drone's map now (see the module doc).
    pub(super) fn summary_confirms(&self, id: DroneId, incarnation: u64, round: u32) -> bool {
        self.summaries.get(&id).is_some_and(|s| {
            s.incarnation == incarnation
                && s.round >= round
                && shows_exactly(&self.map, s, |d| self.vouches(d))
        })
    }

    /// Forgets what peer `id` summarised (it came back: only what it sends from now on counts).
    pub(super) fn forget_summary(&mut self, id: DroneId) {
        self.summaries.remove(&id);
        self.gaps.retain(|&(peer, _)| peer != id);
    }
}

/// The summary of `map` at `round`: `vouched(d)` says whether the sender vouches for drone `d`'s
/// landings (if not, the entry carries the hash of its counters), `carried(d)` whether its whole
/// counters go along.
fn summarise(
    map: &MergedMap,
    round: u32,
    vouched: impl Fn(DroneId) -> bool,
    carried: impl Fn(DroneId) -> bool,
) -> Summary {
    let mut landings = Vec::new();
    let mut counts = Vec::new();
    for (drone, total) in map.landings_by_drone() {
        let vouched = vouched(drone);
        landings.push(Landings {
            drone,
            total,
            vouched,
            counters_hash: (!vouched).then(|| map.counters_hash(drone)),
        });
        if carried(drone) {
            counts.push(map.counts_of(drone));
        }
    }
    let sums = map.landings();
    let unlanded = (0..map.len())
        .filter(|&i| sums[i] == 0 && map.is_searched(i))
        .map(|i| i as u32)
        .collect();
    Summary {
        round,
        searched: map.searched_count(),
        layer: map.layer().map(|l| l.rank()),
        landings,
        counts,
        unlanded,
    }
}

/// Whether summary `s`, whose carried counters and unlanded cells `map` has merged, shows exactly
/// `map`: the same searched count and layer, the same landings per drone, and each drone's entry
/// settled (vouched by the sender or by this drone: `vouches`, hashed alike, or carried). See the
/// module doc.
fn shows_exactly(map: &MergedMap, s: &PeerSummary, vouches: impl Fn(DroneId) -> bool) -> bool {
    if s.searched != map.searched_count() || s.layer != map.layer().map(|l| l.rank()) {
        return false;
    }
    let mut mine = map.landings_by_drone();
    for l in &s.landings {
        if mine.next() != Some((l.drone, l.total)) {
            return false;
        }
        let settled = l.vouched
            || l.counters_hash == Some(map.counters_hash(l.drone))
            || s.carried.binary_search(&l.drone).is_ok()
            || vouches(l.drone);
        if !settled {
            return false;
        }
    }
    mine.next().is_none()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use swarm_proto::Visit;

    const CELLS: usize = 16;
    const DRONES: usize = 3;

    /// Every landing of the drones' histories as the delta it was published in: (drone, cell, count).
    fn deltas(histories: &[Vec<u32>]) -> Vec<(DroneId, Visit)> {
        let mut out = Vec::new();
        for (d, cells) in histories.iter().enumerate() {
            let mut own = MergedMap::new(CELLS);
            for &c in cells {
                let count = own.land(d as DroneId, c as usize);
                out.push((d as DroneId, Visit { cell: c, count }));
            }
        }
        out
    }

    /// A drone's view: the deltas it got (`got[i]`), and cells it knows searched from digests only
    /// (`marks`, taken among the cells somebody landed on, and the spawn, cell 0).
    fn view(deltas: &[(DroneId, Visit)], got: &[bool], marks: &[usize]) -> MergedMap {
        let mut m = MergedMap::new(CELLS);
        m.mark(0);
        for (i, &(d, v)) in deltas.iter().enumerate() {
            if got.get(i).copied().unwrap_or(false) {
                m.merge_visit(d, v);
            }
        }
        for &k in marks {
            if let Some((_, v)) = deltas.get(k % deltas.len().max(1)) {
                m.mark(v.cell as usize);
            }
        }
        m
    }

    /// `s` as its receiver merges and keeps it.
    fn receive(map: &mut MergedMap, s: Summary) -> PeerSummary {
        for &c in &s.unlanded {
            map.mark(c as usize);
        }
        for d in &s.counts {
            for &v in &d.visits {
                map.merge_visit(d.drone, v);
            }
        }
        PeerSummary {
            incarnation: 0,
            round: s.round,
            searched: s.searched,
            layer: s.layer,
            carried: s.counts.iter().map(|d| d.drone).collect(),
            landings: s.landings,
        }
    }

    fn history() -> impl Strategy<Value = Vec<Vec<u32>>> {
        prop::collection::vec(prop::collection::vec(0u32..CELLS as u32, 0..8), DRONES)
    }

    fn flags() -> impl Strategy<Value = Vec<bool>> {
        prop::collection::vec(any::<bool>(), 24)
    }

    proptest! {
        /// Two views of the same drones' histories, each missing some deltas: the receiver finds the
        /// sender's summary shows exactly its map just when the two maps are equal, counters included
        /// (an entry is vouched by a drone holding that drone's word, or shows its counters' hash).
        #[test]
        fn a_summary_shows_a_map_exactly_just_when_it_is_that_map(
            histories in history(),
            got_a in flags(), got_b in flags(),
            marks_a in prop::collection::vec(0usize..24, 0..3),
            marks_b in prop::collection::vec(0usize..24, 0..3),
            heard in flags(),
            carry in flags(),
        ) {
            let deltas = deltas(&histories);
            let own_total = |d: DroneId| histories[d as usize].len() as u64;
            let a = view(&deltas, &got_a, &marks_a);
            let mut b = view(&deltas, &got_b, &marks_b);
            // A drone vouches for `d` when it heard `d`'s own word and its total matches it.
            let vouch_a = |d: DroneId| heard[d as usize] && a.landings_of(d) == own_total(d);
            let carried = |d: DroneId| !vouch_a(d) && carry[d as usize];
            let s = summarise(&a, 7, vouch_a, carried);
            let kept = receive(&mut b, s);
            let vouch_b = |d: DroneId| heard[DRONES + d as usize] && b.landings_of(d) == own_total(d);
            let shown = shows_exactly(&b, &kept, vouch_b);
            if shown {
                prop_assert_eq!(&a, &b);
            }
            // Every entry is settled when the maps are equal: vouched, or hashed alike.
            if a == b {
                prop_assert!(shown);
            }
        }
    }

    /// Why a total alone settles nothing: drone 0 landed on cells 1 then 2; one view got the first
    /// delta, the other the second (both cells known searched from digests). Same totals, same
    /// searched sets, different counters: unvouched, the entry's hash differs, and the summary shows
    /// nothing.
    #[test]
    fn equal_totals_alone_do_not_make_equal_maps() {
        let histories = vec![vec![1, 2], vec![], vec![]];
        let deltas = deltas(&histories);
        let a = view(&deltas, &[true, false], &[0, 1]);
        let mut b = view(&deltas, &[false, true], &[0, 1]);
        assert_ne!(a, b);
        assert_eq!(a.landings_of(0), b.landings_of(0));
        assert_eq!(a.searched_count(), b.searched_count());
        let kept = receive(&mut b, summarise(&a, 1, |_| false, |_| false));
        assert!(!shows_exactly(&b, &kept, |_| false), "a total is no proof");
        // Carried, the sender's counters merge first: the maps now differ in their totals.
        let mut b2 = view(&deltas, &[false, true], &[0, 1]);
        let kept = receive(&mut b2, summarise(&a, 1, |_| false, |_| true));
        assert!(!shows_exactly(&b2, &kept, |_| false));
        assert_eq!(b2.landings_of(0), 2);
    }
}

//! Confirming a done peer's map from its summary (`Body::Summary`), without its whole snapshot.
//!
//! Until session 9 a done drone confirmed a peer only by merging the peer's snapshot (every drone's
//! counters: ~29 KB at 128 drones) and finding its map unchanged (`confirm.rs`), so every done drone
//! sent its snapshot to the whole swarm, several times: O(N^2) bytes received per drone (issue 16).
//! Until session 15 a summary carried each drone's landings total, about 5 bytes a drone: still
//! O(N) a summary and O(N^2) over the mission (5.2 KB of the 14.7 KB a drone received per tick at 128
//! drones, 23 of 40 KB at 256). It now shows the whole map in a fixed size: the searched count, the
//! layer's rank and [`swarm_proto::SUMMARY_BUCKETS`] hashes of its counters, the drones split by id
//! into buckets (`swarm_proto::summary_bucket`); it lists landings only for the buckets where a
//! peer's summary differed, and carries only the counters such a listing showed a peer lacks.
//!
//! **Why equal summaries mean equal maps.** Let `A` send a summary and `B` judge it, after merging
//! what it carries (counters and unlanded cells: both only grow `B`'s map).
//!
//! 1. A bucket's hash is the wrapping sum over its drones with a landing of
//!    `drone_word(d, counters_hash(d))`, and `counters_hash(d)` the wrapping sum of `counter_word` over
//!    `d`'s non-zero counters (`MergedMap` keeps both as counters grow). Two honest maps whose
//!    counters of some drone of the bucket differ hash the bucket alike with probability 2^-64 per
//!    comparison: equal hashes in every bucket mean equal counters of every drone. That is the same
//!    trust that until session 15 settled every drone that could not vouch for its own landings
//!    (killed before it was done, or restarted); the vouching (a drone's own word on its total) is
//!    gone with the per-drone entries it needed.
//! 2. Every searched cell of a map either carries some drone's landing or is in the summary's
//!    `unlanded` list, which `B` merges first. With every counter equal, `B`'s searched set holds all
//!    of `A`'s, and with equal searched counts the two sets are equal.
//! 3. The layer is a register ordered by its rank (version, content hash): equal ranks, equal layers,
//!    as `confirm.rs` compares them for snapshots.
//!
//! A summary that differs is judged again (lazily, at each stop check) as the maps grow and summaries
//! arrive. What settles it still comes: a done drone sends its summary when it stops, when its map
//! grows, when a peer's summary differs from its map, and at each tick at which it may leave.
//!
//! **What is sent to settle a difference.** A bucket hashed otherwise than this map's is *detailed*
//! in this drone's next summary (its landings listed, with each drone's counters hash), unless a drone
//! of that bucket is still flying as far as this drone knows: its landings are still on their way to
//! everyone, and detailing then would only list what the next deltas settle (most buckets differ for a
//! tick or two while the last drones land). A detailed summary that shows a drone with fewer landings
//! than this map holds, or the same number with other counters, makes this drone carry that drone's
//! counters in a later summary if the same peer's previous summary already hashed that bucket
//! otherwise (the first difference may only be deltas in flight), at most [`MAX_CARRIED_DRONES`]
//! drones a summary and the rest in the next ones, unless another drone's summary carries them first
//! (`merge_summary_map`). A summary whose layer ranks lower makes it send a whole snapshot (which
//! carries the update). Late joiners still get whole snapshots by query (the node), and a snapshot still
//! confirms as before (`confirm.rs`).

use std::collections::BTreeSet;

use swarm_proto::{DroneId, Envelope, Header, Landings, Mode, Summary, summary_bucket};

use super::DroneCore;
use crate::merged_map::MergedMap;

/// Most drones whose whole counters one summary carries (`carry` beyond them waits for the next).
///
/// Every done drone holding more of some drone's landings than a peer's summary shows answers that gap,
/// so with no bound one short summary drew the same counters from most of the swarm. At 256 drones on
/// 2 cores, where messages ran 15 s late and most summaries looked short, summaries averaged 20-40 KB
/// (~100 drones' counters each) and were 81-95% of what a drone received: the load that made messages late
/// (docs/benchmarks.md, "Summaries at 256 drones"). Bounded, the answers of different drones cover
/// different gaps (`carried_now`), and one that lost its copy is answered again at the next summary.
pub const MAX_CARRIED_DRONES: usize = 8;

/// A peer's latest summary, kept to judge lazily (the receiver's map changes after it arrives).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct PeerSummary {
    incarnation: u64,
    round: u32,
    searched: u32,
    layer: Option<(u64, u64)>,
    buckets: Vec<u64>,
}

impl DroneCore {
    /// This done drone's summary: its map's searched count, layer and bucket hashes, the landings of
    /// the buckets to detail ([`DroneCore::detailed_buckets`]), and the whole counters of some of the
    /// drones a peer lacked ([`DroneCore::carried_now`]).
    pub fn summary(&self) -> Envelope {
        let carried = self.carried_now();
        let s = summarise(&self.map, self.round, self.detailed_buckets(), |d| {
            carried.contains(&d)
        });
        self.envelope(swarm_proto::Body::Summary(s))
    }

    /// The buckets this drone's next summary details, as a bit mask: those some current peer's latest
    /// summary hashes otherwise than this map, save the buckets of a drone still flying (see the
    /// module doc).
    fn detailed_buckets(&self) -> u8 {
        let mine = self.map.bucket_hashes();
        let mut differing = 0u8;
        for (&id, s) in &self.summaries {
            if self.members.peer(id).map(|p| p.incarnation) != Some(s.incarnation) {
                continue;
            }
            for (k, (theirs, mine)) in s.buckets.iter().zip(mine).enumerate() {
                if theirs != mine {
                    differing |= 1 << k;
                }
            }
        }
        differing & !self.flying_buckets()
    }

    /// The buckets of the drones this drone still hears flying (its own, until it is done), as a
    /// bit mask: their landings are still on their way.
    fn flying_buckets(&self) -> u8 {
        let now = self.last_tick.unwrap_or(0);
        let mut flying = if self.done {
            0
        } else {
            1 << summary_bucket(self.cfg.id)
        };
        for (id, p) in self.members.live(now) {
            if !p.state.is_some_and(|s| s.mode == Mode::Done) {
                flying |= 1 << summary_bucket(id);
            }
        }
        flying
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
    ///
    /// Counters it carried that hold all of this map's counters of that drone are an answer this
    /// drone owed too: the peers that lacked them get them from this summary, so this drone no longer
    /// carries them (a peer that missed it still shows the gap, and is answered again). Every done
    /// drone holding more of a drone answers the same gap, so without this a widespread gap (the
    /// deltas lost while a router's drones failed over) drew the same counters from most of the swarm:
    /// summaries of 1.9 KB, 19.5 KB received per drone per tick at 128 (docs/benchmarks.md,
    /// "Summaries of a fixed size").
    pub(super) fn merge_summary_map(&mut self, h: Header, s: &Summary, now: u64) {
        for &c in &s.unlanded {
            self.map.mark(c as usize);
        }
        for d in &s.counts {
            let before = self.map.landings_of(d.drone);
            for &v in &d.visits {
                self.map.merge_visit(d.drone, v);
            }
            let after = self.map.landings_of(d.drone);
            if after > before && d.drone != h.sender && d.drone != self.cfg.id {
                // As for a snapshot: this drone's map still reaches here through others.
                self.relayed.insert(d.drone, now);
            }
            // Merging takes the maximum, so equal sums mean the carried counters are all of these.
            let carried: u64 = d.visits.iter().map(|v| u64::from(v.count)).sum();
            if carried == after {
                self.carry.remove(&d.drone);
            }
        }
    }

    /// A live peer's summary: merged, its gaps noted, and the summary kept to judge.
    pub(super) fn take_summary(&mut self, h: Header, s: Summary, now: u64) {
        self.merge_summary_map(h, &s, now);
        if self.members.peer(h.sender).map(|p| p.incarnation) != Some(h.incarnation) {
            return;
        }
        self.note_gaps(h.sender, &s);
        let newer = self.summaries.get(&h.sender).is_none_or(|p| {
            p.incarnation != h.incarnation || (s.round, s.searched) >= (p.round, p.searched)
        });
        if newer {
            self.summaries.insert(
                h.sender,
                PeerSummary {
                    incarnation: h.incarnation,
                    round: s.round,
                    searched: s.searched,
                    layer: s.layer,
                    buckets: s.buckets,
                },
            );
        }
    }

    /// Compares peer `peer`'s summary (already merged) with this map: in a bucket it hashes otherwise
    /// and details, a drone of which it holds fewer landings (or other counters) is carried in this
    /// drone's next summary if the peer's previous summary hashed that bucket otherwise too; a lower
    /// layer is answered with a snapshot; and any difference is answered (the peer must see this map's
    /// hashes, or in a detailed bucket its landings, to send what it has more of).
    ///
    /// Why a gap waits for a second summary: drones reach the target in the same few rounds, so most
    /// first summaries leave while the swarm's last deltas are still on their way, and show a few
    /// drones short that the deltas then fill in. Carried at once, those gaps made every done drone
    /// carry up to [`MAX_CARRIED_DRONES`] drones' counters: summaries of 1.0-1.7 KB at 128 drones,
    /// 40-55% of what a drone received (docs/benchmarks.md, "Tick frames"). A gap that is real (a
    /// lost delta) is still there at the peer's next summary, which the answer this one draws makes
    /// it send (this map's hashes differ from its own), and is carried then.
    fn note_gaps(&mut self, peer: DroneId, s: &Summary) {
        let mine = *self.map.bucket_hashes();
        let mut differs = false;
        for (k, &mine_k) in mine.iter().enumerate() {
            if s.buckets.get(k) == Some(&mine_k) {
                self.gaps.remove(&(peer, k));
                continue;
            }
            differs = true;
            let seen = !self.gaps.insert((peer, k));
            if seen && s.detailed & (1 << k) != 0 {
                self.carry_bucket_gaps(k, &s.landings);
            }
        }
        let layer = self.map.layer().map(|l| l.rank());
        if s.layer < layer {
            self.owe_snapshot = true;
        }
        differs |= s.layer != layer || s.searched != self.map.searched_count();
        if differs {
            self.answer = true;
        }
    }

    /// Carries the counters of each drone of bucket `k` that a peer's detailed `landings` show fewer
    /// landings of than this map holds, or as many with other counters.
    fn carry_bucket_gaps(&mut self, k: usize, landings: &[Landings]) {
        let (map, carry) = (&self.map, &mut self.carry);
        for (d, n) in map
            .landings_by_drone()
            .filter(|&(d, _)| summary_bucket(d) == k)
        {
            let entry = landings
                .binary_search_by_key(&d, |l| l.drone)
                .ok()
                .map(|i| landings[i]);
            let t = entry.map_or(0, |l| l.total);
            // Equal totals with other counters (each missed a different landing): both carry theirs.
            let other_counters =
                entry.is_some_and(|l| t == n && l.counters_hash != map.counters_hash(d));
            if t < n || other_counters {
                carry.insert(d);
            }
        }
    }

    /// Whether peer `id`'s latest summary, from `incarnation` and of round `round` or later, shows
    /// exactly this drone's map now (see the module doc).
    pub(super) fn summary_confirms(&self, id: DroneId, incarnation: u64, round: u32) -> bool {
        self.summaries.get(&id).is_some_and(|s| {
            s.incarnation == incarnation && s.round >= round && shows_exactly(&self.map, s)
        })
    }

    /// Forgets what peer `id` summarised (it came back: only what it sends from now on counts).
    pub(super) fn forget_summary(&mut self, id: DroneId) {
        self.summaries.remove(&id);
        self.gaps.retain(|&(peer, _)| peer != id);
    }
}

/// The summary of `map` at `round`, detailing the buckets of mask `detailed`; `carried(d)` says
/// whether drone `d`'s whole counters go along.
fn summarise(
    map: &MergedMap,
    round: u32,
    detailed: u8,
    carried: impl Fn(DroneId) -> bool,
) -> Summary {
    let mut landings = Vec::new();
    let mut counts = Vec::new();
    for (drone, total) in map.landings_by_drone() {
        if detailed & (1 << summary_bucket(drone)) != 0 {
            landings.push(Landings {
                drone,
                total,
                counters_hash: map.counters_hash(drone),
            });
        }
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
        buckets: map.bucket_hashes().to_vec(),
        detailed,
        landings,
        counts,
        unlanded,
    }
}

/// Whether summary `s`, whose carried counters and unlanded cells `map` has merged, shows exactly
/// `map`: the same searched count, layer and bucket hashes (see the module doc).
fn shows_exactly(map: &MergedMap, s: &PeerSummary) -> bool {
    s.searched == map.searched_count()
        && s.layer == map.layer().map(|l| l.rank())
        && s.buckets.iter().eq(map.bucket_hashes())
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
            buckets: s.buckets,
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
        /// sender's summary shows exactly its map just when the two maps are equal, counters included,
        /// whatever the summary details or carries.
        #[test]
        fn a_summary_shows_a_map_exactly_just_when_it_is_that_map(
            histories in history(),
            got_a in flags(), got_b in flags(),
            marks_a in prop::collection::vec(0usize..24, 0..3),
            marks_b in prop::collection::vec(0usize..24, 0..3),
            detailed: u8,
            carry in flags(),
        ) {
            let deltas = deltas(&histories);
            let a = view(&deltas, &got_a, &marks_a);
            let mut b = view(&deltas, &got_b, &marks_b);
            let s = summarise(&a, 7, detailed, |d| carry[d as usize]);
            // The landings listed are exactly those of the detailed buckets.
            let listed: Vec<DroneId> = s.landings.iter().map(|l| l.drone).collect();
            let expected: Vec<DroneId> = a
                .landings_by_drone()
                .map(|(d, _)| d)
                .filter(|&d| detailed & (1 << summary_bucket(d)) != 0)
                .collect();
            prop_assert_eq!(listed, expected);
            let kept = receive(&mut b, s);
            prop_assert_eq!(shows_exactly(&b, &kept), a == b);
        }
    }

    /// Why a total alone settles nothing: drone 0 landed on cells 1 then 2; one view got the first
    /// delta, the other the second (both cells known searched from digests). Same totals, same
    /// searched sets, different counters: the bucket hashes differ, and the summary shows nothing.
    #[test]
    fn equal_totals_alone_do_not_make_equal_maps() {
        let histories = vec![vec![1, 2], vec![], vec![]];
        let deltas = deltas(&histories);
        let a = view(&deltas, &[true, false], &[0, 1]);
        let mut b = view(&deltas, &[false, true], &[0, 1]);
        assert_ne!(a, b);
        assert_eq!(a.landings_of(0), b.landings_of(0));
        assert_eq!(a.searched_count(), b.searched_count());
        let kept = receive(&mut b, summarise(&a, 1, 0, |_| false));
        assert!(!shows_exactly(&b, &kept), "a total is no proof");
        // Carried, the sender's counters merge first: the maps now differ in their totals.
        let mut b2 = view(&deltas, &[false, true], &[0, 1]);
        let kept = receive(&mut b2, summarise(&a, 1, 0, |_| true));
        assert!(!shows_exactly(&b2, &kept));
        assert_eq!(b2.landings_of(0), 2);
    }

    /// A summary's size does not grow with the swarm: undetailed, 128 drones' landings cost what 8
    /// drones' do.
    #[test]
    fn an_undetailed_summary_does_not_grow_with_the_swarm() {
        let size = |drones: u16| {
            let mut m = MergedMap::new(CELLS);
            for d in 0..drones {
                m.land(d, usize::from(d) % CELLS);
            }
            let header = Header {
                version: swarm_proto::PROTOCOL_VERSION,
                mission: 1,
                sender: 0,
                incarnation: 1,
            };
            let body = swarm_proto::Body::Summary(summarise(&m, 9, 0, |_| false));
            Envelope { header, body }.encode().len()
        };
        // From 8 drones on every bucket has a hash; the varints of the round and counts aside, the
        // size stays put.
        assert!(size(128) <= size(8) + 4, "{} vs {}", size(128), size(8));
        assert!(size(128) < 128, "{} bytes", size(128));
    }
}

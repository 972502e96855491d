//! The locally merged map: which cells the swarm has searched and how often each drone landed on each.
//!
//! It is a state-based CRDT, so drones converge without a coordinator whatever order (and however often)
//! messages arrive: the searched set only grows and merges by union, and each drone's per-cell landing
//! count is a grow-only counter merged by maximum (only its owner increments it). The merged visits of a
//! cell are the sum of the drones' counters, and at least 1 once the cell is searched (a digest can mark
//! a cell searched before the delta that says who searched it arrives). The operator's map update is a
//! last-writer-wins register ordered by (version, content hash) (see [`crate::map_layer`]): every value
//! a drone plans on reads the prior through it ([`MergedMap::prior`]).

use std::collections::BTreeMap;

use swarm_proto::{DroneCounts, DroneId, SUMMARY_BUCKETS, Visit};

use crate::detection::Detection;
use crate::grid::Grid;
use crate::map_layer::MapLayer;

/// The merged searched set and per-drone visit counters of one mission's grid.
#[derive(Clone, Debug)]
pub struct MergedMap {
    searched: Vec<bool>,
    /// The same set as a bitset (see [`swarm_proto::Digest::bits`]), kept as cells are marked: every
    /// digest received is compared with it and every tick hashes it, so it is not rebuilt each time.
    bitset: Vec<u8>,
    searched_count: u32,
    /// Per drone, its non-zero counters by cell. Sparse: a drone lands on a few dozen cells of a map
    /// of thousands, and a dense array per drone cost N x cells per map (a peer's map built from its
    /// snapshot allocated 8 MiB at 128 drones on 128 x 128) and N x cells per tick to sum.
    counts: BTreeMap<DroneId, BTreeMap<u32, u32>>,
    /// Per cell, the sum of every drone's counter (the merged landings), kept as counters grow so a
    /// tick reads it in O(cells) whatever the number of drones.
    sums: Vec<u32>,
    /// Per drone, the sum of its counters (its landings), kept so a receiver can bound growth cheaply,
    /// and a hash of those counters, kept so a summary can show them in 8 bytes (see [`Tally`]).
    landings: BTreeMap<DroneId, Tally>,
    /// Every drone's landings summed, kept as counters grow: a drone reads it after every message
    /// (`MapMark`), and summing `landings` there cost O(drones) a message.
    total_landings: u64,
    /// Per summary bucket, the wrapping sum of [`swarm_proto::drone_word`] over its drones' tallies,
    /// kept as counters grow: every stop check compares it with each done peer's summary.
    buckets: [u64; SUMMARY_BUCKETS],
    /// The searched cells in the order they were marked, each once (so at most `len` entries): a
    /// running sum over the searched set adds only the cells marked since it last looked
    /// ([`MergedMap::marked_since`]). Not part of the map's value (see `PartialEq`).
    marked: Vec<u32>,
    /// The winning operator update, if any.
    layer: Option<MapLayer>,
}

/// One drone's counters in a map, summed and hashed, kept as they grow.
///
/// The hash is the wrapping sum of [`swarm_proto::counter_word`] over the non-zero counters, so raising one
/// counter updates it in O(1), and it depends on the counters alone, not on the order they arrived in.
/// It lets a done drone's summary settle a drone whose total alone proves nothing (killed before it was
/// done, or not heard): two honest maps whose counters of that drone differ have equal hashes with
/// probability 2^-64 (`drone/summary.rs`). It is no defence against a liar, who can claim any summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Tally {
    total: u64,
    hash: u64,
}

impl Tally {
    /// The counter of `cell` goes from `from` to `to` (greater).
    fn raise(&mut self, cell: u32, from: u32, to: u32) {
        self.total += u64::from(to - from);
        if from > 0 {
            self.hash = self
                .hash
                .wrapping_sub(swarm_proto::counter_word(cell, from));
        }
        self.hash = self.hash.wrapping_add(swarm_proto::counter_word(cell, to));
    }

    /// Its term in its drone's summary bucket: none without a landing.
    fn word(&self, drone: DroneId) -> u64 {
        if self.total == 0 {
            0
        } else {
            swarm_proto::drone_word(drone, self.hash)
        }
    }
}

/// Two maps are equal when they hold the same cells, counters and layer, whatever order they learned
/// them in: the order of `marked` is left out.
impl PartialEq for MergedMap {
    fn eq(&self, other: &Self) -> bool {
        self.searched == other.searched
            && self.counts == other.counts
            && self.layer == other.layer
            && self.sums == other.sums
    }
}

impl Eq for MergedMap {}

impl MergedMap {
    /// An empty map of `cells` cells.
    pub fn new(cells: usize) -> Self {
        MergedMap {
            searched: vec![false; cells],
            bitset: vec![0; cells.div_ceil(8)],
            searched_count: 0,
            counts: BTreeMap::new(),
            sums: vec![0; cells],
            landings: BTreeMap::new(),
            total_landings: 0,
            buckets: [0; SUMMARY_BUCKETS],
            marked: Vec::new(),
            layer: None,
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.searched.len()
    }

    /// Whether the map has no cells.
    pub fn is_empty(&self) -> bool {
        self.searched.is_empty()
    }

    /// Whether cell `i` is searched (`false` off the map).
    pub fn is_searched(&self, i: usize) -> bool {
        self.searched.get(i).copied().unwrap_or(false)
    }

    /// Number of searched cells.
    pub fn searched_count(&self) -> u32 {
        self.searched_count
    }

    /// Marks cell `i` searched; returns whether it was new. Ignores cells off the map.
    pub fn mark(&mut self, i: usize) -> bool {
        match self.searched.get_mut(i) {
            Some(s) if !*s => {
                *s = true;
                self.bitset[i / 8] |= 1 << (i % 8);
                self.searched_count += 1;
                // `i` is below `len`, which a grid keeps far below `u32::MAX` cells.
                self.marked.push(i as u32);
                true
            }
            _ => false,
        }
    }

    /// Merges one drone's counter for one cell (max); returns whether anything changed.
    pub fn merge_visit(&mut self, drone: DroneId, v: Visit) -> bool {
        let i = v.cell as usize;
        if i >= self.searched.len() || v.count == 0 {
            return false;
        }
        let c = self
            .counts
            .entry(drone)
            .or_default()
            .entry(v.cell)
            .or_insert(0);
        let grew = v.count > *c;
        if grew {
            let delta = v.count - *c;
            let tally = self.landings.entry(drone).or_default();
            let before = tally.word(drone);
            tally.raise(v.cell, *c, v.count);
            let k = swarm_proto::summary_bucket(drone);
            self.buckets[k] = self.buckets[k]
                .wrapping_sub(before)
                .wrapping_add(tally.word(drone));
            self.total_landings += u64::from(delta);
            self.sums[i] = self.sums[i].saturating_add(delta);
            *c = v.count;
        }
        self.mark(i) | grew
    }

    /// One landing of `drone` on cell `i`: increments its own counter and returns the new count.
    pub fn land(&mut self, drone: DroneId, i: usize) -> u32 {
        let count = self.count(drone, i) + 1;
        self.merge_visit(
            drone,
            Visit {
                cell: i as u32,
                count,
            },
        );
        count
    }

    /// `drone`'s counter for cell `i`.
    pub fn count(&self, drone: DroneId, i: usize) -> u32 {
        self.counts
            .get(&drone)
            .and_then(|c| c.get(&u32::try_from(i).ok()?).copied())
            .unwrap_or(0)
    }

    /// `drone`'s landings: the sum of its counters over every cell.
    pub fn landings_of(&self, drone: DroneId) -> u64 {
        self.landings.get(&drone).map_or(0, |t| t.total)
    }

    /// A hash of `drone`'s counters (0 if it has none here): two maps whose hashes of a drone agree
    /// hold the same counters of it, but for a 2^-64 chance (see [`Tally`]).
    pub fn counters_hash(&self, drone: DroneId) -> u64 {
        self.landings.get(&drone).map_or(0, |t| t.hash)
    }

    /// Per summary bucket ([`swarm_proto::summary_bucket`]), a hash of its drones' counters: two maps
    /// whose hashes of a bucket agree hold the same counters of its drones, but for a 2^-64 chance.
    pub fn bucket_hashes(&self) -> &[u64; SUMMARY_BUCKETS] {
        &self.buckets
    }

    /// Every drone's landings summed (the sum of [`MergedMap::landings_by_drone`]).
    pub fn total_landings(&self) -> u64 {
        self.total_landings
    }

    /// The cells marked searched after the first `n` (in the order they were marked; empty when `n`
    /// is the searched count or more).
    pub fn marked_since(&self, n: usize) -> &[u32] {
        self.marked.get(n..).unwrap_or(&[])
    }

    /// Every drone with a landing, in id order, and its landings.
    pub fn landings_by_drone(&self) -> impl Iterator<Item = (DroneId, u64)> + '_ {
        self.landings
            .iter()
            .filter(|&(_, t)| t.total > 0)
            .map(|(&d, t)| (d, t.total))
    }

    /// Merged visits of cell `i`: the sum of counters, at least 1 once searched.
    pub fn visits(&self, i: usize) -> u32 {
        let sum = self.sums.get(i).copied().unwrap_or(0);
        if self.is_searched(i) { sum.max(1) } else { 0 }
    }

    /// Unions a searched bitset (see [`swarm_proto::Digest::bits`]) in; returns how many cells were new.
    /// The caller checks the length first.
    pub fn merge_bits(&mut self, bits: &[u8]) -> u32 {
        let mut new = 0;
        for (byte, &theirs) in bits.iter().enumerate().take(self.bitset.len()) {
            // Whole bytes first: most of a digest is what this map already holds.
            let mut fresh = theirs & !self.bitset[byte];
            while fresh != 0 {
                let i = byte * 8 + fresh.trailing_zeros() as usize;
                fresh &= fresh - 1;
                if self.mark(i) {
                    new += 1;
                }
            }
        }
        new
    }

    /// The operator's update this map plans on, if any.
    pub fn layer(&self) -> Option<&MapLayer> {
        self.layer.as_ref()
    }

    /// Takes `layer` if it outranks the current one; returns whether it did.
    pub fn merge_layer(&mut self, layer: &MapLayer) -> bool {
        if self
            .layer
            .as_ref()
            .is_some_and(|l| l.rank() >= layer.rank())
        {
            return false;
        }
        self.layer = Some(layer.clone());
        true
    }

    /// The prior every value is read from: the winning update's, else the mission's grid `base`.
    pub fn prior<'a>(&'a self, base: &'a Grid) -> &'a Grid {
        self.layer.as_ref().map_or(base, |l| l.prior())
    }

    /// Merges another map (same size) in: union, pointwise max, and the greater layer.
    pub fn merge(&mut self, other: &MergedMap) {
        if let Some(l) = &other.layer {
            self.merge_layer(l);
        }
        for (i, &s) in other.searched.iter().enumerate() {
            if s {
                self.mark(i);
            }
        }
        for (&d, c) in &other.counts {
            for (&cell, &count) in c {
                self.merge_visit(d, Visit { cell, count });
            }
        }
    }

    /// The searched set as a bitset.
    pub fn bits(&self) -> Vec<u8> {
        self.bitset.clone()
    }

    /// The searched set as a bitset, borrowed.
    pub fn bits_ref(&self) -> &[u8] {
        &self.bitset
    }

    /// Every drone's non-zero counters, for a snapshot.
    pub fn drone_counts(&self) -> Vec<DroneCounts> {
        self.counts
            .iter()
            .map(|(&drone, c)| DroneCounts {
                drone,
                visits: c
                    .iter()
                    .map(|(&cell, &count)| Visit { cell, count })
                    .collect(),
            })
            .collect()
    }

    /// One drone's non-zero counters (none if it has no landing here), for a summary.
    pub fn counts_of(&self, drone: DroneId) -> DroneCounts {
        DroneCounts {
            drone,
            visits: self.counts.get(&drone).map_or_else(Vec::new, |c| {
                c.iter()
                    .map(|(&cell, &count)| Visit { cell, count })
                    .collect()
            }),
        }
    }

    /// Landings on every cell, summed over the drones' counters (see [`crate::round::map_values`]).
    pub fn landings(&self) -> &[u32] {
        &self.sums
    }

    /// Share of the total weight searched (docs/model.md eq. 1), of the updated prior when the
    /// operator re-weighted it (`grid` is the mission's own).
    pub fn found(&self, grid: &Grid) -> f64 {
        let grid = self.prior(grid);
        let w: f64 = grid
            .weights()
            .iter()
            .zip(&self.searched)
            .filter(|(_, s)| **s)
            .map(|(&w, _)| w as f64)
            .sum();
        w / grid.total_weight()
    }

    /// The probability of success (docs/model.md section 13): every cell's prior times the share its
    /// passes detect, over the total. The spawn counts one pass, as in [`crate::round::map_values`]; at
    /// P = 1 this is [`MergedMap::found`].
    pub fn pos(&self, grid: &Grid, detection: Detection, spawn: Option<usize>) -> f64 {
        if detection.is_certain() {
            return self.found(grid);
        }
        let grid = self.prior(grid);
        let landings = self.landings();
        let w: f64 = grid
            .weights()
            .iter()
            .enumerate()
            .filter(|&(i, _)| self.is_searched(i))
            .map(|(i, &w)| {
                let passes = (landings[i] + u32::from(spawn == Some(i))).max(1);
                w as f64 * detection.detected_share(passes)
            })
            .sum();
        w / grid.total_weight()
    }

    /// A stable hash of the searched set alone.
    pub fn searched_hash(&self) -> u64 {
        swarm_proto::Fingerprint::default()
            .field("searched", &self.bitset)
            .finish()
    }

    /// A stable hash of the whole map: searched set, every counter, and the layer's rank.
    pub fn hash(&self) -> u64 {
        let mut f = swarm_proto::Fingerprint::default().field("searched", &self.bitset);
        if let Some(l) = &self.layer {
            let (v, h) = l.rank();
            f = f.field("layer", &[v.to_le_bytes(), h.to_le_bytes()].concat());
        }
        for (d, c) in &self.counts {
            f = f.field("drone", &d.to_le_bytes());
            for (&i, &n) in c {
                f = f.bytes(&i.to_le_bytes()).bytes(&n.to_le_bytes());
            }
        }
        f.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// An operation a message can carry.
    #[derive(Clone, Debug)]
    enum Op {
        Visit(DroneId, u32, u32),
        Mark(u32),
        /// An operator update: its version, and which of a few clues (same versions may differ).
        Layer(u64, u16),
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            (0u16..4, 0u32..20, 1u32..5).prop_map(|(d, c, n)| Op::Visit(d, c, n)),
            (0u32..20).prop_map(Op::Mark),
            (1u64..4, 0u16..3).prop_map(|(v, k)| Op::Layer(v, k)),
        ]
    }

    fn layer(version: u64, k: u16) -> MapLayer {
        let g = Grid::new(20, 1, vec![1.0; 20]).expect("grid");
        let clue = swarm_proto::Clue {
            x: k * 5,
            y: 0,
            radius: 1,
            weight: 2.0 + f32::from(k),
        };
        let u = swarm_proto::MapUpdate {
            version,
            layer: swarm_proto::Layer::Clues(vec![clue]),
            signature: vec![],
        };
        MapLayer::new(&g, u).expect("layer")
    }

    fn build(ops: &[Op]) -> MergedMap {
        let mut m = MergedMap::new(20);
        for o in ops {
            match *o {
                Op::Visit(d, cell, count) => {
                    m.merge_visit(d, Visit { cell, count });
                }
                Op::Mark(c) => {
                    m.mark(c as usize);
                }
                Op::Layer(v, k) => {
                    m.merge_layer(&layer(v, k));
                }
            }
        }
        m
    }

    proptest! {
        /// The marking log holds every searched cell once, in the order marked; the total landings
        /// are the drones' landings summed; and two maps built in different orders stay equal, the
        /// log's order aside.
        #[test]
        fn the_marking_log_and_landings_total_follow_the_map(
            ops in proptest::collection::vec(op(), 0..40),
        ) {
            let m = build(&ops);
            let mut log = m.marked_since(0).to_vec();
            prop_assert_eq!(log.len(), m.searched_count() as usize);
            let first_marks: Vec<u32> = ops.iter().filter_map(|o| match *o {
                Op::Visit(_, c, _) | Op::Mark(c) => Some(c),
                Op::Layer(..) => None,
            }).fold(Vec::new(), |mut seen, c| {
                if !seen.contains(&c) {
                    seen.push(c);
                }
                seen
            });
            prop_assert_eq!(&log, &first_marks);
            log.sort_unstable();
            let searched: Vec<u32> = (0..20).filter(|&i| m.is_searched(i as usize)).collect();
            prop_assert_eq!(log, searched);
            let k = ops.len() / 2;
            prop_assert_eq!(m.marked_since(k), &m.marked_since(0)[k.min(m.marked_since(0).len())..]);
            let sum: u64 = m.landings_by_drone().map(|(_, n)| n).sum();
            prop_assert_eq!(m.total_landings(), sum);
            let mut reversed = ops.clone();
            reversed.reverse();
            prop_assert_eq!(merged(&build(&reversed), &m), merged(&m, &build(&reversed)));
        }

        /// A drone's counters hash agrees between two maps just when its counters do, whatever order
        /// they were learnt in (the small ranges make equal counters common).
        #[test]
        fn the_counters_hash_follows_the_counters(
            a in proptest::collection::vec(op(), 0..12),
            b in proptest::collection::vec(op(), 0..12),
        ) {
            let (x, y) = (build(&a), build(&b));
            let mut reversed = a.clone();
            reversed.reverse();
            let x_reversed = build(&reversed);
            for d in 0..4 {
                prop_assert_eq!(x.counters_hash(d), x_reversed.counters_hash(d));
                let same = x.counts_of(d) == y.counts_of(d);
                prop_assert_eq!(x.counters_hash(d) == y.counters_hash(d), same);
            }
            // The bucket hashes are the sums of their drones' words, kept as counters grew.
            for (k, &h) in x.bucket_hashes().iter().enumerate() {
                let sum = x
                    .landings_by_drone()
                    .filter(|&(d, _)| swarm_proto::summary_bucket(d) == k)
                    .fold(0u64, |s, (d, _)| s.wrapping_add(swarm_proto::drone_word(d, x.counters_hash(d))));
                prop_assert_eq!(h, sum);
            }
            prop_assert_eq!(x.bucket_hashes() == y.bucket_hashes(), x.drone_counts() == y.drone_counts());
        }
    }

    #[test]
    fn the_highest_version_wins_and_ties_go_by_content() {
        let g = Grid::new(20, 1, vec![1.0; 20]).expect("grid");
        let mut m = MergedMap::new(20);
        assert_eq!(m.prior(&g), &g);
        assert!(m.merge_layer(&layer(2, 0)));
        assert!(!m.merge_layer(&layer(1, 2)), "an older version loses");
        assert!(
            !m.merge_layer(&layer(2, 0)),
            "the same update changes nothing"
        );
        assert_eq!(m.prior(&g).weights()[0], 2.0);
        // Same version, other content: the greater content hash wins, whichever arrives first.
        let (a, b) = (layer(3, 1), layer(3, 2));
        let winner = if a.rank() > b.rank() { &a } else { &b };
        let (mut x, mut y) = (m.clone(), m.clone());
        x.merge_layer(&a);
        x.merge_layer(&b);
        y.merge_layer(&b);
        y.merge_layer(&a);
        assert_eq!(x.layer(), Some(winner));
        assert_eq!(x, y);
        assert_eq!(x.hash(), y.hash());
        assert_ne!(x.hash(), MergedMap::new(20).hash());
        // The found share is a share of the updated prior's mass: cell 5 weighs 3 of 26 (cells 4-6 tripled).
        let mut z = MergedMap::new(20);
        z.mark(5);
        z.merge_layer(&layer(1, 1));
        assert!((z.found(&g) - 3.0 / 26.0).abs() < 1e-9);
    }

    fn merged(a: &MergedMap, b: &MergedMap) -> MergedMap {
        let mut m = a.clone();
        m.merge(b);
        m
    }

    #[test]
    fn landings_sum_the_drones_counters() {
        let g = Grid::new(3, 1, vec![5.0, 0.0, 2.0]).expect("grid");
        let mut m = MergedMap::new(3);
        assert_eq!(m.land(1, 0), 1);
        assert_eq!(m.land(1, 0), 2);
        m.merge_visit(2, Visit { cell: 0, count: 1 });
        m.mark(1);
        assert_eq!(m.landings(), vec![3, 0, 0]);
        assert_eq!(
            (m.landings_of(1), m.landings_of(2), m.landings_of(3)),
            (2, 1, 0)
        );
        assert_eq!(m.visits(1), 1, "searched from a digest: one visit");
        assert!((m.found(&g) - 5.0 / 7.0).abs() < 1e-9);
        assert_eq!(m.visits(0), 3);
        let half = Detection::new(0.5).expect("pod");
        // Cell 0: three passes leave 1/8 of its 5; cell 1 (no weight) adds nothing.
        assert!((m.pos(&g, half, None) - 5.0 * 0.875 / 7.0).abs() < 1e-9);
        // The spawn counts one pass: cell 2 half found.
        m.mark(2);
        assert!((m.pos(&g, half, Some(2)) - (5.0 * 0.875 + 1.0) / 7.0).abs() < 1e-9);
        assert_eq!(m.pos(&g, Detection::CERTAIN, Some(2)), m.found(&g));
        // Off-grid cells are ignored, never a panic.
        assert!(!m.merge_visit(1, Visit { cell: 99, count: 1 }));
        assert!(!m.mark(99));
    }

    #[test]
    fn bits_round_trip() {
        let mut m = MergedMap::new(11);
        m.mark(0);
        m.mark(10);
        let mut n = MergedMap::new(11);
        assert_eq!(n.merge_bits(&m.bits()), 2);
        assert_eq!(n.bits(), m.bits());
        assert_eq!(n.merge_bits(&m.bits()), 0);
    }

    proptest! {
        #[test]
        fn merge_is_commutative(a in prop::collection::vec(op(), 0..30), b in prop::collection::vec(op(), 0..30)) {
            let (a, b) = (build(&a), build(&b));
            prop_assert_eq!(merged(&a, &b), merged(&b, &a));
        }

        #[test]
        fn merge_is_associative(a in prop::collection::vec(op(), 0..20), b in prop::collection::vec(op(), 0..20), c in prop::collection::vec(op(), 0..20)) {
            let (a, b, c) = (build(&a), build(&b), build(&c));
            prop_assert_eq!(merged(&merged(&a, &b), &c), merged(&a, &merged(&b, &c)));
        }

        #[test]
        fn kept_sums_are_the_counters_summed(a in prop::collection::vec(op(), 0..30), b in prop::collection::vec(op(), 0..30)) {
            let m = merged(&build(&a), &build(&b));
            let mut sums = vec![0u32; m.len()];
            for d in m.drone_counts() {
                prop_assert_eq!(m.landings_of(d.drone), d.visits.iter().map(|v| u64::from(v.count)).sum::<u64>());
                for v in d.visits {
                    prop_assert!(v.count > 0, "only non-zero counters are kept");
                    prop_assert_eq!(m.count(d.drone, v.cell as usize), v.count);
                    sums[v.cell as usize] += v.count;
                }
            }
            prop_assert_eq!(m.landings(), &sums[..]);
            for (i, &n) in sums.iter().enumerate() {
                prop_assert_eq!(m.visits(i), if m.is_searched(i) { n.max(1) } else { 0 });
            }
        }

        #[test]
        fn merging_bits_marks_exactly_the_new_cells(ops in prop::collection::vec(op(), 0..30), bits in prop::collection::vec(any::<u8>(), 3)) {
            let before = build(&ops);
            let mut m = before.clone();
            let new = m.merge_bits(&bits);
            let bit = |i: usize| bits[i / 8] & (1 << (i % 8)) != 0;
            let fresh = (0..20).filter(|&i| bit(i) && !before.is_searched(i)).count();
            prop_assert_eq!(new as usize, fresh);
            for i in 0..20 {
                prop_assert_eq!(m.is_searched(i), before.is_searched(i) || bit(i));
            }
            // Bits past the last cell (20 of 24) are padding: never marked, never kept.
            prop_assert_eq!(m.bits()[2] >> 4, 0);
            prop_assert_eq!(m.searched_count() as usize, (0..20).filter(|&i| m.is_searched(i)).count());
        }

        #[test]
        fn merge_is_idempotent(a in prop::collection::vec(op(), 0..30)) {
            let a = build(&a);
            prop_assert_eq!(merged(&a, &a), a);
        }

        #[test]
        fn any_delivery_order_gives_the_same_map(ops in prop::collection::vec(op(), 0..40), seed: u64) {
            let mut shuffled = ops.clone();
            // A deterministic shuffle, plus every message delivered twice.
            let mut s = seed | 1;
            for i in (1..shuffled.len()).rev() {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                shuffled.swap(i, (s % (i as u64 + 1)) as usize);
            }
            shuffled.extend(ops.iter().cloned());
            let (x, y) = (build(&ops), build(&shuffled));
            prop_assert_eq!(x.hash(), y.hash());
            prop_assert_eq!(x, y);
        }
    }
}

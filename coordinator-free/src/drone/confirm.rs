//! Whether a peer's snapshot carried exactly this drone's map, found without rebuilding that map.
//!
//! The stopping rule (`stop.rs`) needs, for every snapshot a done drone hears, whether it held exactly
//! the receiver's map, counters included. Rebuilding the peer's map for that allocated a dense counter
//! array per drone (64 KiB per drone on 128 x 128: 8 MB per snapshot at 128 drones), compared it cell by
//! cell and hashed it, for each of the N - 1 peers' snapshots of every tick of the confirmation: O(N^2
//! x cells) per drone. At 128 drones on 2 cores that work outlasted the node's 60 s cap, and every drone
//! left by the cap although the maps were identical (docs/benchmarks.md, session 8). The snapshot is
//! merged first, so the receiver's map holds at least all of it, counter by counter (merging is a
//! pointwise max): the two are equal exactly when every count agrees in total. That costs one pass
//! over the snapshot's entries.

use swarm_proto::{DroneCounts, DroneId, Snapshot};

use super::DroneCore;
use crate::merged_map::MergedMap;

/// Where a drone's map stands in its own history: its searched cells, its landings summed over every
/// drone, and its layer's rank. A map only grows (a cell marked, a counter raised, a layer outranked)
/// and each growth raises one of these, so one drone's map at two moments with the same mark is the
/// same map: the mark stands in for [`MergedMap::hash`] without a pass over every counter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct MapMark {
    searched: u32,
    landings: u64,
    layer: Option<(u64, u64)>,
}

impl MapMark {
    /// The mark of `map` as it is now.
    pub(super) fn of(map: &MergedMap) -> Self {
        MapMark {
            searched: map.searched_count(),
            landings: map.total_landings(),
            layer: map.layer().map(|l| l.rank()),
        }
    }
}

impl DroneCore {
    /// The mark of this drone's map now (see [`MapMark`]).
    pub(super) fn map_mark(&self) -> MapMark {
        MapMark::of(&self.map)
    }

    /// Whether snapshot `s`, already merged into this drone's map, carried exactly that map (see
    /// [`carries_exactly`]).
    pub(super) fn snapshot_is_my_map(&self, s: &Snapshot, layer: Option<(u64, u64)>) -> bool {
        carries_exactly(&self.map, s, layer)
    }
}

/// Whether snapshot `s`, already merged into `map`, carried exactly that map, counters included; `layer`
/// is the rank of the snapshot's update if it held a valid one. What a snapshot carries is in the map
/// now, so the two are equal when they agree on the searched count, the layer and each drone's
/// landings. An honest snapshot lists drones and cells in increasing order, each once
/// (`MergedMap::drone_counts`); one that does not is compared the slow way, whole.
pub(super) fn carries_exactly(map: &MergedMap, s: &Snapshot, layer: Option<(u64, u64)>) -> bool {
    if map.layer().map(|l| l.rank()) != layer {
        return false;
    }
    let Some(sums) = ordered_landings(&s.counts, map.len()) else {
        let mut peer = MergedMap::new(map.len());
        peer.merge_bits(&s.bits);
        for d in &s.counts {
            for &v in &d.visits {
                peer.merge_visit(d.drone, v);
            }
        }
        if let Some(l) = map.layer() {
            peer.merge_layer(l);
        }
        return peer == *map;
    };
    let set = |i: usize| s.bits.get(i / 8).is_some_and(|b| b & (1 << (i % 8)) != 0);
    // A cell a counter names is searched even if the bits miss it (honest bits never do).
    let mut extra: Vec<usize> = s
        .counts
        .iter()
        .flat_map(|d| d.visits.iter())
        .filter(|v| v.count > 0 && (v.cell as usize) < map.len() && !set(v.cell as usize))
        .map(|v| v.cell as usize)
        .collect();
    extra.sort_unstable();
    extra.dedup();
    let searched = (0..map.len()).filter(|&i| set(i)).count() + extra.len();
    searched == map.searched_count() as usize && sums.into_iter().eq(map.landings_by_drone())
}

/// Each drone's landings in `counts` on a map of `cells` cells (drones with none left out), if drones
/// and each drone's cells come in strictly increasing order; `None` otherwise (entries repeated or out
/// of order).
fn ordered_landings(counts: &[DroneCounts], cells: usize) -> Option<Vec<(DroneId, u64)>> {
    let drones_ordered = counts.windows(2).all(|w| w[0].drone < w[1].drone);
    let cells_ordered = counts
        .iter()
        .all(|d| d.visits.windows(2).all(|w| w[0].cell < w[1].cell));
    if !(drones_ordered && cells_ordered) {
        return None;
    }
    let landings = |d: &DroneCounts| -> u64 {
        d.visits
            .iter()
            .filter(|v| (v.cell as usize) < cells)
            .map(|v| u64::from(v.count))
            .sum()
    };
    Some(
        counts
            .iter()
            .map(|d| (d.drone, landings(d)))
            .filter(|&(_, n)| n > 0)
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use swarm_proto::Visit;

    const CELLS: usize = 24;

    /// A map from landings (drone, cell, count) and marked cells.
    fn map(visits: &[(u16, u32, u32)], marks: &[u32]) -> MergedMap {
        let mut m = MergedMap::new(CELLS);
        for &(d, cell, count) in visits {
            m.merge_visit(d, Visit { cell, count });
        }
        for &c in marks {
            m.mark(c as usize);
        }
        m
    }

    fn snapshot_of(m: &MergedMap) -> Snapshot {
        Snapshot {
            round: 0,
            bits: m.bits(),
            counts: m.drone_counts(),
            claims: vec![],
            update: None,
        }
    }

    /// The old, dense answer: the snapshot's map rebuilt and compared whole.
    fn rebuilt_equals(mine: &MergedMap, s: &Snapshot) -> bool {
        let mut peer = MergedMap::new(CELLS);
        peer.merge_bits(&s.bits);
        for d in &s.counts {
            for &v in &d.visits {
                peer.merge_visit(d.drone, v);
            }
        }
        peer == *mine
    }

    fn visits() -> impl Strategy<Value = Vec<(u16, u32, u32)>> {
        prop::collection::vec((0u16..5, 0u32..CELLS as u32, 1u32..4), 0..30)
    }

    proptest! {
        /// Merged into any map, a snapshot is found to carry exactly that map just when rebuilding it
        /// says so, whether the receiver held more, less or the same; shuffled or repeated entries
        /// (the slow path) too.
        #[test]
        fn carries_exactly_agrees_with_the_rebuilt_map(
            peer_visits in visits(),
            peer_marks in prop::collection::vec(0u32..CELLS as u32, 0..6),
            own_visits in visits(),
            own_marks in prop::collection::vec(0u32..CELLS as u32, 0..3),
            same in any::<bool>(),
            scramble in any::<bool>(),
        ) {
            let peer = map(&peer_visits, &peer_marks);
            let mut s = snapshot_of(&peer);
            if scramble && !s.counts.is_empty() {
                s.counts.reverse();
                let first = s.counts[0].clone();
                s.counts.push(first);
            }
            let mut mine = if same { MergedMap::new(CELLS) } else { map(&own_visits, &own_marks) };
            mine.merge_bits(&s.bits);
            for d in &s.counts {
                for &v in &d.visits {
                    mine.merge_visit(d.drone, v);
                }
            }
            let truth = rebuilt_equals(&mine, &s);
            prop_assert_eq!(carries_exactly(&mine, &s, None), truth);
            if same {
                prop_assert!(truth);
            }
        }

        /// Two moments of one growing map have the same mark only if the map did not change between.
        #[test]
        fn a_growing_maps_mark_changes_with_it(steps in visits(), marks in visits()) {
            let mut m = MergedMap::new(CELLS);
            let mut seen = vec![(MapMark::of(&m), m.clone())];
            for (&(d, cell, count), &(_, mark, _)) in steps.iter().zip(marks.iter().cycle()) {
                m.merge_visit(d, Visit { cell, count });
                m.mark(mark as usize);
                let now = MapMark::of(&m);
                for (mark_then, map_then) in &seen {
                    prop_assert_eq!(*mark_then == now, *map_then == m);
                }
                seen.push((now, m.clone()));
            }
        }
    }
}

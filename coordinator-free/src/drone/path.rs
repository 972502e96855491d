//! Where each peer can be: the newest position it reported, so a landing it claims must lie within the
//! moves it could have made since (one 8-neighbour step a round, so the Chebyshev distance).
//!
//! Every incarnation starts at the spawn in round 0 (its position after `r` rounds is `pos_r`, and
//! `pos_0` is the spawn), and `|pos_a - pos_b| <= |a - b|` for an honest drone whatever it does: battery
//! returns fly home step by step, rounds without a move keep the position, a rejoin neither moves nor
//! counts a round. The check uses the newest report heard, older or newer than the claim alike, so a
//! receiver that missed states (loss, delay, reorder) only checks against a looser anchor, never drops
//! an honest claim.

use std::collections::BTreeMap;

use swarm_proto::DroneId;

use crate::grid::Cell;

/// One incarnation's newest reported position: after `round` rounds it was at `pos`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Anchor {
    incarnation: u64,
    round: u32,
    pos: Cell,
}

/// The newest position heard from each peer's newest incarnation.
#[derive(Clone, Debug)]
pub(super) struct Paths {
    spawn: Cell,
    anchors: BTreeMap<DroneId, Anchor>,
}

/// Moves between two cells on the 8-neighbour grid.
pub(super) fn chebyshev(a: Cell, b: Cell) -> u32 {
    (a.x - b.x).unsigned_abs().max((a.y - b.y).unsigned_abs())
}

impl Paths {
    /// Nothing heard yet: every peer is at the spawn, round 0.
    pub(super) fn new(spawn: Cell) -> Self {
        Paths {
            spawn,
            anchors: BTreeMap::new(),
        }
    }

    /// The position to check `incarnation` of `id` against: its newest report, the spawn at round 0
    /// for an incarnation not heard yet, and none for one older than the newest heard (its path is
    /// not tracked; the growth bound still holds it).
    fn anchor(&self, id: DroneId, incarnation: u64) -> Option<(u32, Cell)> {
        match self.anchors.get(&id) {
            Some(a) if a.incarnation == incarnation => Some((a.round, a.pos)),
            Some(a) if a.incarnation > incarnation => None,
            _ => Some((0, self.spawn)),
        }
    }

    /// Whether `incarnation` of `id` can be at `cell` after `round` rounds.
    pub(super) fn reachable(&self, id: DroneId, incarnation: u64, round: u32, cell: Cell) -> bool {
        self.anchor(id, incarnation)
            .is_none_or(|(r, p)| chebyshev(p, cell) <= round.abs_diff(r))
    }

    /// Whether `round` is the round of the newest report of `incarnation` of `id` (a second position in
    /// the same round is the membership's conflict, not a flight this module bounds).
    pub(super) fn is_newest_round(&self, id: DroneId, incarnation: u64, round: u32) -> bool {
        // Only a reported position: the spawn of an incarnation not heard yet is no report.
        self.anchors
            .get(&id)
            .is_some_and(|a| a.incarnation == incarnation && a.round == round)
    }

    /// Notes an accepted report: `incarnation` of `id` at `cell` after `round` rounds.
    pub(super) fn note(&mut self, id: DroneId, incarnation: u64, round: u32, cell: Cell) {
        let newer = self.anchors.get(&id).is_none_or(|a| {
            incarnation > a.incarnation || (incarnation == a.incarnation && round >= a.round)
        });
        if newer {
            self.anchors.insert(
                id,
                Anchor {
                    incarnation,
                    round,
                    pos: cell,
                },
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn claims_are_checked_against_the_newest_report_either_side() {
        let mut p = Paths::new(Cell::new(0, 0));
        assert!(p.reachable(1, 5, 3, Cell::new(3, 2)), "from the spawn in 3");
        assert!(
            !p.reachable(1, 5, 3, Cell::new(4, 0)),
            "4 moves in 3 rounds"
        );
        p.note(1, 5, 10, Cell::new(10, 0));
        assert!(
            p.reachable(1, 5, 8, Cell::new(8, 1)),
            "a delayed claim of 2 rounds earlier"
        );
        assert!(!p.reachable(1, 5, 11, Cell::new(0, 0)));
        p.note(1, 5, 4, Cell::new(4, 0));
        assert!(
            !p.reachable(1, 5, 11, Cell::new(4, 0)),
            "an older report is no anchor"
        );
        assert!(
            p.reachable(1, 6, 1, Cell::new(1, 1)),
            "a new incarnation starts at the spawn"
        );
        p.note(1, 6, 1, Cell::new(1, 1));
        assert!(
            p.reachable(1, 5, 99, Cell::new(50, 50)),
            "the old one is not tracked"
        );
        assert!(p.is_newest_round(1, 6, 1) && !p.is_newest_round(1, 6, 2));
        assert!(
            !p.is_newest_round(2, 1, 0),
            "the spawn of one not heard yet is no report"
        );
    }
}

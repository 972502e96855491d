//! Target claims resolved without a coordinator.
//!
//! Each drone holds at most one claim. A holder's claim is a last-writer-wins register ordered by
//! (incarnation, round, kind, cell): a total order, so every drone that heard the same messages, in any
//! order, holds the same register. Within one round a drone releases its old target, claims its new one
//! and may then reach it, so the kinds sort in that order. When two live drones claim one cell, the lower
//! drone id wins, so the winner is the same everywhere; the loser re-picks. A claim counts only while its
//! holder is live (membership decides: liveliness and the lease renewed by its state messages).
//!
//! At P = 1 "Reached" is final: a reached cell is never claimable again, so a reached notice also ends
//! every other holder's claim on it. Below P = 1 a reached cell keeps remaining probability and may be
//! claimed again (docs/model.md section 13): a reached notice ends only its sender's claim, and a later
//! claim on the cell counts.

use std::collections::{BTreeMap, BTreeSet};

use swarm_proto::{CellIndex, DroneId};

use crate::detection::Detection;

/// What a claim message says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum ClaimKind {
    /// Gives the claim up.
    Release = 0,
    /// Takes the cell.
    Claim = 1,
    /// The holder landed on the cell (after claiming it in the same round, so it sorts last).
    Reached = 2,
}

/// One holder's register.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct ClaimEntry {
    /// Holder incarnation.
    pub incarnation: u64,
    /// Holder round.
    pub round: u32,
    /// What the last message said.
    pub kind: ClaimKind,
    /// The cell it was about.
    pub cell: CellIndex,
}

impl ClaimEntry {
    /// The claimed cell, if the register holds a claim.
    pub fn claimed(&self) -> Option<CellIndex> {
        (self.kind == ClaimKind::Claim).then_some(self.cell)
    }
}

/// Every holder's register and the reached cells.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Claims {
    holders: BTreeMap<DroneId, ClaimEntry>,
    reached: BTreeSet<CellIndex>,
    /// Whether a reached cell is never claimable again (P = 1).
    reached_is_final: bool,
}

impl Default for Claims {
    /// Certain detection: a reached cell is final.
    fn default() -> Self {
        Claims::under(Detection::CERTAIN)
    }
}

impl Claims {
    /// An empty table under the detection model `detection`: at P = 1 a reached cell is final, below it
    /// a reached cell may be claimed again.
    pub fn under(detection: Detection) -> Self {
        Claims {
            holders: BTreeMap::new(),
            reached: BTreeSet::new(),
            reached_is_final: detection.is_certain(),
        }
    }

    /// Applies one message; returns whether anything changed.
    pub fn apply(&mut self, holder: DroneId, entry: ClaimEntry) -> bool {
        let mut changed = false;
        if entry.kind == ClaimKind::Reached {
            changed |= self.reached.insert(entry.cell);
        }
        match self.holders.get_mut(&holder) {
            Some(e) if *e >= entry => {}
            Some(e) => {
                *e = entry;
                changed = true;
            }
            None => {
                self.holders.insert(holder, entry);
                changed = true;
            }
        }
        changed
    }

    /// Whether a cell was reached.
    pub fn is_reached(&self, cell: CellIndex) -> bool {
        self.reached.contains(&cell)
    }

    /// The current claim of `holder` (ignoring liveness); at P = 1 never a reached cell.
    pub fn claim_of(&self, holder: DroneId) -> Option<CellIndex> {
        self.holders
            .get(&holder)
            .and_then(ClaimEntry::claimed)
            .filter(|c| !(self.reached_is_final && self.reached.contains(c)))
    }

    /// Every holder's register.
    pub fn entries(&self) -> impl Iterator<Item = (DroneId, ClaimEntry)> + '_ {
        self.holders.iter().map(|(&h, &e)| (h, e))
    }

    /// The drone holding `cell`: the lowest live claimant, if any.
    pub fn winner(&self, cell: CellIndex, live: impl Fn(DroneId) -> bool) -> Option<DroneId> {
        self.holders
            .keys()
            .copied()
            .find(|&h| self.claim_of(h) == Some(cell) && live(h))
    }

    /// Cells that drone `me` must not pick: those held by live drones with a lower id (they pick first, as
    /// in the simulator's round, and win any conflict).
    pub fn taken_for(&self, me: DroneId, live: impl Fn(DroneId) -> bool) -> Vec<CellIndex> {
        self.holders
            .range(..me)
            .filter(|&(&h, _)| live(h))
            .filter_map(|(&h, _)| self.claim_of(h))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn e(incarnation: u64, round: u32, kind: ClaimKind, cell: u32) -> ClaimEntry {
        ClaimEntry {
            incarnation,
            round,
            kind,
            cell,
        }
    }

    #[test]
    fn lower_id_wins_and_reached_is_final() {
        let mut c = Claims::default();
        c.apply(5, e(1, 3, ClaimKind::Claim, 10));
        c.apply(2, e(1, 4, ClaimKind::Claim, 10));
        assert_eq!(c.winner(10, |_| true), Some(2));
        // The winner dies: the claim passes to the survivor.
        assert_eq!(c.winner(10, |h| h != 2), Some(5));
        assert_eq!(c.taken_for(5, |_| true), vec![10]);
        assert!(c.taken_for(2, |_| true).is_empty());
        // Release and re-claim within one round: the claim wins whatever the arrival order.
        c.apply(2, e(1, 5, ClaimKind::Claim, 11));
        c.apply(2, e(1, 5, ClaimKind::Release, 10));
        assert_eq!(c.claim_of(2), Some(11));
        c.apply(5, e(1, 6, ClaimKind::Reached, 10));
        assert!(c.is_reached(10));
        c.apply(7, e(1, 7, ClaimKind::Claim, 10));
        assert_eq!(c.winner(10, |_| true), None, "a reached cell is final");
        // A stale message never overrides a newer one.
        assert!(!c.apply(2, e(1, 4, ClaimKind::Claim, 3)));
        // A new incarnation overrides whatever its predecessor said.
        c.apply(2, e(2, 0, ClaimKind::Claim, 3));
        assert_eq!(c.claim_of(2), Some(3));
    }

    #[test]
    fn below_certain_detection_a_reached_cell_may_be_claimed_again() {
        let half = Detection::new(0.5).expect("pod");
        for detection in [Detection::CERTAIN, half] {
            let mut c = Claims::under(detection);
            // Drone 1 claims cell 4 and reaches it in the same round: in either arrival order the
            // reached notice, which comes after the claim, ends the claim.
            let (claim, reached) = (e(1, 3, ClaimKind::Claim, 4), e(1, 3, ClaimKind::Reached, 4));
            let mut other = c.clone();
            c.apply(1, claim);
            c.apply(1, reached);
            other.apply(1, reached);
            other.apply(1, claim);
            assert_eq!(c, other);
            assert_eq!(c.claim_of(1), None);
            // Drone 2 claims the reached cell later (a second pass): final only at P = 1.
            c.apply(2, e(1, 9, ClaimKind::Claim, 4));
            let again = (!detection.is_certain()).then_some(4);
            assert_eq!(c.claim_of(2), again, "{detection}");
            assert_eq!(c.winner(4, |_| true), again.map(|_| 2));
            assert!(c.is_reached(4));
        }
    }

    fn entry() -> impl Strategy<Value = (DroneId, ClaimEntry)> {
        (0u16..4, 0u64..2, 0u32..5, 0u8..3, 0u32..6).prop_map(|(h, i, r, k, c)| {
            let kind = [ClaimKind::Release, ClaimKind::Reached, ClaimKind::Claim][k as usize];
            (h, e(i, r, kind, c))
        })
    }

    proptest! {
        /// Two drones that heard the same claims in any order agree on every winner.
        #[test]
        fn same_winner_in_any_order(
            msgs in prop::collection::vec(entry(), 0..40), seed: u64, dead: u8, certain: bool,
        ) {
            let detection = if certain { Detection::CERTAIN } else { Detection::new(0.5).unwrap() };
            let mut a = Claims::under(detection);
            for &(h, m) in &msgs { a.apply(h, m); }
            let mut order = msgs.clone();
            let mut s = seed | 1;
            for i in (1..order.len()).rev() {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                order.swap(i, (s % (i as u64 + 1)) as usize);
            }
            let mut b = Claims::under(detection);
            for &(h, m) in order.iter().chain(&msgs) { b.apply(h, m); }
            prop_assert_eq!(&a, &b);
            let live = |h: DroneId| dead & (1 << h) == 0;
            for cell in 0..6 {
                prop_assert_eq!(a.winner(cell, live), b.winner(cell, live));
            }
            for me in 0..4 {
                prop_assert_eq!(a.taken_for(me, live), b.taken_for(me, live));
            }
        }
    }
}

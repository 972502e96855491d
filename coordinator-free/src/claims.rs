//! Target claims resolved without a coordinator.
//!
//! Each drone holds at most one claim. A holder's claim is a last-writer-wins register ordered by
//! (incarnation, round, kind, cell): a total order, so every drone that heard the same messages, in any
//! order, holds the same register. When two live drones claim one cell, the lower drone id wins, so the
//! winner is the same everywhere; the loser re-picks. A claim counts only while its holder is live
//! (membership decides: liveliness and the lease renewed by its state messages). "Reached" is final: a
//! reached cell is never claimable again.

use std::collections::{BTreeMap, BTreeSet};

use swarm_proto::{CellIndex, DroneId};

/// What a claim message says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum ClaimKind {
    /// Gives the claim up.
    Release = 0,
    /// The holder landed on the cell.
    Reached = 1,
    /// Takes the cell.
    Claim = 2,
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
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Claims {
    holders: BTreeMap<DroneId, ClaimEntry>,
    reached: BTreeSet<CellIndex>,
}

impl Claims {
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

    /// The current claim of `holder` (ignoring liveness).
    pub fn claim_of(&self, holder: DroneId) -> Option<CellIndex> {
        self.holders
            .get(&holder)
            .and_then(ClaimEntry::claimed)
            .filter(|c| !self.reached.contains(c))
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

    fn entry() -> impl Strategy<Value = (DroneId, ClaimEntry)> {
        (0u16..4, 0u64..2, 0u32..5, 0u8..3, 0u32..6).prop_map(|(h, i, r, k, c)| {
            let kind = [ClaimKind::Release, ClaimKind::Reached, ClaimKind::Claim][k as usize];
            (h, e(i, r, kind, c))
        })
    }

    proptest! {
        /// Two drones that heard the same claims in any order agree on every winner.
        #[test]
        fn same_winner_in_any_order(msgs in prop::collection::vec(entry(), 0..40), seed: u64, dead: u8) {
            let mut a = Claims::default();
            for &(h, m) in &msgs { a.apply(h, m); }
            let mut order = msgs.clone();
            let mut s = seed | 1;
            for i in (1..order.len()).rev() {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                order.swap(i, (s % (i as u64 + 1)) as usize);
            }
            let mut b = Claims::default();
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

//! Best-first claims: a joint assignment over every drone heard, not a queue in id order.
//!
//! In id order drone 0 takes its best cell even when drone 5 stands next to it and drone 0 is far
//! away. Here every searching drone proposes its best open cell, and the drone whose proposal scores
//! highest of all (mass / (distance + 1)^e) claims it and reserves its bundle; the others propose again
//! where their cell was taken. That is the sequential greedy assignment decentralised auctions (CBBA)
//! converge to, computed by every drone from the same map and positions instead of by messages.
//!
//! Proposals are kept and only recomputed when their cell closed: cells only ever leave the open set, so
//! a best cell still open is still best, and the answer equals recomputing every drone's proposal at
//! every step (a property test checks it) for about one search per drone.

use super::bundle::{Board, BundleRule, Claimant, Slot, first_best};
use crate::grid::Cell;

/// The targets of `claimants` (returned in their order) under the best-first rule: drones that
/// announced a target hold it, drones out claim nothing, the searching drones claim best score
/// first (ties: the earlier claimant, then the lower cell index), and drones left with nothing open
/// fall back, in order, to the best cell on another drone's path.
pub(super) fn claim(
    board: &mut Board<'_>,
    rule: BundleRule,
    claimants: impl IntoIterator<Item = Claimant>,
    targets: &mut Vec<Option<Cell>>,
) {
    targets.clear();
    let grid = board.grid;
    let mut pending: Vec<Pending> = Vec::new();
    for (k, c) in claimants.into_iter().enumerate() {
        targets.push(None);
        match c {
            Claimant::At(pos) => pending.push(Pending {
                k,
                pos,
                proposal: None,
            }),
            Claimant::Announced(Some(t)) if grid.contains(t) => {
                board.reserve(rule, grid.index(t), t);
                targets[k] = Some(t);
            }
            Claimant::Announced(_) | Claimant::Out => {}
        }
    }
    for p in &mut pending {
        p.proposal = board.best_open(p.pos);
    }
    while let Some(j) = best_proposal(&pending) {
        let Pending { k, pos, proposal } = pending[j];
        let Some((_, cell)) = proposal else { break };
        if board.slots[cell] == Slot::Open {
            board.reserve(rule, cell, pos);
            targets[k] = Some(grid.cell(cell));
            pending.remove(j);
        } else {
            pending[j].proposal = board.best_open(pos);
        }
    }
    // Nothing open is left for these: they share out the reserved paths in claim order.
    for Pending { k, pos, .. } in pending {
        if let Some(t) = board.best_path_cell(pos) {
            board.reserve(rule, t, pos);
            targets[k] = Some(grid.cell(t));
        }
    }
}

/// A searching drone not assigned yet.
#[derive(Clone, Copy)]
struct Pending {
    /// Its place in the claim order.
    k: usize,
    /// Where it stands.
    pos: Cell,
    /// Its best open cell when last searched, with that cell's score.
    proposal: Option<(f32, usize)>,
}

/// The pending drone whose proposal scores highest (the first one on ties), if any proposes a cell.
fn best_proposal(pending: &[Pending]) -> Option<usize> {
    first_best(
        pending
            .iter()
            .enumerate()
            .filter_map(|(j, p)| p.proposal.map(|(s, _)| (s, j))),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;
    use crate::guidance::TargetScorer;
    use crate::plan::test_scene::scene;
    use crate::plan::{ClaimOrder, claim_bundles};
    use proptest::prelude::*;

    /// The assignment recomputed from scratch at every step: each unassigned drone's best open cell
    /// by scoring every candidate, the best of those claimed (ties: first drone, lowest cell).
    fn naive(rule: BundleRule, g: &Grid, cands: &[u32], order: &[Cell]) -> Vec<Option<Cell>> {
        let scorer = TargetScorer::with_exponent(g, 2.0);
        let mut board = Board::new(g, &scorer, g.weights(), cands, false);
        let mut out = vec![None; order.len()];
        let mut left: Vec<usize> = (0..order.len()).collect();
        loop {
            let mut best: Option<(f32, usize, usize)> = None;
            for (j, &k) in left.iter().enumerate() {
                for &i in cands {
                    let i = i as usize;
                    if board.slots[i] != Slot::Open {
                        continue;
                    }
                    let d = g.cell(i).chebyshev(order[k]) as usize;
                    let s = scorer.score(g.weights()[i], d);
                    if best.is_none_or(|(bs, _, _)| s > bs) {
                        best = Some((s, i, j));
                    }
                }
            }
            let Some((_, i, j)) = best else { break };
            let k = left.remove(j);
            board.reserve(rule, i, order[k]);
            out[k] = Some(g.cell(i));
        }
        for k in left {
            if let Some(t) = board.best_path_cell(order[k]) {
                board.reserve(rule, t, order[k]);
                out[k] = Some(g.cell(t));
            }
        }
        out
    }

    fn best_first(len: usize) -> BundleRule {
        BundleRule {
            length: len,
            reach: 1,
            order: ClaimOrder::BestFirst,
        }
    }

    proptest! {
        /// Keeping proposals until their cell closes gives the from-scratch assignment, ties included.
        #[test]
        fn kept_proposals_give_the_recomputed_assignment((g, cands, order) in scene(), len in 1usize..5) {
            let scorer = TargetScorer::with_exponent(&g, 2.0);
            let rule = best_first(len);
            let mut t = Vec::new();
            let claimants = order.iter().map(|&p| Claimant::At(p));
            claim_bundles(rule, &scorer, &g, g.weights(), &cands, false, claimants, &mut t);
            prop_assert_eq!(t, naive(rule, &g, &cands, &order));
        }

        /// No two drones get one target, every drone gets one while cells are open, and the best pair
        /// of all is assigned.
        #[test]
        fn targets_are_distinct_and_claimed_best_first((g, cands, order) in scene()) {
            let scorer = TargetScorer::with_exponent(&g, 2.0);
            let mut t = Vec::new();
            let claimants = order.iter().map(|&p| Claimant::At(p));
            claim_bundles(best_first(1), &scorer, &g, g.weights(), &cands, false, claimants, &mut t);
            let got: Vec<Cell> = t.iter().flatten().copied().collect();
            prop_assert_eq!(got.len(), order.len().min(cands.len()));
            let mut dedup = got.clone();
            dedup.sort_unstable();
            dedup.dedup();
            prop_assert_eq!(dedup.len(), got.len());
            // The best-scoring (drone, cell) pair of all is always assigned, whatever the drone's id.
            let best = order.iter().enumerate().flat_map(|(k, &p)| {
                cands.iter().map(move |&i| (k, p, i as usize))
            }).map(|(k, p, i)| (scorer.score(g.weights()[i], g.cell(i).chebyshev(p) as usize), k, i))
              .fold(None, |b: Option<(f32, usize, usize)>, x| if b.is_none_or(|b| x.0 > b.0) { Some(x) } else { b });
            if let Some((_, k, i)) = best {
                prop_assert_eq!(t[k], Some(g.cell(i)));
            }
        }
    }

    #[test]
    fn the_nearer_drone_takes_the_cell_whatever_its_id() {
        // One heavy cell at the east end: drone 0 stands mid-way, drone 1 next to it.
        let mut w = vec![0.0; 20];
        w[19] = 9.0;
        w[0] = 1.0;
        let g = Grid::new(20, 1, w).expect("grid");
        let scorer = TargetScorer::with_exponent(&g, 2.0);
        let cands: Vec<u32> = vec![0, 19];
        let (far, near) = (
            Claimant::At(Cell::new(10, 0)),
            Claimant::At(Cell::new(18, 0)),
        );
        let mut t = Vec::new();
        let ids = BundleRule {
            order: ClaimOrder::Ids,
            ..best_first(1)
        };
        claim_bundles(
            ids,
            &scorer,
            &g,
            g.weights(),
            &cands,
            false,
            [far, near],
            &mut t,
        );
        assert_eq!(t, vec![Some(Cell::new(19, 0)), Some(Cell::new(0, 0))]);
        claim_bundles(
            best_first(1),
            &scorer,
            &g,
            g.weights(),
            &cands,
            false,
            [far, near],
            &mut t,
        );
        assert_eq!(t, vec![Some(Cell::new(0, 0)), Some(Cell::new(19, 0))]);
        // An announced claim holds its cell; a drone out claims nothing.
        let held = Claimant::Announced(Some(Cell::new(19, 0)));
        claim_bundles(
            best_first(1),
            &scorer,
            &g,
            g.weights(),
            &cands,
            false,
            [Claimant::Out, near, held],
            &mut t,
        );
        assert_eq!(t, vec![None, Some(Cell::new(0, 0)), Some(Cell::new(19, 0))]);
    }
}

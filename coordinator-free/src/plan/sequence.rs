//! Sequenced claims: every drone plans several targets ahead, each target going to the drone that
//! arrives at it best, so a patch is shared out among the drones near it and the rest fly on early.
//!
//! Best-first claims give every drone one target, so sixteen drones standing at one patch all take its
//! nearest cells and then fly on together. Here each drone builds a sequence of up to `length` targets
//! (its plan for the next rounds), and the joint plan is built best first. Each drone proposes its next
//! target: the open cell with the best mass / (distance + 1)^e from the end of its sequence so far (the
//! one-target claim rule, from there). Of all proposals, the one that scores best by its *arrival*,
//! mass / (moves + 1)^e with the moves counted from the drone along its sequence, is appended. A drone
//! with a short sequence arrives early, so it wins the cells near it; a drone whose sequence already
//! fills the near patch is beaten there and leaves the far mass to drones with nothing planned. That is
//! the greedy sequential bundle construction of auctions such as CBBA, computed by every drone from the
//! same map and positions. Only the first target of each sequence is claimed this round; the rest are
//! reserved as path cells (claimed only when nothing is open), and the plan is rebuilt every round from
//! the map as it then stands.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::bundle::{Board, BundleRule, Claimant, Slot};
use crate::grid::Cell;

/// The targets of `claimants` (returned in their order) under the sequenced rule: drones that
/// announced a target hold it, drones out claim nothing, the searching drones build their sequences
/// of `rule.length` targets best first (ties: the earlier claimant, then the lower cell index), and
/// drones left with nothing open fall back, in order, to the best cell of another drone's sequence.
/// With `stop_at`, it returns as soon as that claimant's target is known (later ones stay `None`).
pub(super) fn claim(
    board: &mut Board<'_>,
    rule: BundleRule,
    claimants: impl IntoIterator<Item = Claimant>,
    stop_at: Option<usize>,
    targets: &mut Vec<Option<Cell>>,
) {
    targets.clear();
    let grid = board.grid;
    let mut plans: Vec<Plan> = Vec::new();
    for (k, c) in claimants.into_iter().enumerate() {
        targets.push(None);
        match c {
            Claimant::At(pos) => plans.push(Plan {
                k,
                pos,
                end: pos,
                moves: 0,
                planned: 0,
                proposal: None,
            }),
            Claimant::Announced(Some(t)) if grid.contains(t) => {
                board.slots[grid.index(t)] = Slot::Closed;
                targets[k] = Some(t);
            }
            Claimant::Announced(_) | Claimant::Out => {}
        }
    }
    if stop_at.is_some_and(|m| targets.get(m).is_some_and(Option::is_some)) {
        return;
    }
    let length = rule.length.max(1);
    let mut open = BestOpen::default();
    for p in &mut plans {
        p.proposal = open.propose(board, p);
    }
    let mut queue: BinaryHeap<Queued> = plans
        .iter()
        .enumerate()
        .filter_map(|(j, p)| p.proposal.map(|(score, _)| Queued { score, j }))
        .collect();
    while let Some(Queued { j, .. }) = queue.pop() {
        let mut p = plans[j];
        let Some((_, cell)) = p.proposal else { break };
        if board.slots[cell] == Slot::Open {
            open.forget();
            let c = grid.cell(cell);
            // The first target is this round's claim; later ones are reserved as path cells.
            if p.planned == 0 {
                board.slots[cell] = Slot::Closed;
                targets[p.k] = Some(c);
                if stop_at == Some(p.k) {
                    return;
                }
            } else {
                board.slots[cell] = Slot::Path;
            }
            p.moves += p.end.chebyshev(c) as usize;
            p.end = c;
            p.planned += 1;
        }
        p.proposal = if p.planned < length {
            open.propose(board, &p)
        } else {
            None
        };
        if let Some((score, _)) = p.proposal {
            queue.push(Queued { score, j });
        }
        plans[j] = p;
    }
    // Nothing open was left for these: they share out the other drones' sequences in claim order.
    for p in plans.iter().filter(|p| p.planned == 0) {
        if let Some(t) = board.best_path_cell(p.pos) {
            board.slots[t] = Slot::Closed;
            targets[p.k] = Some(grid.cell(t));
        }
    }
}

/// A searching drone's sequence as built so far.
#[derive(Clone, Copy)]
struct Plan {
    /// Its place in the claim order.
    k: usize,
    /// Where it stands.
    pos: Cell,
    /// Its last planned target (where it stands while nothing is planned).
    end: Cell,
    /// Moves from `pos` to `end` along the sequence.
    moves: usize,
    /// Targets planned.
    planned: usize,
    /// Its next target with the target's score on arrival, when last searched.
    proposal: Option<(f32, usize)>,
}

/// A plan's current proposal in the queue of proposals: the best score first, the earlier plan on ties
/// (as a scan in claim order keeping the first best would pick). Each plan has one entry at most, the
/// one for its current proposal, so the entry popped is always current; a proposal whose cell was taken
/// since is popped with the score it had, and then recomputed.
struct Queued {
    score: f32,
    j: usize,
}

impl Ord for Queued {
    fn cmp(&self, other: &Self) -> Ordering {
        // Scores are finite and non-negative (mass over a positive power), so the total order is `>`'s.
        self.score
            .total_cmp(&other.score)
            .then_with(|| other.j.cmp(&self.j))
    }
}

impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl PartialEq for Queued {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Queued {}

/// The best open cell from the cell last asked about, until the board changes. Drones that stand
/// together (every drone at a mission's first round) propose from one cell: when one of them takes
/// the cell they all proposed, each of the others recomputes its proposal from the same cell and
/// board, and this answers all but the first at once.
#[derive(Default)]
struct BestOpen {
    last: Option<(Cell, Option<(f32, usize)>)>,
}

impl BestOpen {
    /// `p`'s next target: the best open cell from the end of its sequence (the one-target rule, whose
    /// pruned search stays cheap), scored by when `p` would arrive there.
    fn propose(&mut self, board: &Board<'_>, p: &Plan) -> Option<(f32, usize)> {
        let best = match self.last {
            Some((from, best)) if from == p.end => best,
            _ => {
                let best = board.best_open(p.end);
                self.last = Some((p.end, best));
                best
            }
        };
        let (_, i) = best?;
        let arrival = p.moves + p.end.chebyshev(board.grid.cell(i)) as usize;
        Some((board.scorer.score_on_arrival(board.mass_of(i), arrival), i))
    }

    /// The board changed: what was best may be taken.
    fn forget(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;
    use crate::guidance::TargetScorer;
    use crate::plan::bundle::first_best;
    use crate::plan::test_scene::scene;
    use crate::plan::{ClaimOrder, claim_bundles};
    use proptest::prelude::*;

    fn rule(order: ClaimOrder, length: usize) -> BundleRule {
        BundleRule {
            length,
            reach: 1,
            order,
        }
    }

    fn targets(r: BundleRule, g: &Grid, cands: &[u32], order: &[Cell]) -> Vec<Option<Cell>> {
        let scorer = TargetScorer::with_exponent(g, 1.5);
        let mut t = Vec::new();
        let claimants = order.iter().map(|&p| Claimant::At(p));
        claim_bundles(r, &scorer, g, g.weights(), cands, false, claimants, &mut t);
        t
    }

    /// The claim loop as it was before the queue: every step scans all plans for the best proposal
    /// (the first best in claim order) and recomputes a proposal from scratch. What `claim` must equal.
    fn scanned(r: BundleRule, g: &Grid, cands: &[u32], order: &[Cell]) -> Vec<Option<Cell>> {
        let scorer = TargetScorer::with_exponent(g, 1.5);
        let mut board = Board::new(g, &scorer, g.weights(), cands, false);
        let fresh = |board: &Board<'_>, p: &Plan| BestOpen::default().propose(board, p);
        let mut plans: Vec<Plan> = (order.iter().enumerate())
            .map(|(k, &pos)| Plan {
                k,
                pos,
                end: pos,
                moves: 0,
                planned: 0,
                proposal: None,
            })
            .collect();
        for p in &mut plans {
            p.proposal = fresh(&board, p);
        }
        let mut targets = vec![None; order.len()];
        let scores = |plans: &[Plan]| {
            let v: Vec<_> = (plans.iter().enumerate())
                .filter_map(|(j, p)| p.proposal.map(|(s, _)| (s, j)))
                .collect();
            v
        };
        while let Some(j) = first_best(scores(&plans).into_iter()) {
            let mut p = plans[j];
            let Some((_, cell)) = p.proposal else { break };
            if board.slots[cell] == Slot::Open {
                let c = g.cell(cell);
                if p.planned == 0 {
                    board.slots[cell] = Slot::Closed;
                    targets[p.k] = Some(c);
                } else {
                    board.slots[cell] = Slot::Path;
                }
                p.moves += p.end.chebyshev(c) as usize;
                p.end = c;
                p.planned += 1;
            }
            p.proposal = (p.planned < r.length).then(|| fresh(&board, &p)).flatten();
            plans[j] = p;
        }
        for p in plans.iter().filter(|p| p.planned == 0) {
            if let Some(t) = board.best_path_cell(p.pos) {
                board.slots[t] = Slot::Closed;
                targets[p.k] = Some(g.cell(t));
            }
        }
        targets
    }

    proptest! {
        /// The queue of proposals and the reuse of the last best open cell change nothing: the plan is
        /// the one a scan of every proposal at every step builds, for drones spread out or stacked on
        /// a few cells (as at a mission's start).
        #[test]
        fn the_queue_builds_the_scanned_plan(
            (g, cands, order) in scene(), len in 1usize..5, stack in 1usize..4, extra in 0usize..40,
        ) {
            let r = rule(ClaimOrder::Sequenced, len);
            let mut stacked: Vec<Cell> = (0..order.len() + extra).map(|i| order[i % stack.min(order.len())]).collect();
            stacked.extend(&order);
            for o in [&order, &stacked] {
                prop_assert_eq!(targets(r, &g, &cands, o), scanned(r, &g, &cands, o));
            }
        }

        /// A one-target sequence is best-first's one-cell claim, ties included.
        #[test]
        fn one_target_sequences_are_best_first_claims((g, cands, order) in scene()) {
            prop_assert_eq!(
                targets(rule(ClaimOrder::Sequenced, 1), &g, &cands, &order),
                targets(rule(ClaimOrder::BestFirst, 1), &g, &cands, &order)
            );
        }

        /// A drone's own target, computed with the early stop, is the one the whole plan gives it.
        #[test]
        fn the_early_stop_gives_each_drone_its_target((g, cands, order) in scene(), len in 1usize..6) {
            let r = rule(ClaimOrder::Sequenced, len);
            let all = targets(r, &g, &cands, &order);
            let scorer = TargetScorer::with_exponent(&g, 1.5);
            for (mine, want) in all.iter().enumerate() {
                let claimants = order.iter().map(|&p| Claimant::At(p));
                let got = crate::plan::bundle::claim_bundle_of(r, &scorer, &g, g.weights(), &cands, false, claimants, mine);
                prop_assert_eq!(got, *want);
            }
        }

        /// Below P = 1 (every positive cell a candidate, searched ones scored by what a pass at P = 0.7
        /// left, no drone claiming its own cell) the early stop still gives each drone the whole plan's
        /// target, and no drone is sent to the cell it stands on.
        #[test]
        fn the_early_stop_holds_under_imperfect_detection((g, cands, order) in scene(), len in 1usize..6) {
            let r = rule(ClaimOrder::Sequenced, len);
            let open: Vec<u32> = (0..g.len() as u32).filter(|&i| g.weights()[i as usize] > 0.0).collect();
            let mass: Vec<f32> = g.weights().iter().enumerate()
                .map(|(i, &w)| if cands.contains(&(i as u32)) { w } else { w * 0.3 })
                .collect();
            let scorer = TargetScorer::with_exponent(&g, 1.5);
            let claimants = || order.iter().map(|&p| Claimant::At(p));
            let mut all = Vec::new();
            claim_bundles(r, &scorer, &g, &mass, &open, true, claimants(), &mut all);
            for (mine, want) in all.iter().enumerate() {
                prop_assert_ne!(*want, Some(order[mine]));
                let got = crate::plan::bundle::claim_bundle_of(r, &scorer, &g, &mass, &open, true, claimants(), mine);
                prop_assert_eq!(got, *want);
            }
        }

        /// No two drones get one target, and every drone gets one while any candidate is left.
        #[test]
        fn targets_are_distinct_candidates((g, cands, order) in scene(), len in 1usize..10) {
            let t = targets(rule(ClaimOrder::Sequenced, len), &g, &cands, &order);
            let got: Vec<Cell> = t.iter().flatten().copied().collect();
            prop_assert_eq!(got.len(), order.len().min(cands.len()));
            prop_assert!(got.iter().all(|&c| cands.contains(&(g.index(c) as u32))));
            let mut dedup = got.clone();
            dedup.sort_unstable();
            dedup.dedup();
            prop_assert_eq!(dedup.len(), got.len());
        }
    }

    #[test]
    fn drones_standing_together_split_a_line_into_runs() {
        // Six cells east of two drones, one heavy cell far east.
        let mut w = vec![0.0; 20];
        w[1..7].fill(2.0);
        w[19] = 9.0;
        let g = Grid::new(20, 1, w).expect("grid");
        let cands: Vec<u32> = (0..20).filter(|&i| g.weights()[i as usize] > 0.0).collect();
        let here = [Cell::new(0, 0), Cell::new(0, 0)];
        // One target each: both drones take the nearest cells and walk east together.
        let one = targets(rule(ClaimOrder::Sequenced, 1), &g, &cands, &here);
        assert_eq!(one, vec![Some(Cell::new(1, 0)), Some(Cell::new(2, 0))]);
        // Three each: the first sweeps cells 1-3, the second goes straight on to 4.
        let three = targets(rule(ClaimOrder::Sequenced, 3), &g, &cands, &here);
        assert_eq!(three, vec![Some(Cell::new(1, 0)), Some(Cell::new(4, 0))]);
        // An announced claim holds its cell; a drone out claims nothing.
        let order = [
            Claimant::Out,
            Claimant::Announced(Some(Cell::new(1, 0))),
            Claimant::At(Cell::new(0, 0)),
        ];
        let scorer = TargetScorer::with_exponent(&g, 1.5);
        let mut t = Vec::new();
        let r = rule(ClaimOrder::Sequenced, 3);
        claim_bundles(r, &scorer, &g, g.weights(), &cands, false, order, &mut t);
        assert_eq!(t, vec![None, Some(Cell::new(1, 0)), Some(Cell::new(2, 0))]);
    }
}

//! Bundles: each drone claims a target and reserves a short path of cells after it.
//!
//! Claim-greedy gives every drone one cell, so drones that stand together take the nearest cells of one
//! patch and then travel on together, idle, to the next one. Here a drone claims its target as before
//! (the best mass / (distance + 1)^e not yet reserved) and then reserves the next `length - 1` cells of a
//! greedy path from it (each the best cell within `reach` of the last). The drones after it in id order
//! skip every reserved cell, so a patch is shared out as one path per drone and the rest of the swarm
//! heads for other mass while the patch is searched: travel overlaps search, as the reach bound assumes.
//! A drone that finds every cell reserved falls back to a cell reserved only as a path (never another
//! drone's target), so no drone is left without guidance at the end of a search.

use crate::grid::{Cell, Grid};
use crate::guidance::TargetScorer;

/// One drone in the claim order, as the drone computing the targets knows it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Claimant {
    /// Searching from this cell: it picks its own target.
    At(Cell),
    /// Position unknown: it holds the target it announced, if any.
    Announced(Option<Cell>),
    /// Done: it claims nothing.
    Out,
}

/// The shape of the bundle each drone reserves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BundleRule {
    /// Cells per bundle, the target included (1: claim-greedy's single target).
    pub length: usize,
    /// Chebyshev distance from one bundle cell to the next.
    pub reach: i32,
    /// Which drone picks next.
    pub order: ClaimOrder,
}

/// Which drone of the claim order picks next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClaimOrder {
    /// In id order, each drone its best cell left (claim-greedy's order).
    Ids,
    /// The drone with the best score of all picks next ([`crate::plan::best_first`]); needs every
    /// drone of the swarm in the order, not only the lower ids.
    BestFirst,
    /// Best-first over sequences of `length` targets per drone ([`crate::plan::sequence`]): each
    /// target goes to the drone that arrives best; needs every drone of the swarm in the order.
    Sequenced,
}

impl BundleRule {
    /// One target per drone and no path: claim-greedy's rule.
    pub const SINGLE: BundleRule = BundleRule {
        length: 1,
        reach: 0,
        order: ClaimOrder::Ids,
    };
}

/// What the claim order has made of a cell so far.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Slot {
    /// Not a candidate, or some drone's target.
    Closed,
    /// Free to claim.
    Open,
    /// On an earlier drone's path: claimed only when nothing is open.
    Path,
}

/// The cells each drone may claim, and what `mass` each is worth, shared by the whole claim order.
pub(super) struct Board<'a> {
    pub(super) grid: &'a Grid,
    pub(super) scorer: &'a TargetScorer,
    mass: std::borrow::Cow<'a, [f32]>,
    candidates: &'a [u32],
    pub(super) slots: Vec<Slot>,
    /// Below P = 1 a drone never claims the cell it stands on (a pass needs a landing).
    skip_own_cell: bool,
    /// The heaviest candidate's mass in each [`BLOCK`] x [`BLOCK`] block, row-major: an upper bound on
    /// any open cell there (cells only close), so a drone's search skips blocks that cannot win.
    block_max: Vec<f32>,
    /// Blocks per row.
    blocks_wide: usize,
    /// The largest of `block_max`.
    heaviest: f32,
}

/// Side of the blocks the target search prunes by.
const BLOCK: usize = 8;

impl<'a> Board<'a> {
    /// Every candidate open, and each block's heaviest candidate.
    pub(super) fn new(
        grid: &'a Grid,
        scorer: &'a TargetScorer,
        mass: &'a [f32],
        candidates: &'a [u32],
        skip_own_cell: bool,
    ) -> Self {
        // A short `mass` (a caller's bug) reads as zero rather than panicking.
        let mass: std::borrow::Cow<'a, [f32]> = if mass.len() >= grid.len() {
            std::borrow::Cow::Borrowed(mass)
        } else {
            let mut full = mass.to_vec();
            full.resize(grid.len(), 0.0);
            std::borrow::Cow::Owned(full)
        };
        let blocks_wide = grid.width().div_ceil(BLOCK);
        let mut block_max = vec![0.0f32; blocks_wide * grid.height().div_ceil(BLOCK)];
        let mut slots = vec![Slot::Closed; grid.len()];
        for &i in candidates {
            let i = i as usize;
            let Some(s) = slots.get_mut(i) else { continue };
            *s = Slot::Open;
            let m = mass[i];
            let (y, x) = (i / grid.width(), i % grid.width());
            let b = y / BLOCK * blocks_wide + x / BLOCK;
            block_max[b] = block_max[b].max(m);
        }
        Board {
            grid,
            scorer,
            mass,
            candidates,
            slots,
            skip_own_cell,
            blocks_wide,
            heaviest: block_max.iter().copied().fold(0.0, f32::max),
            block_max,
        }
    }

    /// What cell `i` is worth (0 past the grid).
    pub(super) fn mass_of(&self, i: usize) -> f32 {
        self.mass.get(i).copied().unwrap_or(0.0)
    }

    /// The mass of candidate `i` as seen from `from`, if `from` may claim it.
    fn worth(&self, i: usize, from: Cell, own: Cell) -> Option<(f32, i32)> {
        let m = self.mass.get(i).copied().unwrap_or(0.0);
        let c = self.grid.cell(i);
        if m <= 0.0 || (self.skip_own_cell && c == own) {
            return None;
        }
        Some((m, c.chebyshev(from)))
    }

    /// The best open candidate for a drone at `pos`, else the best path cell; the lowest index wins
    /// ties. The same answer as scoring every candidate: blocks are visited in rings around `pos`, a
    /// block is scanned only if its heaviest cell at its nearest distance could beat the best found, and
    /// the search stops at the first ring where not even the heaviest block could.
    pub(super) fn target(&self, pos: Cell) -> Option<usize> {
        self.best_open(pos)
            .map(|(_, i)| i)
            .or_else(|| self.best_path_cell(pos))
    }

    /// The best open candidate for a drone at `pos` with its score (see [`Board::target`]), if any
    /// is open.
    pub(super) fn best_open(&self, pos: Cell) -> Option<(f32, usize)> {
        let (bw, bh) = (
            self.blocks_wide as i32,
            (self.block_max.len() / self.blocks_wide) as i32,
        );
        let (hx, hy) = (
            (pos.x.max(0) / BLOCK as i32).min(bw - 1),
            (pos.y.max(0) / BLOCK as i32).min(bh - 1),
        );
        let rings = hx.max(bw - 1 - hx).max(hy).max(bh - 1 - hy);
        let mut best: Option<(f32, usize)> = None;
        for r in 0..=rings {
            // Every cell of ring r lies at least (r - 1) * BLOCK + 1 cells from `pos`.
            let nearest = ((r - 1).max(0) as usize) * BLOCK + usize::from(r > 0);
            if best.is_some_and(|(bs, _)| self.scorer.score(self.heaviest, nearest) < bs) {
                break;
            }
            for by in (hy - r).max(0)..=(hy + r).min(bh - 1) {
                let edge = (by - hy).abs() == r;
                let step = if edge { 1 } else { (2 * r).max(1) as usize };
                for bx in ((hx - r)..=(hx + r)).step_by(step) {
                    if (0..bw).contains(&bx) {
                        self.visit_block((bx, by), pos, &mut best);
                    }
                }
            }
        }
        best
    }

    /// Scans block `(bx, by)` unless even its heaviest cell, at its nearest distance, cannot beat `best`.
    fn visit_block(&self, (bx, by): (i32, i32), pos: Cell, best: &mut Option<(f32, usize)>) {
        let b = by as usize * self.blocks_wide + bx as usize;
        let m = self.block_max[b];
        if m <= 0.0 {
            return;
        }
        let (x0, y0) = (bx * BLOCK as i32, by * BLOCK as i32);
        let dx = (x0 - pos.x).max(pos.x - x0 - BLOCK as i32 + 1).max(0);
        let dy = (y0 - pos.y).max(pos.y - y0 - BLOCK as i32 + 1).max(0);
        if best.is_none_or(|(bs, _)| self.scorer.score(m, dx.max(dy) as usize) >= bs) {
            self.scan_block(b, pos, best);
        }
    }

    /// Scores the open cells of block `b` from `pos` into `best`.
    fn scan_block(&self, b: usize, pos: Cell, best: &mut Option<(f32, usize)>) {
        let (w, h) = (self.grid.width(), self.grid.height());
        let (x0, y0) = (b % self.blocks_wide * BLOCK, b / self.blocks_wide * BLOCK);
        for y in y0..(y0 + BLOCK).min(h) {
            let dy = (y as i32 - pos.y).abs();
            let row = y * w;
            for x in x0..(x0 + BLOCK).min(w) {
                let i = row + x;
                let m = self.mass[i];
                if self.slots[i] != Slot::Open || m <= 0.0 {
                    continue;
                }
                let d = (x as i32 - pos.x).abs().max(dy);
                if self.skip_own_cell && d == 0 {
                    continue;
                }
                let s = self.scorer.score(m, d as usize);
                if best.is_none_or(|(bs, bi)| s > bs || (s == bs && i < bi)) {
                    *best = Some((s, i));
                }
            }
        }
    }

    /// The best cell left on earlier drones' paths, for a drone that finds nothing open.
    pub(super) fn best_path_cell(&self, pos: Cell) -> Option<usize> {
        first_best(
            self.candidates
                .iter()
                .map(|&i| i as usize)
                .filter(|&i| self.slots.get(i) == Some(&Slot::Path))
                .filter_map(|i| self.scored(i, pos, pos)),
        )
    }

    /// The best open cell within `reach` of `from` (row by row, so the lowest index wins ties).
    fn next_on_path(&self, from: Cell, reach: i32, own: Cell) -> Option<usize> {
        let (w, h) = (self.grid.width() as i32, self.grid.height() as i32);
        let rows = (from.y - reach).max(0)..=(from.y + reach).min(h - 1);
        let cols = (from.x - reach).max(0)..=(from.x + reach).min(w - 1);
        first_best(
            rows.flat_map(|y| cols.clone().map(move |x| Cell::new(x, y)))
                .map(|c| self.grid.index(c))
                .filter(|&i| self.slots[i] == Slot::Open)
                .filter_map(|i| self.scored(i, from, own)),
        )
    }

    /// Cell `i`'s score seen from `from` (see `worth`), with its index; `None` if it is worth nothing.
    fn scored(&self, i: usize, from: Cell, own: Cell) -> Option<(f32, usize)> {
        let (m, d) = self.worth(i, from, own)?;
        Some((self.scorer.score(m, d as usize), i))
    }

    /// Closes `target` and reserves the rest of its bundle for the drone at `own`.
    pub(super) fn reserve(&mut self, rule: BundleRule, target: usize, own: Cell) {
        self.slots[target] = Slot::Closed;
        let mut end = self.grid.cell(target);
        for _ in 1..rule.length {
            let Some(next) = self.next_on_path(end, rule.reach, own) else {
                break;
            };
            self.slots[next] = Slot::Path;
            end = self.grid.cell(next);
        }
    }
}

/// The targets of drones in id order: each claims the best candidate the bundles before it left (see
/// the module docs). `mass` is what each cell is worth (its weight at P = 1, its remaining probability
/// below), `candidates` the cells that may be claimed, in index order. Every drone that computes this
/// from the same map and positions gets the same answer; with [`BundleRule::SINGLE`] it is the
/// single-target claim order.
#[allow(clippy::too_many_arguments)]
pub fn claim_bundles(
    rule: BundleRule,
    scorer: &TargetScorer,
    grid: &Grid,
    mass: &[f32],
    candidates: &[u32],
    skip_own_cell: bool,
    claimants: impl IntoIterator<Item = Claimant>,
    targets: &mut Vec<Option<Cell>>,
) {
    let mut board = Board::new(grid, scorer, mass, candidates, skip_own_cell);
    claim_on(&mut board, rule, claimants, None, targets);
}

/// The claim order of `rule` on `board`: the targets of `claimants`, in their order. With `stop_at`,
/// a sequenced order may return as soon as that claimant's target is known (the others' are then
/// incomplete); the other orders always assign every claimant.
fn claim_on(
    board: &mut Board<'_>,
    rule: BundleRule,
    claimants: impl IntoIterator<Item = Claimant>,
    stop_at: Option<usize>,
    targets: &mut Vec<Option<Cell>>,
) {
    match rule.order {
        ClaimOrder::BestFirst => {
            return super::best_first::claim(board, rule, claimants, targets);
        }
        ClaimOrder::Sequenced => {
            return super::sequence::claim(board, rule, claimants, stop_at, targets);
        }
        ClaimOrder::Ids => {}
    }
    let grid = board.grid;
    targets.clear();
    for c in claimants {
        let pick = match c {
            Claimant::At(pos) => board.target(pos).map(|t| (t, pos)),
            Claimant::Announced(t) => t.filter(|&t| grid.contains(t)).map(|t| (grid.index(t), t)),
            Claimant::Out => None,
        };
        if let Some((t, own)) = pick {
            board.reserve(rule, t, own);
        }
        targets.push(pick.map(|(t, _)| grid.cell(t)));
    }
}

/// Claimant `mine`'s target under `rule`: the same cell as [`claim_bundles`] gives it, but a sequenced
/// claim order stops as soon as that cell is known (a drone needs only its own; the rest of the joint
/// plan cannot change it).
#[allow(clippy::too_many_arguments)]
pub fn claim_bundle_of(
    rule: BundleRule,
    scorer: &TargetScorer,
    grid: &Grid,
    mass: &[f32],
    candidates: &[u32],
    skip_own_cell: bool,
    claimants: impl IntoIterator<Item = Claimant>,
    mine: usize,
) -> Option<Cell> {
    let mut targets = Vec::new();
    let mut board = Board::new(grid, scorer, mass, candidates, skip_own_cell);
    claim_on(&mut board, rule, claimants, Some(mine), &mut targets);
    targets.get(mine).copied().flatten()
}

/// The index of the highest score, the first one seen winning ties (callers scan in index order).
pub(super) fn first_best(scored: impl Iterator<Item = (f32, usize)>) -> Option<usize> {
    let mut best: Option<(f32, usize)> = None;
    for (s, i) in scored {
        if best.is_none_or(|(bs, _)| s > bs) {
            best = Some((s, i));
        }
    }
    best.map(|(_, i)| i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Every candidate scored, no pruning: what the block search must equal.
    fn exhaustive(rule: BundleRule, g: &Grid, cands: &[u32], order: &[Cell]) -> Vec<Option<Cell>> {
        let scorer = TargetScorer::new(g);
        let mut board = Board::new(g, &scorer, g.weights(), cands, false);
        let mut out = Vec::new();
        for &pos in order {
            let mut best: Option<(f32, usize)> = None;
            for &i in cands {
                let i = i as usize;
                if board.slots[i] != Slot::Open {
                    continue;
                }
                let s = scorer.score(g.weights()[i], g.cell(i).chebyshev(pos) as usize);
                if best.is_none_or(|(bs, _)| s > bs) {
                    best = Some((s, i));
                }
            }
            let t = best.map(|(_, i)| i).or_else(|| board.best_path_cell(pos));
            if let Some(t) = t {
                board.reserve(rule, t, pos);
            }
            out.push(t.map(|t| g.cell(t)));
        }
        out
    }

    fn scene() -> impl Strategy<Value = (Grid, Vec<u32>, Vec<Cell>)> {
        (3usize..40, 3usize..40).prop_flat_map(|(w, h)| {
            let weights =
                prop::collection::vec(prop_oneof![Just(0.0f32), 0.0f32..10.0, Just(5.0)], w * h);
            let searched = prop::collection::vec(any::<bool>(), w * h);
            let drones = prop::collection::vec((0..w as i32, 0..h as i32), 1..12);
            (weights, searched, drones).prop_filter_map(
                "some weight",
                move |(mut wt, searched, drones)| {
                    wt[0] += 1.0;
                    let g = Grid::new(w, h, wt).ok()?;
                    let cands = (0..g.len() as u32)
                        .filter(|&i| g.weights()[i as usize] > 0.0 && !searched[i as usize])
                        .collect();
                    Some((
                        g,
                        cands,
                        drones.into_iter().map(|(x, y)| Cell::new(x, y)).collect(),
                    ))
                },
            )
        })
    }

    proptest! {
        /// The block search picks exactly what scoring every candidate picks, ties included.
        #[test]
        fn pruning_never_changes_a_target((g, cands, order) in scene(), len in 1usize..8, reach in 1i32..3) {
            let scorer = TargetScorer::new(&g);
            for rule in [BundleRule::SINGLE, BundleRule { length: len, reach, order: ClaimOrder::Ids }] {
                let mut t = Vec::new();
                let claimants = order.iter().map(|&p| Claimant::At(p));
                claim_bundles(rule, &scorer, &g, g.weights(), &cands, false, claimants, &mut t);
                prop_assert_eq!(&t, &exhaustive(rule, &g, &cands, &order));
            }
        }

        /// A single-cell bundle is claim-greedy's claim order: each drone the best cell not yet taken.
        #[test]
        fn single_bundles_are_the_claim_greedy_order((g, cands, order) in scene()) {
            let scorer = TargetScorer::new(&g);
            let mut t = Vec::new();
            let claimants = order.iter().map(|&p| Claimant::At(p));
            claim_bundles(BundleRule::SINGLE, &scorer, &g, g.weights(), &cands, false, claimants, &mut t);
            let mut taken = Vec::new();
            for (&pos, &got) in order.iter().zip(&t) {
                let want = scorer.best(&g, &cands, pos, &taken);
                prop_assert_eq!(got, want);
                taken.extend(want);
            }
        }
    }

    #[test]
    fn drones_standing_together_share_a_patch_out_by_paths() {
        // A 6-cell patch at the west end and one heavy cell far east.
        let mut w = vec![0.0; 20];
        w[..6].fill(2.0);
        w[19] = 9.0;
        let g = Grid::new(20, 1, w).expect("grid");
        let scorer = TargetScorer::with_exponent(&g, 2.0);
        let cands: Vec<u32> = (0..20).filter(|&i| g.weights()[i as usize] > 0.0).collect();
        let here = Claimant::At(Cell::new(0, 0));
        let mut t = Vec::new();
        // One cell each: both drones stay in the patch.
        claim_bundles(
            BundleRule::SINGLE,
            &scorer,
            &g,
            g.weights(),
            &cands,
            false,
            [here, here],
            &mut t,
        );
        assert_eq!(t, vec![Some(Cell::new(0, 0)), Some(Cell::new(1, 0))]);
        // Six-cell bundles: the first drone takes the patch, the second heads east.
        let rule = BundleRule {
            length: 6,
            reach: 1,
            order: ClaimOrder::Ids,
        };
        claim_bundles(
            rule,
            &scorer,
            &g,
            g.weights(),
            &cands,
            false,
            [here, here],
            &mut t,
        );
        assert_eq!(t, vec![Some(Cell::new(0, 0)), Some(Cell::new(19, 0))]);
        // A third drone finds nothing open: it takes a cell of the first one's path, never a target.
        claim_bundles(
            rule,
            &scorer,
            &g,
            g.weights(),
            &cands,
            false,
            [here, here, here],
            &mut t,
        );
        assert_eq!(t[2], Some(Cell::new(1, 0)));
        // Below P = 1 a drone never claims the cell it stands on.
        claim_bundles(rule, &scorer, &g, g.weights(), &cands, true, [here], &mut t);
        assert_eq!(t, vec![Some(Cell::new(1, 0))]);
        // A drone out of the order claims nothing; one announced holds its cell.
        let held = Claimant::Announced(Some(Cell::new(19, 0)));
        claim_bundles(
            rule,
            &scorer,
            &g,
            g.weights(),
            &cands,
            false,
            [Claimant::Out, held, here],
            &mut t,
        );
        assert_eq!(t, vec![None, Some(Cell::new(19, 0)), Some(Cell::new(0, 0))]);
    }
}

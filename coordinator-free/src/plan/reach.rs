//! The bounded replay: which claimants a drone replays to find its own target.
//!
//! Under the sequenced (and best-first) orders every drone's pick can in principle depend on every
//! other drone's, so a drone would replay the joint plan of every live drone it knows, and far peers
//! stay live (their searched deltas are global): the replay grows with the swarm. But a peer changes
//! this drone's pick only by taking (or reserving) a cell first, and it takes a cell `c` before this
//! drone only if it arrives there at least as well: for cells of one mass, within the distance
//! `d = dist(me, c)` of `c`, so within `2d` of this drone. The picks are local (the score falls as
//! (d + 1)^1.5), so the peers whose picks collide are the near ones, and a drone replays only the
//! searching claimants last heard within [`REPLAY_RADIUS`] cells (Chebyshev) of its own cell. Claimants
//! whose position is unknown hold the cell they announced, which costs nothing to replay, so they are
//! kept wherever they are; drones out claim nothing and are left out.
//!
//! A far drone this bound leaves out may take the same cell in its own replay (both then fly to it
//! until they come within the radius and the nearer keeps it): that is the bound's cost, measured in
//! docs/benchmarks.md, "The planner's replay at 128 drones (session 10, issue 16)".

use super::Claimant;
use crate::grid::Cell;

/// Chebyshev radius, in cells, within which a searching claimant enters a drone's replay (see the
/// module docs; measured against the unbounded replay in docs/benchmarks.md, session 10).
pub const REPLAY_RADIUS: i32 = 32;

/// Whether claimant `c` enters the replay of the drone standing at `me`.
pub fn in_replay(c: &Claimant, me: Cell) -> bool {
    match *c {
        Claimant::At(p) => p.chebyshev(me) <= REPLAY_RADIUS,
        Claimant::Announced(t) => t.is_some(),
        Claimant::Out => false,
    }
}

/// The claimants of `claimants` that enter the replay of claimant `mine` (itself always, all in
/// their order), and `mine`'s place among them; `None` if `mine` is out of range.
pub fn near(claimants: &[Claimant], mine: usize) -> Option<(Vec<Claimant>, usize)> {
    let me = match claimants.get(mine)? {
        Claimant::At(p) => Some(*p),
        Claimant::Announced(_) | Claimant::Out => None,
    };
    let mut kept = Vec::with_capacity(claimants.len());
    let mut place = 0;
    for (k, c) in claimants.iter().enumerate() {
        if k == mine {
            place = kept.len();
            kept.push(*c);
        } else if me.map_or(*c != Claimant::Out, |me| in_replay(c, me)) {
            kept.push(*c);
        }
    }
    Some((kept, place))
}

/// Whether the replay of claimant `mine` keeps every claimant that can change a pick (every one but
/// the drones out): then its target is the joint plan's.
pub fn keeps_all(claimants: &[Claimant], mine: usize) -> bool {
    match claimants.get(mine) {
        Some(Claimant::At(me)) => claimants.iter().all(|c| match c {
            Claimant::At(_) => in_replay(c, *me),
            Claimant::Announced(_) | Claimant::Out => true,
        }),
        _ => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detection::Detection;
    use crate::grid::Grid;
    use crate::guidance::TargetScorer;
    use crate::round;
    use proptest::prelude::*;

    #[test]
    fn the_replay_keeps_itself_near_drones_and_announced_claims() {
        let at = |x| Claimant::At(Cell::new(x, 0));
        let far = REPLAY_RADIUS + 1;
        let held = Claimant::Announced(Some(Cell::new(3 * far, 0)));
        let order = [
            at(far),
            Claimant::Out,
            at(0),
            held,
            at(REPLAY_RADIUS),
            at(-far),
        ];
        let (kept, place) = near(&order, 2).expect("in range");
        assert_eq!(kept, vec![at(0), held, at(REPLAY_RADIUS)]);
        assert_eq!(place, 0);
        // Seen from the first drone, the drone at the radius is near and the ones at 0 and -far are not.
        let (kept, place) = near(&order, 0).expect("in range");
        assert_eq!(kept, vec![at(far), held, at(REPLAY_RADIUS)]);
        assert_eq!(place, 0);
        assert!(!keeps_all(&order, 2));
        assert!(keeps_all(&order[1..5], 1));
        assert_eq!(near(&order, 6), None);
    }

    /// A 100 x 5 strip with random weights and searched cells and 1-11 drones anywhere on it, so some
    /// drones replay everyone and some do not.
    fn strip() -> impl Strategy<Value = (Grid, Vec<u32>, Vec<Cell>)> {
        let (w, h) = (100usize, 5usize);
        let weights = prop::collection::vec(prop_oneof![Just(0.0f32), 0.0f32..10.0], w * h);
        let searched = prop::collection::vec(any::<bool>(), w * h);
        let drones = prop::collection::vec((0..w as i32, 0..h as i32), 1..12);
        (weights, searched, drones).prop_filter_map("weight", move |(mut wt, sr, drones)| {
            wt[0] += 1.0;
            let g = Grid::new(w, h, wt).ok()?;
            let cands = round::claim_candidates(&g, |i| sr[i]);
            Some((
                g,
                cands,
                drones.into_iter().map(|(x, y)| Cell::new(x, y)).collect(),
            ))
        })
    }

    proptest! {
        /// The simulator's targets (the joint plan for drones that replay everyone) are exactly what
        /// each drone computes from its own bounded replay.
        #[test]
        fn every_drone_gets_the_target_of_its_own_replay((g, cands, order) in strip()) {
            let scorer = TargetScorer::with_exponent(&g, 1.5);
            let det = Detection::CERTAIN;
            let claimants: Vec<Claimant> = order.iter().map(|&p| Claimant::At(p)).collect();
            let view = round::ClaimView { detection: det, scorer: &scorer, grid: &g, remaining: &[], candidates: &cands };
            let mut all = Vec::new();
            view.targets_near(&claimants, &mut all);
            for (k, want) in all.iter().enumerate() {
                let got = view.target_near(&claimants, k);
                prop_assert_eq!(got, *want);
            }
            // With every drone in reach of every other, it is the unbounded joint plan.
            if (0..claimants.len()).all(|k| keeps_all(&claimants, k)) {
                let mut joint = Vec::new();
                let it = claimants.iter().copied();
                round::claim_targets_with(det, &scorer, &g, &[], &cands, it, &mut joint);
                prop_assert_eq!(all, joint);
            }
        }
    }
}

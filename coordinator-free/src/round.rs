//! The rules of one round, written once for the trainer's simulator and for the drone (`DroneCore`).
//!
//! A round is: every drone claims its target in the order `plan::DEFAULT_RULE` gives (sequenced: each
//! drone plans three targets best first and claims the first of its own), replaying only the claimants
//! within `plan::reach::REPLAY_RADIUS` of it ([`ClaimView::target_near`]), observes, lets the policy propose a move (steered along
//! the look-ahead's shortest way to the target), lets its battery override it, and lands. Both sides call these functions with what they know at the
//! start of the round (a drone knows only its merged map, the positions it heard and its own move), so a
//! swarm over a perfect network flies exactly the simulator's episode (`trainer/tests/lockstep.rs`).

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::action::{Action, step, valid_mask};
use crate::battery::{Battery, BatteryConfig, Decision};
use crate::detection::Detection;
use crate::grid::{Cell, Grid};
use crate::guidance::TargetScorer;
use crate::merged_map::MergedMap;
use crate::observation::{self, observe};
use crate::plan;
use crate::policy::{Lookup, Policy};

/// The reward rule: a cell is worth its weight until first searched, then -2 per visit (-2, -4, ...).
pub fn cell_value(weight: f32, visits: u32) -> f32 {
    if visits == 0 {
        weight
    } else {
        -2.0 * visits as f32
    }
}

/// Every cell's value as a drone reads it from its merged map. The spawn counts as one visit, as it
/// does in the simulator, before any landing on it; a cell known searched only from a digest counts
/// one visit until its counters arrive.
pub fn map_values(grid: &Grid, map: &MergedMap, spawn: Cell) -> Vec<f32> {
    map_values_with(Detection::CERTAIN, grid, map, spawn)
}

/// [`map_values`] under a detection model: the passes over a cell are its merged visits.
pub fn map_values_with(
    detection: Detection,
    grid: &Grid,
    map: &MergedMap,
    spawn: Cell,
) -> Vec<f32> {
    per_searched_cell(grid, map, spawn, |w, passes| {
        detection.cell_value(w, passes)
    })
}

/// Every cell's remaining probability (docs/model.md section 13) as a drone reads it from its merged
/// map: its weight times (1 - P) per pass, the spawn counting one pass.
pub fn map_remaining(detection: Detection, grid: &Grid, map: &MergedMap, spawn: Cell) -> Vec<f32> {
    per_searched_cell(grid, map, spawn, |w, passes| detection.remaining(w, passes))
}

/// Each cell's weight while unsearched, else `f(weight, passes)`: the passes are its merged landings,
/// plus one on the spawn, and at least 1 (a cell known searched only from a digest). The weights are the
/// map's prior: the mission's grid, re-weighted by the operator's update if one arrived
/// ([`MergedMap::prior`]); `grid` is the mission's own.
fn per_searched_cell(
    grid: &Grid,
    map: &MergedMap,
    spawn: Cell,
    f: impl Fn(f32, u32) -> f32,
) -> Vec<f32> {
    let home = grid.contains(spawn).then(|| grid.index(spawn));
    let landings = map.landings();
    map.prior(grid)
        .weights()
        .iter()
        .enumerate()
        .map(|(i, &w)| {
            if !map.is_searched(i) {
                return w;
            }
            let passes = landings[i] + u32::from(home == Some(i));
            f(w, passes.max(1))
        })
        .collect()
}

/// The cells a drone may claim: unsearched cells of positive weight, in index order.
pub fn claim_candidates(grid: &Grid, is_searched: impl Fn(usize) -> bool) -> Vec<u32> {
    (0..grid.len() as u32)
        .filter(|&i| grid.weights()[i as usize] > 0.0 && !is_searched(i as usize))
        .collect()
}

/// [`claim_candidates`] under a detection model: below P = 1 every cell of positive weight, searched
/// or not (see [`Detection::claimable`]).
pub fn claim_candidates_with(
    detection: Detection,
    grid: &Grid,
    is_searched: impl Fn(usize) -> bool,
) -> Vec<u32> {
    if detection.is_certain() {
        return claim_candidates(grid, is_searched);
    }
    (0..grid.len() as u32)
        .filter(|&i| detection.claimable(grid.weights()[i as usize], 1))
        .collect()
}

/// One drone in the claim order (defined beside the planner that reads it).
pub use crate::plan::Claimant;

/// The targets of drones in id order, at P = 1: the default policy's planner ([`plan::claim_bundles`]).
/// Every drone that computes this from the same map and positions gets the same answer.
pub fn claim_targets(
    scorer: &TargetScorer,
    grid: &Grid,
    candidates: &[u32],
    claimants: impl IntoIterator<Item = Claimant>,
    targets: &mut Vec<Option<Cell>>,
) {
    let rule = plan::DEFAULT_RULE;
    plan::claim_bundles(
        rule,
        scorer,
        grid,
        grid.weights(),
        candidates,
        false,
        claimants,
        targets,
    );
}

/// [`claim_targets`] under a detection model. Below P = 1 candidates are scored by `remaining` (the
/// cells' remaining probability, [`map_remaining`]) and a drone never claims the cell it stands on:
/// a pass needs a landing, so that cell's next pass is a move away and back.
pub fn claim_targets_with(
    detection: Detection,
    scorer: &TargetScorer,
    grid: &Grid,
    remaining: &[f32],
    candidates: &[u32],
    claimants: impl IntoIterator<Item = Claimant>,
    targets: &mut Vec<Option<Cell>>,
) {
    let (mass, skip_own_cell) = claim_mass(detection, grid, remaining);
    plan::claim_bundles(
        plan::DEFAULT_RULE,
        scorer,
        grid,
        mass,
        candidates,
        skip_own_cell,
        claimants,
        targets,
    );
}

/// What a claim scores cells by under `detection`, and whether a drone may claim the cell it stands
/// on: the weights at P = 1, `remaining` below it (see [`claim_targets_with`]).
fn claim_mass<'a>(detection: Detection, grid: &'a Grid, remaining: &'a [f32]) -> (&'a [f32], bool) {
    if detection.is_certain() {
        (grid.weights(), false)
    } else {
        (remaining, true)
    }
}

/// What a drone claims from: the detection model, the scorer, the grid (its prior), the cells'
/// remaining probability (read below P = 1 only) and the claim candidates.
#[derive(Clone, Copy)]
pub struct ClaimView<'a> {
    /// The detection model the claims are scored under.
    pub detection: Detection,
    /// The claim scorer.
    pub scorer: &'a TargetScorer,
    /// The grid (the map's prior).
    pub grid: &'a Grid,
    /// Every cell's remaining probability ([`map_remaining`]); unused at P = 1.
    pub remaining: &'a [f32],
    /// The cells that may be claimed ([`claim_candidates_with`]).
    pub candidates: &'a [u32],
}

impl ClaimView<'_> {
    /// Claimant `mine`'s target under the bounded replay ([`plan::reach`]): the cell
    /// [`claim_targets_with`] gives it over only the claimants that enter its replay, computed only as
    /// far as it needs ([`plan::bundle::claim_bundle_of`]); what a drone runs every round.
    pub fn target_near(&self, claimants: &[Claimant], mine: usize) -> Option<Cell> {
        let (kept, place) = plan::reach::near(claimants, mine)?;
        let (mass, skip_own_cell) = claim_mass(self.detection, self.grid, self.remaining);
        plan::bundle::claim_bundle_of(
            plan::DEFAULT_RULE,
            self.scorer,
            self.grid,
            mass,
            self.candidates,
            skip_own_cell,
            kept,
            place,
        )
    }

    /// Every claimant's target under the bounded replay, each from its own replay as a drone computes
    /// it ([`ClaimView::target_near`]); what the simulator runs every round. The joint plan is built
    /// once for the claimants whose replay keeps every claimant (their target is the joint plan's).
    pub fn targets_near(&self, claimants: &[Claimant], targets: &mut Vec<Option<Cell>>) {
        let mut joint: Option<Vec<Option<Cell>>> = None;
        targets.clear();
        for k in 0..claimants.len() {
            let t = if plan::reach::keeps_all(claimants, k) {
                let joint = joint.get_or_insert_with(|| {
                    let (v, mut all) = (self, Vec::new());
                    let order = claimants.iter().copied();
                    let (det, rem) = (v.detection, v.remaining);
                    claim_targets_with(det, v.scorer, v.grid, rem, v.candidates, order, &mut all);
                    all
                });
                joint.get(k).copied().flatten()
            } else {
                self.target_near(claimants, k)
            };
            targets.push(t);
        }
    }
}

/// The policy's move for a drone at `pos`: observe `values`, the guide (steered by the look-ahead,
/// [`plan::lookahead::steer`]) and the other drones, then take the best valid move (ties broken by the drone's own generator). `searched` says which cells were
/// searched: below P = 1 a searched neighbour with little left reads as searched
/// ([`observation::mute_spent_cells`]).
#[allow(clippy::too_many_arguments)]
pub fn propose(
    policy: &Policy,
    grid: &Grid,
    values: &[f32],
    searched: impl Fn(usize) -> bool,
    pos: Cell,
    guide: Option<Cell>,
    others: impl IntoIterator<Item = Cell>,
    rng: &mut impl Rng,
) -> (Option<Action>, Lookup) {
    // The guidance points along the shortest way to the target that collects the most mass.
    let guide = plan::lookahead::steer(grid, values, pos, guide, plan::LOOKAHEAD);
    let mut obs = observe(grid, values, pos, guide, others);
    observation::mute_spent_cells(&mut obs, grid, values, pos, searched);
    policy.decide(&obs, valid_mask(grid, pos), rng)
}

/// What the battery makes of a proposed move. On the way home it scores cells by `values`, which must be
/// what the drone observed with (the map at the start of its turn), never moves made since by others.
pub fn battery_decision(
    battery: Option<(&BatteryConfig, &mut Battery)>,
    grid: &Grid,
    values: &[f32],
    pos: Cell,
    home: Cell,
    proposed: Option<Action>,
) -> Decision {
    match battery {
        Some((cfg, b)) => b.decide(cfg, pos, home, proposed, |c| {
            if grid.contains(c) {
                values[grid.index(c)]
            } else {
                f32::MIN
            }
        }),
        None => proposed.map_or(Decision::Stay, Decision::Move),
    }
}

/// The move a decision makes, if it stays on the grid.
pub fn decided_move(grid: &Grid, pos: Cell, decision: Decision) -> Option<Action> {
    match decision {
        Decision::Move(a) if grid.contains(step(pos, a)) => Some(a),
        _ => None,
    }
}

/// The tie-breaking generator of drone `id` in a mission (or episode) seeded `seed`: every drone draws
/// from its own, so no drone's choice depends on how many draws another made.
pub fn drone_rng(seed: u64, id: u16) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed ^ (id as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::battery::ReturnRule;
    use swarm_proto::Visit;

    #[test]
    fn values_follow_the_reward_rule() {
        let g = Grid::new(3, 1, vec![5.0, 0.0, 2.0]).expect("grid");
        let mut m = MergedMap::new(3);
        assert_eq!(m.land(1, 0), 1);
        assert_eq!(m.land(1, 0), 2);
        m.merge_visit(2, Visit { cell: 0, count: 1 });
        m.mark(1);
        // Spawn elsewhere: three landings on cell 0, cell 1 known only as searched.
        assert_eq!(map_values(&g, &m, Cell::new(2, 0)), vec![-6.0, -2.0, 2.0]);
        // The spawn counts one visit before any landing.
        m.mark(2);
        assert_eq!(map_values(&g, &m, Cell::new(2, 0))[2], -2.0);
        m.land(1, 2);
        assert_eq!(map_values(&g, &m, Cell::new(2, 0))[2], -4.0);
        assert_eq!(cell_value(3.0, 0), 3.0);
        assert_eq!(cell_value(3.0, 2), -4.0);
    }

    #[test]
    fn claims_go_in_id_order_and_skip_taken_cells() {
        let g = Grid::new(4, 1, vec![1.0, 0.0, 0.0, 9.0]).expect("grid");
        let scorer = TargetScorer::new(&g);
        let cands = claim_candidates(&g, |i| i == 0);
        assert_eq!(cands, vec![3]);
        let mut t = Vec::new();
        let at = Claimant::At(Cell::new(0, 0));
        claim_targets(&scorer, &g, &cands, [Claimant::Out, at, at], &mut t);
        assert_eq!(t, vec![None, Some(Cell::new(3, 0)), None]);
        let held = Claimant::Announced(Some(Cell::new(3, 0)));
        claim_targets(&scorer, &g, &cands, [held, at], &mut t);
        assert_eq!(t, vec![Some(Cell::new(3, 0)), None]);
    }

    #[test]
    fn imperfect_detection_values_and_claims_read_remaining_probability() {
        let g = Grid::new(3, 1, vec![4.0, 0.0, 2.0]).expect("grid");
        let mut m = MergedMap::new(3);
        m.land(1, 0);
        m.land(2, 0);
        let half = Detection::new(0.5).expect("pod");
        let spawn = Cell::new(1, 0);
        let values = map_values_with(half, &g, &m, spawn);
        assert_eq!(values, vec![1.0, 0.0, 2.0]);
        let left = map_remaining(half, &g, &m, spawn);
        assert_eq!(left, vec![1.0, 0.0, 2.0]);
        let certain = map_values_with(Detection::CERTAIN, &g, &m, spawn);
        assert_eq!(certain, map_values(&g, &m, spawn));
        let scorer = TargetScorer::new(&g);
        let at = |x| Claimant::At(Cell::new(x, 0));
        let mut t = Vec::new();
        // Below P = 1 the searched cell is a candidate again, scored by what is left of it; nobody
        // claims the cell it stands on.
        let cands = claim_candidates_with(half, &g, |i| m.is_searched(i));
        assert_eq!(cands, vec![0, 2]);
        let order = [at(1), at(0), at(1)];
        claim_targets_with(half, &scorer, &g, &left, &cands, order, &mut t);
        assert_eq!(t, vec![Some(Cell::new(2, 0)), None, Some(Cell::new(0, 0))]);
        // At P = 1 it is today's rule: the searched cell is never claimed again.
        let cands = claim_candidates_with(Detection::CERTAIN, &g, |i| m.is_searched(i));
        assert_eq!(cands, vec![2]);
        claim_targets_with(
            Detection::CERTAIN,
            &scorer,
            &g,
            &certain,
            &cands,
            order,
            &mut t,
        );
        assert_eq!(t, vec![Some(Cell::new(2, 0)), None, None]);
    }

    #[test]
    fn the_way_home_prefers_valuable_cells() {
        let g = Grid::new(3, 3, vec![1.0; 9]).expect("grid");
        let cfg = BatteryConfig {
            capacity: 4,
            recharge_rounds: 2,
            rule: ReturnRule::Safe { margin: 0 },
        };
        let (pos, home) = (Cell::new(2, 1), Cell::new(0, 0));
        let mut values = vec![-2.0; 9];
        // Two steps bring (2,1) closer to (0,0): down-left onto (1,0) and left onto (1,1).
        values[1] = 5.0;
        let mut b = Battery {
            level: 1,
            ..Battery::full(&cfg)
        };
        let d = battery_decision(Some((&cfg, &mut b)), &g, &values, pos, home, Some(0));
        assert_eq!(d, Decision::Move(6));
        values[4] = 7.0;
        let mut b = Battery {
            level: 1,
            ..Battery::full(&cfg)
        };
        let d = battery_decision(Some((&cfg, &mut b)), &g, &values, pos, home, Some(0));
        assert_eq!(d, Decision::Move(2));
        assert_eq!(decided_move(&g, home, Decision::Move(2)), None);
        assert_eq!(decided_move(&g, home, Decision::Move(0)), Some(0));
        let free = battery_decision(None, &g, &values, pos, home, None);
        assert_eq!(free, Decision::Stay);
    }

    #[test]
    fn drone_generators_differ_by_id() {
        let (mut a, mut b) = (drone_rng(5, 0), drone_rng(5, 1));
        assert_ne!(a.random::<u64>(), b.random::<u64>());
        assert_eq!(
            drone_rng(5, 3).random::<u64>(),
            drone_rng(5, 3).random::<u64>()
        );
    }
}

//! Planners: who picks each drone's move. The learned Q-table policy and the baselines it is measured against.

mod claim_greedy;
mod greedy;
mod learned;
mod random;
mod sweep;
mod sweep_spaced;

pub use claim_greedy::ClaimGreedy;
pub use greedy::Greedy;
pub use learned::Learned;
pub use random::RandomWalk;
pub use sweep::{Sweep, SweepSplit};
pub use sweep_spaced::SweepSpaced;

use coordinator_free::action::{Action, moves_toward, step};
use coordinator_free::detection::Detection;
use coordinator_free::grid::Cell;
use coordinator_free::policy::Policy;

use crate::SimRng;
use crate::world::World;

/// Chooses every drone's move for one round from the world as it stands at the round's start.
pub trait Planner {
    /// Name used on the command line and in reports.
    fn name(&self) -> &'static str;

    /// Prepares for a new episode.
    fn reset(&mut self, _world: &World, _rng: &mut SimRng) {}

    /// Called once at the start of every round, before any `choose`.
    fn begin_round(&mut self, _world: &World) {}

    /// Proposes drone `id`'s move (`None`: stay). The world's battery rule may override it.
    fn choose(&mut self, world: &World, id: usize, rng: &mut SimRng) -> Option<Action>;

    /// Learned only: decisions so far on observations never seen in training, and all decisions.
    fn lookup_counts(&self) -> Option<(u64, u64)> {
        None
    }
}

/// Every planner name `--planner` accepts, in report order (`all` runs them all).
pub const NAMES: [&str; 6] = [
    "learned",
    "sweep",
    "sweep-split",
    "greedy",
    "claim-greedy",
    "random",
];

/// The baseline of imperfect detection (docs/model.md "The spaced sweep"): named on its own at any POD,
/// and run by `all` only below P = 1, so `all` at P = 1 gives exactly the six planners it always did.
pub const SPACED: &str = "sweep-spaced";

/// The planners `all` runs under `detection`, in report order.
pub fn all_names(detection: Detection) -> Vec<&'static str> {
    let mut names = NAMES.to_vec();
    if !detection.is_certain() {
        names.push(SPACED);
    }
    names
}

/// The planner called `name`, if there is one.
pub fn known_name(name: &str) -> Option<&'static str> {
    NAMES.iter().copied().chain([SPACED]).find(|&n| n == name)
}

/// Builds a planner by name; `learned` needs a table.
pub fn by_name<'q>(name: &str, table: Option<&'q Policy>) -> Result<Box<dyn Planner + 'q>, String> {
    Ok(match name {
        "learned" => Box::new(Learned::new(
            table.ok_or("the learned planner needs a policy (--policy FILE)")?,
        )),
        "sweep" => Box::new(Sweep::default()),
        "sweep-split" => Box::new(SweepSplit::default()),
        "greedy" => Box::new(Greedy),
        "claim-greedy" => Box::new(ClaimGreedy::default()),
        "random" => Box::new(RandomWalk),
        SPACED => Box::new(SweepSpaced::default()),
        _ => {
            return Err(format!(
                "unknown planner {name:?}: use one of {}, {SPACED} or all",
                NAMES.join(", ")
            ));
        }
    })
}

/// The step from `from` toward `to` that lands on the most valuable cell (straightest on ties).
pub(crate) fn step_toward(world: &World, from: Cell, to: Cell) -> Option<Action> {
    let grid = world.grid;
    let mut best: Option<(f32, i32, Action)> = None;
    for a in moves_toward(from, to) {
        let c = step(from, a);
        if !grid.contains(c) {
            continue;
        }
        let v = world.values[grid.index(c)];
        let d = c.dist2(to);
        let better = match best {
            None => true,
            Some((bv, bd, _)) => v > bv || (v == bv && d < bd),
        };
        if better {
            best = Some((v, d, a));
        }
    }
    best.map(|(_, _, a)| a)
}

/// The nearest cell (Chebyshev rings, then Euclidean, then scan order) satisfying `pred`, if any.
pub(crate) fn nearest_where(
    world: &World,
    from: Cell,
    mut pred: impl FnMut(Cell) -> bool,
) -> Option<Cell> {
    let grid = world.grid;
    let max_r = grid.width().max(grid.height()) as i32;
    for r in 0..=max_r {
        let mut best: Option<(i32, Cell)> = None;
        for y in (from.y - r).max(0)..=(from.y + r).min(grid.height() as i32 - 1) {
            let on_edge_row = (y - from.y).abs() == r;
            let xs: Box<dyn Iterator<Item = i32>> = if on_edge_row {
                Box::new((from.x - r).max(0)..=(from.x + r).min(grid.width() as i32 - 1))
            } else {
                Box::new(
                    [from.x - r, from.x + r]
                        .into_iter()
                        .filter(|&x| x >= 0 && x < grid.width() as i32),
                )
            };
            for x in xs {
                let c = Cell::new(x, y);
                if pred(c) {
                    let d = c.dist2(from);
                    if best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, c));
                    }
                }
            }
        }
        if let Some((_, c)) = best {
            return Some(c);
        }
    }
    None
}

/// Heads drone `id` to the nearest unsearched cell, or wanders when everything is searched.
pub(crate) fn toward_nearest_unvisited(
    world: &World,
    id: usize,
    rng: &mut SimRng,
) -> Option<Action> {
    let pos = world.drones[id].pos;
    match nearest_where(world, pos, |c| !world.is_visited(c)) {
        Some(t) => step_toward(world, pos, t),
        None => random::random_valid(world.mask(id), rng),
    }
}

//! What one drone sees (docs/model.md "Observation"), and its packing into a Q-table key.
//!
//! The observation is local: the values of the eight neighbouring cells, the direction of one guidance
//! point (the nearest active POI in seed mode) and which directions hold another drone within distance 2.

use crate::action::{DELTAS, NUM_ACTIONS, direction_of};
use crate::grid::{Cell, Grid};
use crate::symmetry::Symmetry;

/// Number of distinct reward-nearby codes (`3^8`).
pub const REWARD_CODES: u32 = 6561;
/// POI direction codes: eight directions plus "none".
pub const POI_CODES: u32 = 9;
/// Nearby-agent codes: one bit per direction.
pub const AGENT_CODES: u32 = 256;
/// Size of the key space (`3^8 * 9 * 2^8`); keys are dense in `0..KEY_SPACE`.
pub const KEY_SPACE: u32 = REWARD_CODES * POI_CODES * AGENT_CODES;

/// Squared Euclidean radius within which another drone is "nearby" (distance 2).
pub const NEARBY_RADIUS2: i32 = 4;

/// Name of the thesis's observation encoding (see [`Encoding`]).
pub const ENCODING: &str = "seed-v1";

/// How an observation becomes a Q-table key. Its name is written into every Q-table, so a drone never
/// loads a table keyed differently from what it observes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Encoding {
    /// `seed-v1`: the observation packed as it is ([`Observation::key`]).
    #[default]
    Seed,
    /// `sym-v1`: the same packing after folding the observation onto its canonical orientation
    /// (`crate::symmetry`); moves are turned the same way.
    Symmetric,
}

impl Encoding {
    /// The name stored in Q-table files.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Seed => ENCODING,
            Encoding::Symmetric => "sym-v1",
        }
    }

    /// The encoding with this name, if known.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            ENCODING => Some(Encoding::Seed),
            "sym-v1" => Some(Encoding::Symmetric),
            _ => None,
        }
    }

    /// The key of an observation and the symmetry that maps real moves to the key's moves.
    pub fn encode(self, obs: &Observation) -> (ObsKey, Symmetry) {
        match self {
            Encoding::Seed => (obs.key(), Symmetry::IDENTITY),
            Encoding::Symmetric => {
                let (canon, s) = canonical(obs);
                (canon.key(), s)
            }
        }
    }
}

impl std::str::FromStr for Encoding {
    type Err = String;

    /// Parses `seed-v1` or `sym-v1`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Encoding::from_name(s)
            .ok_or_else(|| format!("encoding must be seed-v1 or sym-v1 (got {s:?})"))
    }
}

/// A Q-table key: the packed observation.
pub type ObsKey = u32;

/// The three observation parts, unpacked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Observation {
    /// Per direction: 0 = negative value or off the grid, 1 = zero, 2 = positive.
    pub rewards: [u8; NUM_ACTIONS],
    /// Direction of the guidance point, `None` when there is none (or the drone stands on it).
    pub poi: Option<u8>,
    /// Bit `d` set when another drone within distance 2 lies in direction `d`.
    pub agents: u8,
}

impl Observation {
    /// Packs the observation into a key in `0..KEY_SPACE`.
    pub fn key(&self) -> ObsKey {
        let mut rewards = 0u32;
        for &r in self.rewards.iter().rev() {
            rewards = rewards * 3 + r as u32;
        }
        let poi = self.poi.map_or(8, u32::from);
        rewards + REWARD_CODES * (poi + POI_CODES * self.agents as u32)
    }

    /// Unpacks a key made by [`Observation::key`]; `None` when it lies outside the key space.
    pub fn from_key(key: ObsKey) -> Option<Self> {
        if key >= KEY_SPACE {
            return None;
        }
        let mut rest = key % REWARD_CODES;
        let mut rewards = [0u8; NUM_ACTIONS];
        for r in rewards.iter_mut() {
            *r = (rest % 3) as u8;
            rest /= 3;
        }
        let upper = key / REWARD_CODES;
        let poi = (upper % POI_CODES) as u8;
        Some(Observation {
            rewards,
            poi: (poi < 8).then_some(poi),
            agents: (upper / POI_CODES) as u8,
        })
    }

    /// The same observation seen from the orientation `s` turns the grid to.
    pub fn turned(&self, s: Symmetry) -> Observation {
        let mut rewards = [0u8; NUM_ACTIONS];
        for d in 0..NUM_ACTIONS as u8 {
            rewards[s.apply(d) as usize] = self.rewards[d as usize];
        }
        Observation {
            rewards,
            poi: self.poi.map(|p| s.apply(p)),
            agents: s.apply_bits(self.agents),
        }
    }
}

/// The orientation of `obs` with the smallest key, and the symmetry that produces it (see
/// [`crate::symmetry`]).
pub fn canonical(obs: &Observation) -> (Observation, Symmetry) {
    let mut best = (*obs, Symmetry::IDENTITY, obs.key());
    for s in Symmetry::all().skip(1) {
        let t = obs.turned(s);
        let k = t.key();
        if k < best.2 {
            best = (t, s, k);
        }
    }
    (best.0, best.1)
}

/// Reward-nearby level of a cell value.
fn reward_level(value: f32) -> u8 {
    if value > 0.0 {
        2
    } else if value == 0.0 {
        1
    } else {
        0
    }
}

/// Builds the observation of a drone at `pos`.
///
/// `values` holds each cell's current value (the weight until first searched, then -2, -4, ...), indexed as
/// the grid. `guide` is the point the POI-direction part points to. `others` are the other drones' cells.
pub fn observe(
    grid: &Grid,
    values: &[f32],
    pos: Cell,
    guide: Option<Cell>,
    others: impl IntoIterator<Item = Cell>,
) -> Observation {
    let mut rewards = [0u8; NUM_ACTIONS];
    for (d, &(dx, dy)) in DELTAS.iter().enumerate() {
        let c = Cell::new(pos.x + dx, pos.y + dy);
        if grid.contains(c) {
            rewards[d] = reward_level(values[grid.index(c)]);
        }
    }
    let poi = guide.and_then(|g| direction_of(g.x - pos.x, g.y - pos.y));
    let mut agents = 0u8;
    for o in others {
        if o.dist2(pos) <= NEARBY_RADIUS2
            && let Some(d) = direction_of(o.x - pos.x, o.y - pos.y)
        {
            agents |= 1 << d;
        }
    }
    Observation {
        rewards,
        poi,
        agents,
    }
}

/// The share of a drone's best neighbour's value below which a searched neighbour reads as searched.
///
/// Below P = 1 a searched cell keeps its remaining probability and so reads positive, like an unsearched
/// one; the policy, trained at P = 1 where positive means "never searched", then steps onto a cell with a
/// sliver left as readily as onto a fresh one, and at a target one step away it often sidesteps onto
/// such a cell (measured on seed-early-30x30: docs/benchmarks.md, "Imperfect detection: what the policy
/// sees"). Measured best of 0.5 and 0.7; at P = 1 no searched cell is positive, so the rule never applies.
pub const REVISIT_SHARE: f32 = 0.7;

/// Lowers to level 0 ("searched") every neighbour of `pos` that `searched` says was searched and whose
/// value is positive but below [`REVISIT_SHARE`] of the best neighbour's value (see there why).
pub fn mute_spent_cells(
    obs: &mut Observation,
    grid: &Grid,
    values: &[f32],
    pos: Cell,
    searched: impl Fn(usize) -> bool,
) {
    let cells: [Option<usize>; NUM_ACTIONS] = std::array::from_fn(|d| {
        let (dx, dy) = DELTAS[d];
        let c = Cell::new(pos.x + dx, pos.y + dy);
        grid.contains(c).then(|| grid.index(c))
    });
    let best = cells
        .iter()
        .flatten()
        .map(|&i| values[i])
        .fold(0.0f32, f32::max);
    for (level, cell) in obs.rewards.iter_mut().zip(cells) {
        if let Some(i) = cell
            && *level == 2
            && values[i] < REVISIT_SHARE * best
            && searched(i)
        {
            *level = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn grid3() -> Grid {
        Grid::new(3, 3, vec![1.0; 9]).unwrap()
    }

    #[test]
    fn reward_levels_and_edges() {
        let g = grid3();
        // Values south row first: a negative, a zero and positives.
        let values = [-2.0, 0.0, 5.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        let obs = observe(&g, &values, Cell::new(1, 1), None, []);
        // right (2,1)=1 -> 2, up (1,2) -> 2, left (0,1) -> 2, down (1,0)=0 -> 1,
        // up-right 2, up-left 2, down-left (0,0)=-2 -> 0, down-right (2,0)=5 -> 2.
        assert_eq!(obs.rewards, [2, 2, 2, 1, 2, 2, 0, 2]);
        // In the south-west corner everything south or west is off the grid (0).
        let corner = observe(&g, &values, Cell::new(0, 0), None, []);
        assert_eq!(corner.rewards, [1, 2, 0, 0, 2, 0, 0, 0]);
    }

    #[test]
    fn poi_direction_is_the_sign_of_the_offset() {
        let g = Grid::new(10, 10, vec![1.0; 100]).unwrap();
        let v = vec![1.0; 100];
        let at = Cell::new(5, 5);
        let dir = |p: Cell| observe(&g, &v, at, Some(p), []).poi;
        assert_eq!(dir(Cell::new(9, 5)), Some(0));
        assert_eq!(dir(Cell::new(5, 9)), Some(1));
        assert_eq!(dir(Cell::new(0, 5)), Some(2));
        assert_eq!(dir(Cell::new(5, 0)), Some(3));
        assert_eq!(dir(Cell::new(9, 6)), Some(4));
        assert_eq!(dir(Cell::new(0, 9)), Some(5));
        assert_eq!(dir(Cell::new(4, 0)), Some(6));
        assert_eq!(dir(Cell::new(6, 4)), Some(7));
        assert_eq!(dir(at), None);
        assert_eq!(observe(&g, &v, at, None, []).poi, None);
        // At the corner the POI direction still works (it is not masked).
        assert_eq!(
            observe(&g, &v, Cell::new(0, 0), Some(Cell::new(9, 9)), []).poi,
            Some(4)
        );
    }

    #[test]
    fn nearby_agents_within_distance_two() {
        let g = Grid::new(10, 10, vec![1.0; 100]).unwrap();
        let v = vec![1.0; 100];
        let at = Cell::new(5, 5);
        let others = [
            Cell::new(7, 5), // distance 2, right
            Cell::new(6, 6), // distance 1.41, up-right
            Cell::new(3, 6), // distance 2.24: too far
            Cell::new(5, 5), // same cell: no direction
            Cell::new(5, 3), // distance 2, down
        ];
        let obs = observe(&g, &v, at, None, others);
        assert_eq!(obs.agents, (1 << 0) | (1 << 4) | (1 << 3));
        // At an edge, an agent along the edge is still seen.
        let edge = observe(&g, &v, Cell::new(0, 0), None, [Cell::new(0, 2)]);
        assert_eq!(edge.agents, 1 << 1);
    }

    #[test]
    fn searched_neighbours_with_little_left_read_as_searched() {
        let g = grid3();
        // Around (1,1), south row first: a fresh 4 (east, unsearched), a searched 3.5 (north), a searched
        // 2 (west), a searched 0.5 (south-west), an unsearched 1 (south) and zero cells.
        let mut values = [0.0f32; 9];
        values[5] = 4.0;
        values[7] = 3.5;
        values[3] = 2.0;
        values[0] = 0.5;
        values[1] = 1.0;
        let searched = |i: usize| [7, 3, 0].contains(&i);
        let mut obs = observe(&g, &values, Cell::new(1, 1), None, []);
        assert_eq!(obs.rewards, [2, 2, 2, 2, 1, 1, 2, 1]);
        mute_spent_cells(&mut obs, &g, &values, Cell::new(1, 1), searched);
        // 3.5 >= 0.7 * 4 stays positive; 2 and 0.5 read as searched; the unsearched 1 stays positive.
        assert_eq!(obs.rewards, [2, 2, 0, 2, 1, 1, 0, 1]);
        // At P = 1 a searched cell is never positive: nothing changes.
        let certain = [-2.0, 1.0, 0.0, -2.0, 0.0, 4.0, 0.0, -4.0, 0.0];
        let mut obs = observe(&g, &certain, Cell::new(1, 1), None, []);
        let before = obs;
        mute_spent_cells(&mut obs, &g, &certain, Cell::new(1, 1), searched);
        assert_eq!(obs, before);
    }

    proptest! {
        #[test]
        fn key_round_trips(rewards in proptest::array::uniform8(0u8..3), poi in proptest::option::of(0u8..8), agents: u8) {
            let obs = Observation { rewards, poi, agents };
            let key = obs.key();
            prop_assert!(key < KEY_SPACE);
            prop_assert_eq!(Observation::from_key(key), Some(obs));
        }
    }

    proptest! {
        /// All eight orientations of a situation fold onto one key, and the canonical move maps back to the
        /// same real move the situation calls for.
        #[test]
        fn orientations_share_one_canonical_form(rewards in proptest::array::uniform8(0u8..3), poi in proptest::option::of(0u8..8), agents: u8, mv in 0u8..8) {
            let obs = Observation { rewards, poi, agents };
            let (canon, s) = canonical(&obs);
            for t in Symmetry::all() {
                let turned = obs.turned(t);
                let (canon2, s2) = canonical(&turned);
                prop_assert_eq!(canon2.key(), canon.key());
                // The move `mv`, turned then canonicalised, is the same canonical move up to a symmetry
                // of the canonical observation itself (which then is the same situation).
                let a = s.apply(mv);
                let b = s2.apply(t.apply(mv));
                prop_assert!(Symmetry::all().any(|u| canon.turned(u) == canon && u.apply(a) == b));
            }
            prop_assert_eq!(s.invert(s.apply(mv)), mv);
        }
    }
}

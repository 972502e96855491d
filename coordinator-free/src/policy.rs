//! Choosing a move from Q-values: the best valid action, ties broken by a seeded generator.

use rand::Rng;

use crate::action::{Action, NUM_ACTIONS};
use crate::observation::{Encoding, Observation};
use crate::qtable::{QRow, QTable, QTableError, QTableMeta};
use crate::symmetry::Symmetry;

/// How a decision's Q-values were found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lookup {
    /// The observation itself was seen in training.
    Exact,
    /// Unseen; the same observation without the nearby-agent bits was.
    WithoutAgents,
    /// Neither was seen: the drone follows its guidance (or, without one, moves at random).
    Unseen,
}

/// A loaded policy: the Q-table and the encoding its keys use.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Policy {
    /// Q-values by key.
    pub table: QTable,
    /// How observations become keys.
    pub encoding: Encoding,
}

/// Why Q-table bytes are not a usable policy.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The bytes are not a valid Q-table.
    #[error(transparent)]
    Table(#[from] QTableError),
    /// The table's keys use an encoding this build does not know.
    #[error(
        "{name}: unknown observation encoding {encoding:?} (this build reads seed-v1 and sym-v1)"
    )]
    UnknownEncoding {
        /// Source.
        name: String,
        /// Encoding found.
        encoding: String,
    },
}

impl Policy {
    /// Parses a policy from Q-table bytes, checking its encoding; `name` names the source in errors.
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Result<(Policy, QTableMeta), PolicyError> {
        let (table, meta) = QTable::from_bytes(name, bytes)?;
        let encoding =
            Encoding::from_name(&meta.encoding).ok_or_else(|| PolicyError::UnknownEncoding {
                name: name.into(),
                encoding: meta.encoding.clone(),
            })?;
        Ok((Policy { table, encoding }, meta))
    }

    /// Q-values for an observation in the key's frame, with the symmetry from real moves to that frame.
    ///
    /// Backs off to the observation without nearby agents when the table never saw it: the agent bits
    /// multiply the state space by 256, so most unseen states are a known situation with an unusual
    /// neighbour pattern, and ignoring the neighbours beats a random move.
    ///
    /// Seed-mode (`seed-v1`) tables are used exactly as the thesis used them: no back-off.
    pub fn q_values(&self, obs: &Observation) -> (QRow, Symmetry, Lookup) {
        let (key, sym) = self.encoding.encode(obs);
        let row = self.table.get(key);
        if row != [0.0; NUM_ACTIONS] {
            return (row, sym, Lookup::Exact);
        }
        if obs.agents != 0 && self.encoding != Encoding::Seed {
            let (key, alone_sym) = self.encoding.encode(&Observation { agents: 0, ..*obs });
            let alone = self.table.get(key);
            if alone != [0.0; NUM_ACTIONS] {
                return (alone, alone_sym, Lookup::WithoutAgents);
            }
        }
        (row, sym, Lookup::Unseen)
    }

    /// The policy's move for an observation given the valid-move mask.
    ///
    /// An observation the table never saw, even without its neighbours, has no learned preference; the
    /// thesis saw drones stall or wander there. Such a drone follows its guidance direction, which is what
    /// training teaches everywhere else, and only moves at random when it has none (seed-mode tables keep
    /// the thesis's random tie-break).
    pub fn decide(
        &self,
        obs: &Observation,
        mask: u8,
        rng: &mut impl Rng,
    ) -> (Option<Action>, Lookup) {
        let (row, sym, lookup) = self.q_values(obs);
        if lookup == Lookup::Unseen
            && self.encoding != Encoding::Seed
            && let Some(d) = obs.poi.filter(|&d| mask & (1 << d) != 0)
        {
            return (Some(d), lookup);
        }
        let action = best_action(&row, sym.apply_bits(mask), rng).map(|a| sym.invert(a));
        (action, lookup)
    }
}

/// The valid action with the highest Q-value; `None` when `mask` allows no move.
///
/// Ties are broken uniformly at random (reservoir sampling), so drones sharing one table and one
/// observation do not all take the same move; the generator is seeded, so runs replay exactly.
pub fn best_action(q: &QRow, mask: u8, rng: &mut impl Rng) -> Option<Action> {
    let mut best: Option<(f32, Action)> = None;
    let mut ties = 0u32;
    for a in 0..NUM_ACTIONS as u8 {
        if mask & (1 << a) == 0 {
            continue;
        }
        let v = q[a as usize];
        match best {
            Some((bv, _)) if v < bv => {}
            Some((bv, _)) if v == bv => {
                ties += 1;
                if rng.random_range(0..ties) == 0 {
                    best = Some((v, a));
                }
            }
            _ => {
                best = Some((v, a));
                ties = 1;
            }
        }
    }
    best.map(|(_, a)| a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn picks_the_best_valid_action() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let q = [1.0, 5.0, 2.0, 9.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(best_action(&q, 0xFF, &mut rng), Some(3));
        // Masking the best move picks the next best valid one.
        assert_eq!(best_action(&q, !(1u8 << 3), &mut rng), Some(1));
        assert_eq!(best_action(&q, 0, &mut rng), None);
    }

    #[test]
    fn unseen_observations_back_off_to_no_agents() {
        let mut policy = Policy {
            encoding: Encoding::Symmetric,
            ..Policy::default()
        };
        let alone = Observation {
            rewards: [2, 1, 1, 1, 1, 1, 1, 1],
            poi: Some(0),
            agents: 0,
        };
        let (k, sym) = Encoding::Symmetric.encode(&alone);
        policy.table.row_mut(k)[sym.apply(4) as usize] = 3.0;
        let crowded = Observation {
            agents: 0b101,
            ..alone
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        assert_eq!(
            policy.decide(&alone, 0xFF, &mut rng),
            (Some(4), Lookup::Exact)
        );
        assert_eq!(
            policy.decide(&crowded, 0xFF, &mut rng),
            (Some(4), Lookup::WithoutAgents)
        );
        let (k, sym) = Encoding::Symmetric.encode(&crowded);
        policy.table.row_mut(k)[sym.apply(1) as usize] = 9.0;
        assert_eq!(
            policy.decide(&crowded, 0xFF, &mut rng),
            (Some(1), Lookup::Exact)
        );
        let other = Observation {
            poi: Some(5),
            ..crowded
        };
        assert_eq!(
            policy.decide(&other, 0xFF, &mut rng),
            (Some(5), Lookup::Unseen)
        );
        // Unseen and its guidance direction masked: a random valid move.
        assert_eq!(
            policy.decide(&other, 1 << 2, &mut rng),
            (Some(2), Lookup::Unseen)
        );
        // A seed-mode table never backs off.
        let mut seed = Policy::default();
        seed.table.row_mut(alone.key())[4] = 3.0;
        assert_eq!(seed.q_values(&crowded).2, Lookup::Unseen);
    }

    #[test]
    fn symmetric_policy_turns_its_moves_with_the_situation() {
        // Teach one orientation: positive cell to the right, POI to the right -> move right.
        let obs = Observation {
            rewards: [2, 1, 1, 1, 1, 1, 1, 1],
            poi: Some(0),
            agents: 0,
        };
        let mut policy = Policy {
            table: QTable::new(),
            encoding: Encoding::Symmetric,
        };
        let (key, sym) = Encoding::Symmetric.encode(&obs);
        policy.table.row_mut(key)[sym.apply(0) as usize] = 5.0;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        assert_eq!(policy.decide(&obs, 0xFF, &mut rng).0, Some(0));
        // The same situation turned a quarter (everything up) calls for moving up, unseen as such.
        let up = Observation {
            rewards: [1, 2, 1, 1, 1, 1, 1, 1],
            poi: Some(1),
            agents: 0,
        };
        assert_eq!(policy.decide(&up, 0xFF, &mut rng), (Some(1), Lookup::Exact));
        // Masked: the move maps back into the real frame before the mask applies.
        assert_ne!(policy.decide(&up, !(1u8 << 1), &mut rng).0, Some(1));
    }

    #[test]
    fn ties_are_broken_uniformly_and_reproducibly() {
        let q = [0.0; 8];
        let mask = 0b0000_0111;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut counts = [0u32; 8];
        for _ in 0..3000 {
            counts[best_action(&q, mask, &mut rng).unwrap() as usize] += 1;
        }
        for &c in &counts[..3] {
            assert!((850..1150).contains(&c), "counts {counts:?}");
        }
        assert_eq!(counts[3..].iter().sum::<u32>(), 0);
        let run = |seed| {
            let mut r = Xoshiro256PlusPlus::seed_from_u64(seed);
            (0..50)
                .map(|_| best_action(&q, 0xFF, &mut r))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
    }
}

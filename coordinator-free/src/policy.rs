//! Choosing a move from Q-values: the best valid action, ties broken by a seeded generator.

use rand::Rng;

use crate::action::{Action, NUM_ACTIONS};
use crate::qtable::QRow;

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

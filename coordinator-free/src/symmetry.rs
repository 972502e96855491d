//! The eight symmetries of the square grid, as permutations of the eight directions.
//!
//! Moving right with a POI to the right is the same situation as moving up with a POI above, turned by a
//! quarter. Keying the Q-table on the canonical orientation (the turned or mirrored observation with the
//! smallest key, `observation::canonical`) lets one experience teach all eight, so a table trained on the
//! same episodes has about an eighth as many states and leaves far fewer unseen on a new map.

use crate::action::{Action, DELTAS, NUM_ACTIONS};

/// The 2x2 integer matrices of the dihedral group D4: rotations by 0, 90, 180, 270 degrees and the
/// four reflections.
const MATRICES: [[i32; 4]; 8] = [
    [1, 0, 0, 1],
    [0, -1, 1, 0],
    [-1, 0, 0, -1],
    [0, 1, -1, 0],
    [-1, 0, 0, 1],
    [1, 0, 0, -1],
    [0, 1, 1, 0],
    [0, -1, -1, 0],
];

/// Direction permutation of each symmetry: `PERMS[s][d]` is where direction `d` goes.
const PERMS: [[u8; NUM_ACTIONS]; 8] = {
    let mut perms = [[0u8; NUM_ACTIONS]; 8];
    let mut s = 0;
    while s < 8 {
        let [a, b, c, d] = MATRICES[s];
        let mut dir = 0;
        while dir < NUM_ACTIONS {
            let (x, y) = DELTAS[dir];
            let (tx, ty) = (a * x + b * y, c * x + d * y);
            let mut k = 0;
            while k < NUM_ACTIONS {
                if DELTAS[k].0 == tx && DELTAS[k].1 == ty {
                    perms[s][dir] = k as u8;
                }
                k += 1;
            }
            dir += 1;
        }
        s += 1;
    }
    perms
};

/// One of the eight symmetries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Symmetry(u8);

impl Symmetry {
    /// The identity.
    pub const IDENTITY: Symmetry = Symmetry(0);

    /// All eight symmetries.
    pub fn all() -> impl Iterator<Item = Symmetry> {
        (0..8).map(Symmetry)
    }

    /// Where direction (or move) `d` goes under this symmetry.
    pub fn apply(self, d: Action) -> Action {
        PERMS[self.0 as usize][d as usize]
    }

    /// The direction (or move) that this symmetry sends to `d`.
    pub fn invert(self, d: Action) -> Action {
        let perm = &PERMS[self.0 as usize];
        (0..NUM_ACTIONS as u8)
            .find(|&k| perm[k as usize] == d)
            .unwrap_or(d)
    }

    /// A bit set over directions (a move mask or nearby-agent bits), transformed.
    pub fn apply_bits(self, bits: u8) -> u8 {
        let mut out = 0u8;
        for d in 0..NUM_ACTIONS as u8 {
            if bits & (1 << d) != 0 {
                out |= 1 << self.apply(d);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::direction_of;

    #[test]
    fn permutations_are_the_symmetries() {
        for s in Symmetry::all() {
            for d in 0..NUM_ACTIONS as u8 {
                let [a, b, c, e] = MATRICES[s.0 as usize];
                let (x, y) = DELTAS[d as usize];
                assert_eq!(direction_of(a * x + b * y, c * x + e * y), Some(s.apply(d)));
                assert_eq!(s.invert(s.apply(d)), d);
            }
        }
        // Quarter turn: right -> up -> left -> down -> right, up-right -> up-left.
        let quarter = Symmetry(1);
        assert_eq!(quarter.apply(0), 1);
        assert_eq!(quarter.apply(1), 2);
        assert_eq!(quarter.apply(3), 0);
        assert_eq!(quarter.apply(4), 5);
        for s in Symmetry::all() {
            let mut seen = [false; 8];
            for d in 0..8u8 {
                seen[s.apply(d) as usize] = true;
            }
            assert!(seen.iter().all(|&x| x), "symmetry {s:?} is a permutation");
        }
    }
}
